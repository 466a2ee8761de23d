"""How far a grid is from resolving the paper's tolerance: the ``sampling_limited`` flag.

The paper's measure counts a pair when two *grid* configurations meet a tolerance eps. Between
neighbouring nodes of a partner's grid its distal direction turns, and its tip moves, by up to
the Lipschitz bounds of ``handpinch.measure.chain`` times half a cell. When eps is far below that
grid error, whether a configuration is detected depends on where the partner's nodes happen to
fall, not on the hand: its ratio is set by the partner's grid (``docs/measures.md``).
"""

from __future__ import annotations

import math
from collections.abc import Iterable

from ..grid import JointGrid
from ..hand import Hand
from ..results import SamplingCheck
from ..settings import Settings
from .chain import chain_model
from .search import halfwidths

#: A tolerance below this fraction of the grid error is flagged.
LIMITED_BELOW = 0.1


def sampling_check(hand: Hand, pinch: str, digits: Iterable[str], settings: Settings) -> SamplingCheck:
    """The paper measure's tolerance against the grid error of the digits ``pinch`` read.

    Alignment and no-thumb pinch compare eps, as the angle ``acos(1 - eps)``, with the largest
    turn of a distal direction within a grid cell (radians); lateral and tip pinch compare their
    distance tolerance with the largest move of a tip within a cell (hand lengths).
    """
    g = settings.grid
    errors = []
    for name in digits:
        model = chain_model(hand, name)
        grid = JointGrid.for_digit(hand.digit(name), g.resolution, step_deg=g.step_deg)
        half = halfwidths(grid.values, model.lower, model.upper)
        if pinch in ("alignment", "no_thumb"):
            errors.append(float(model.direction_lipschitz() @ half))
        else:
            errors.append(float(model.point_lipschitz(model.tip) @ half) / hand.hand_length)
    error = max(errors, default=0.0)
    if pinch in ("alignment", "no_thumb"):
        return SamplingCheck(math.acos(1.0 - settings.alignment.eps), error, "rad", LIMITED_BELOW)
    eps = settings.lateral.eps_hl if pinch == "lateral" else settings.tip.eps_hl
    return SamplingCheck(eps, error, "HL", LIMITED_BELOW)

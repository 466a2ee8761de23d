"""What the searches share: the span searches' result, and how far a grid leaves the box uncovered.

Every exclusion (upper bound) of the converged measure rests on one fact: each point of the
partner's joint box lies within ``h_j / 2`` of a grid value in every joint ``j``, so a quantity
with Lipschitz bound ``L_j`` per joint moves by at most ``sum_j L_j h_j / 2`` between a point and
its nearest grid node. ``halfwidths`` gives those ``h_j / 2``; a set of seeds that is not a
Cartesian grid covers nothing provably.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True, eq=False)
class SpanSearch:
    """Proofs and exclusions per span (tip pinch), or per span and index phalanx (lateral pinch).

    Attributes
    ----------
    spans : (S,) model units.
    proven : (S, N) bool (tip) or (S, K, N) bool (lateral): a partner configuration was found.
    possible : the same shape: not excluded (upper bound); ``proven`` implies ``possible``.
    partner_q : (S, N, kB) or (S, K, N, kB): the partner configuration of each proof, NaN
        where not proven.
    extra : more arrays per criterion: tip pinch's ``method`` (S, N) int8 (how each detection
        was proven), lateral pinch's segment parameters ``s1``, ``s2`` (S, K, N).
    """

    spans: np.ndarray
    proven: np.ndarray
    possible: np.ndarray
    partner_q: np.ndarray
    extra: dict = field(default_factory=dict)


def halfwidths(values: Sequence[np.ndarray], lower: np.ndarray, upper: np.ndarray) -> np.ndarray:
    """(k,) per joint, the farthest a point of ``[lower, upper]`` can be from the nearest value.

    Half the largest gap between consecutive values, or the distance from a box end to the
    value nearest it when that is larger (a grid that does not reach its box's ends).
    """
    out = np.zeros(len(values))
    for j, v in enumerate(values):
        v = np.sort(np.asarray(v, dtype=float))
        out[j] = max(np.diff(v).max(initial=0.0) / 2.0, v[0] - lower[j], upper[j] - v[-1], 0.0)
    return out


def cell_halfwidths(seed_q: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray | None:
    """``halfwidths`` of the seeds' values per joint when the seeds are a full Cartesian grid,
    else None (such seeds bound nothing)."""
    values = [np.unique(seed_q[:, j]) for j in range(seed_q.shape[1])]
    if seed_q.shape[0] != int(np.prod([v.size for v in values])):
        return None
    return halfwidths(values, lower, upper)

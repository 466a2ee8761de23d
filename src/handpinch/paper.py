"""The paper's four hands, its evaluation settings and its published numbers.

Kang et al., "A Kinematic Framework for Screening Candidate Pinch Configurations in Robotic
Hand Design without Object or Contact Models", IEEE Access 2026 (DOI 10.1109/ACCESS.2026.3729781).
"""

from __future__ import annotations

import json
import math
from dataclasses import dataclass
from functools import cache
from importlib import resources
from pathlib import Path
from typing import Any

from .errors import NotFoundError

#: Digit names in the paper's order; fingers are spaced along -y_o from the index.
FINGERS: tuple[str, ...] = ("index", "middle", "ring", "little")
DIGITS: tuple[str, ...] = ("thumb", *FINGERS)


@dataclass(frozen=True)
class PaperCase:
    """One of the paper's four kinematic structures (Table 2)."""

    name: str
    finger_dof: int
    thumb_dof: int

    @property
    def xacro_args(self) -> dict[str, str]:
        """The xacro arguments of ``xacro/hand.xacro`` that build this case."""
        return {"finger_dof": str(self.finger_dof), "thumb_dof": str(self.thumb_dof)}


CASES: dict[str, PaperCase] = {
    "case1": PaperCase("case1", finger_dof=3, thumb_dof=4),
    "case2": PaperCase("case2", finger_dof=3, thumb_dof=5),
    "case3": PaperCase("case3", finger_dof=4, thumb_dof=4),
    "case4": PaperCase("case4", finger_dof=4, thumb_dof=5),
}

#: Hand length of the paper's normalised hand (Table 3); spans and tolerances are in HL.
HAND_LENGTH = 1.0

# ---------------------------------------------------------------- evaluation settings
# Every default of handpinch's evaluation options is defined here, once: ``handpinch.settings``
# (and the detectors' keyword defaults) read these names, so changing one changes them all.

#: The tolerance the paper uses for every pinch (Section 5): on ``|1 - v_t . v_f|`` for
#: alignment (dimensionless) and on distances, in hand lengths, for lateral and tip pinch.
EPS = 1e-5
#: The grid preset of the paper's lateral and tip evaluations; handpinch's default grid.
RESOLUTION = "res1"

#: Alignment and no-thumb pinch (Tables 12, 13): tolerance, grid and overlap rule (``open``:
#: L > 0 as in Algorithm 1; ``closed``: L >= 0 as in the text of Section 4.1).
ALIGNMENT_EPS = EPS
ALIGNMENT_RESOLUTION = "res3"
ALIGNMENT_OVERLAP = "open"
#: The reference digit of no-thumb pinch: the index against the other fingers.
NO_THUMB_REFERENCE = "index"
#: The tolerances of Fig. 8(b).
FIG8B_EPS = (1e-3, 1e-4, EPS)


@dataclass(frozen=True)
class SpanSweep:
    """The settings of a pinch evaluated over a range of spans (lateral and tip pinch).

    Attributes
    ----------
    resolution : grid preset of the paper's evaluation.
    eps_hl : distance tolerance, hand lengths.
    span_max_hl, span_step_hl : spans ``0, step, ..., max``, hand lengths.
    """

    resolution: str
    eps_hl: float
    span_max_hl: float
    span_step_hl: float

    @property
    def spans_hl(self) -> tuple[float, ...]:
        """The spans, hand lengths, as ``k * step`` (what the detectors are given)."""
        from .detect.geometry import spans

        return tuple(float(v) for v in spans(self.span_max_hl, self.span_step_hl))


#: Lateral pinch (Table 14, Fig. 11): spans 0..1.0 HL, and points sampled per phalanx segment.
LATERAL = SpanSweep(RESOLUTION, eps_hl=EPS, span_max_hl=1.0, span_step_hl=0.1)
LATERAL_SAMPLES = 11
#: Tip pinch (Table 15, Fig. 13): spans 0..1.2 HL.
TIP = SpanSweep(RESOLUTION, eps_hl=EPS, span_max_hl=1.2, span_step_hl=0.1)
#: The inferred tip-pinch finger range (docs/reproduction.md): theta3 (MCP F/E) restricted to [-pi/2, 0].
#: Reproducing Table 15 passes it; by default tip pinch uses the model's own finger ranges.
TIP_FINGER_RANGE = {"mcp_fe": (-math.pi / 2, 0.0)}
#: With a tip finger range, divide by the full grid's size (the reading that reproduces Table 15).
TIP_FULL_DENOMINATOR = True

# ---------------------------------------------------------------- converged measure (beyond the paper)
# Not the paper's: a second measure of the same pinches, the fraction of a digit's continuous
# joint box from which the pinch can be formed with some configuration of the partner in its
# continuous box (lower bound proven by a found configuration, upper bound by exclusion).

#: The measures handpinch computes, and the one the Python API uses by default (the paper's).
MEASURES = ("paper", "converged")
MEASURE = "paper"
#: Scrambled-Sobol samples of a digit's joint box when a sample count is asked for without a
#: value, chosen for a standard error of a ratio of about 0.3 points (plain Monte Carlo would
#: give sqrt(0.25 / 16384) = 0.39 points at a ratio of 50 %).
CONVERGED_SAMPLES = 16384
#: Scrambled-Sobol samples of each digit's box when no sample set is asked for. The standard
#: error of a ratio is then about half a point at most, below the bias a coarse grid as sample
#: set has at the joint limits (several points at Res 1, docs/measures.md), and the cost is set
#: by the samples, not by the size of the hand's grid.
CONVERGED_DEFAULT_SAMPLES = 4096
#: Independent scrambles the samples are split into (the standard error is taken over them).
CONVERGED_REPLICATES = 16
#: Seed of the scrambles.
CONVERGED_SEED = 0
#: Parallel tolerance of the solver on the distal directions, radians.
CONVERGED_ANGLE_TOL = 1e-6
#: Contact tolerance of the solver on distances, hand lengths.
CONVERGED_CONTACT_TOL_HL = 1e-9
#: Partner starting configurations searched from per sample.
CONVERGED_SEEDS = 4


def get_case(name: str) -> PaperCase:
    """Return the paper case called ``name`` (``case1`` .. ``case4``)."""
    try:
        return CASES[name]
    except KeyError:
        raise NotFoundError("paper case", name, CASES) from None


def data_dir(kind: str) -> Path:
    """Folder of the shipped ``urdf`` or ``xacro`` files.

    An installed wheel carries them in ``handpinch/_data``; a source checkout has them at the
    repository's top level.
    """
    packaged = Path(str(resources.files("handpinch"))) / "_data" / kind
    if packaged.is_dir():
        return packaged
    return Path(__file__).resolve().parents[2] / kind


def case_urdf(name: str) -> Path:
    """Path of the generated URDF of a paper case."""
    get_case(name)
    return data_dir("urdf") / f"{name}.urdf"


@cache
def published() -> dict[str, Any]:
    """The paper's published numbers (Tables 11-15, Fig. 8b) as a dict."""
    text = resources.files("handpinch").joinpath("data/paper_tables.json").read_text("utf-8")
    return json.loads(text)

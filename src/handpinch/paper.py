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

#: Settings of each evaluation in the paper (Section 5).
ALIGNMENT_EPS = 1e-5
ALIGNMENT_RESOLUTION = "res3"
FIG8B_EPS = (1e-3, 1e-4, 1e-5)
LATERAL_SETTINGS = {"resolution": "res1", "eps": 1e-5, "span_max": 1.0, "span_step": 0.1, "samples": 11}
TIP_SETTINGS = {"resolution": "res1", "eps": 1e-5, "span_max": 1.2, "span_step": 0.1}
#: The inferred tip-pinch finger range (docs/reproduction.md): theta3 (MCP F/E) restricted to [-pi/2, 0].
TIP_FINGER_RANGE = {"mcp_fe": (-math.pi / 2, 0.0)}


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

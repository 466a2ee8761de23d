"""handpinch: which pinch grasps can a robotic hand design form, from its kinematics alone.

Load a hand (one of the paper's four cases or your own URDF), sample each digit's joint grid,
and run the pinch detectors::

    import handpinch
    hand = handpinch.load_hand("case4")
    grid = handpinch.JointGrid.for_digit(hand.digit("thumb"), "res1")
    thumb = handpinch.sample_digit(hand, "thumb", grid)
"""

from .errors import HandpinchError, MemoryBudgetError, ModelError, NotFoundError, SpecError
from .grid import JointGrid
from .hand import Digit, Hand
from .kinematics import DigitSamples, sample_digit
from .load import load_hand
from .spec import DigitSpec, HandSpec

__version__ = "0.1.0"

__all__ = [
    "Digit",
    "DigitSamples",
    "DigitSpec",
    "Hand",
    "HandSpec",
    "HandpinchError",
    "JointGrid",
    "MemoryBudgetError",
    "ModelError",
    "NotFoundError",
    "SpecError",
    "load_hand",
    "sample_digit",
]

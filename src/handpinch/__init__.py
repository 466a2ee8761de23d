"""handpinch: which pinch grasps can a robotic hand design form, from its kinematics alone.

Load a hand (one of the paper's four cases, or your own URDF, xacro or MJCF file), evaluate
its pinch types, and keep the results::

    import handpinch
    hand = handpinch.load_hand("case4")
    ev = handpinch.evaluate(hand, resolution="res1")
    print(ev.ratio("tip", "index"))
    handpinch.save_results(ev, "case4.npz")

Lower layers are public too: ``JointGrid`` and ``sample_digit`` give the phalanx positions of a
digit over its joint grid, and ``handpinch.detect`` holds the detectors.
"""

from ._version import __version__
from .errors import (
    FrameNotFound,
    HandpinchError,
    MemoryBudgetError,
    ModelError,
    NotFoundError,
    OptionError,
    ResultsError,
    SpecError,
)
from .evaluate import evaluate
from .grid import JointGrid
from .hand import Digit, Hand
from .kinematics import DigitSamples, sample_digit
from .load import load_hand
from .results import PINCHES, DigitResult, Evaluation, PinchResult
from .results_io import load_results, save_results
from .settings import Settings
from .spec import DigitSpec, HandSpec

__all__ = [
    "PINCHES",
    "__version__",
    "Digit",
    "DigitResult",
    "DigitSamples",
    "DigitSpec",
    "Evaluation",
    "FrameNotFound",
    "Hand",
    "HandSpec",
    "HandpinchError",
    "JointGrid",
    "MemoryBudgetError",
    "ModelError",
    "NotFoundError",
    "OptionError",
    "PinchResult",
    "ResultsError",
    "Settings",
    "SpecError",
    "evaluate",
    "load_hand",
    "load_results",
    "sample_digit",
    "save_results",
]

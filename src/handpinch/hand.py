"""A hand: its Pinocchio model, which chain is which digit, the hand frame and the hand length.

Loading a hand from a file is ``handpinch.load``; this module holds the result, the one way a
frame is looked up by name (:func:`frame_id`), and the change from model to hand frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from .errors import FrameNotFound, NotFoundError, OptionError
from .spec import HandSpec

#: Frame kinds in the order a name is looked up: a name that is both a joint and a link (MJCF
#: often names a body and its joint alike) means the joint frame, so a digit's phalanx points,
#: named after joints, are joint origins.
FRAME_PRECEDENCE = (
    pin.FrameType.JOINT,
    pin.FrameType.BODY,
    pin.FrameType.OP_FRAME,
    pin.FrameType.FIXED_JOINT,
    pin.FrameType.SENSOR,
)


def frame_id(model: pin.Model, name: str, where: str = "") -> int:
    """Pinocchio frame id of the frame called ``name``, the one lookup used for every frame.

    Digit points, tips, distal frames, the hand frame, the frame the hand length is measured
    at and the parents of tip offsets are all found here, so a name always means the same frame:
    the first kind in :data:`FRAME_PRECEDENCE` that has a frame of that name.

    Raises
    ------
    FrameNotFound
        No frame is called ``name``; lists the model's frames, ``where`` says who asked.
    """
    for kind in FRAME_PRECEDENCE:
        if model.existFrame(name, kind):
            return int(model.getFrameId(name, kind))
    raise FrameNotFound(name, [f.name for f in model.frames], where=where)


def to_frame(transform: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Points (..., 3) mapped by a 4x4 homogeneous transform."""
    return np.asarray(points) @ transform[:3, :3].T + transform[:3, 3]


@dataclass(frozen=True)
class Digit:
    """One digit of a hand, resolved against the model.

    Attributes
    ----------
    name : digit name.
    joints : independent joints the grid spans, root to tip; the driver of a cross-branch
        coupling on the chain is one of them, placed where its first follower is.
    lower, upper : their ranges in radians (or metres for prismatic joints), shape (k,).
    chain : Pinocchio joint ids from the digit's root to its distal joint (mimic joints included).
    distal : frame of the distal joint; tip : frame of the fingertip.
    points : frames of the phalanx points root to tip (the last is the tip).
    units : per joint, ``rad`` (revolute) or ``m`` (prismatic).
    driven : ``follower -> (driver, multiplier, offset)`` for the cross-branch followers on the
        chain (``q_follower = multiplier * q_driver + offset``).
    """

    name: str
    joints: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    chain: tuple[int, ...]
    distal: str
    tip: str
    points: tuple[str, ...]
    units: tuple[str, ...] = ()
    driven: dict[str, tuple[str, float, float]] = field(default_factory=dict)

    @property
    def dof(self) -> int:
        """Number of independent joints."""
        return len(self.joints)


@dataclass(frozen=True)
class Hand:
    """A hand model ready for evaluation.

    Attributes
    ----------
    name : hand name.
    model : the Pinocchio model (tip frames that the model lacked are added to it).
    digits : digits in the order thumb, index, middle, ring, little (those present).
    world_from_hand : 4x4 placement of the hand frame in the model's world frame. Its y_o
        points toward the thumb, so a left hand's frame is the mirror image (det -1) of a
        right-handed one: a left hand is evaluated as its mirror right hand (``mirrored``).
    hand_length : hand length HL in model units (1.0 for the paper's normalised hands).
    q0 : configuration used for every joint outside the digits' grids (neutral by default).
    source : the file the model came from, if any; package_dirs : where meshes are looked up.
    spec : the fully resolved spec of this hand (every digit's joints, ranges, tip, distal and
        points; the hand frame as rotation and origin; hand length; handedness; couplings;
        root): writing it out and loading it back gives the same hand.
    handedness : ``right`` or ``left``: the side of the hand the thumb is on, whatever frame
        it is evaluated in (a right hand has its thumb on +y_o of a right-handed frame).
    couplings : the cross-branch couplings ``follower -> (driver, multiplier, offset)``, which
        the model leaves free and handpinch applies (``handpinch.couplings``).
    """

    name: str
    model: pin.Model
    digits: dict[str, Digit]
    world_from_hand: np.ndarray
    hand_length: float
    q0: np.ndarray
    source: Path | None = None
    package_dirs: tuple[str, ...] = field(default_factory=tuple)
    spec: HandSpec | None = None
    handedness: str = "right"
    couplings: dict[str, tuple[str, float, float]] = field(default_factory=dict)

    @property
    def mirrored(self) -> bool:
        """True when the hand frame is reflected (det -1): the hand is evaluated as its mirror
        image, so a left hand gives the masks and ratios of the right hand it mirrors."""
        return bool(np.linalg.det(self.world_from_hand[:3, :3]) < 0)

    @property
    def upright_from_hand(self) -> np.ndarray:
        """The right-handed (det +1) placement of the hand frame: ``world_from_hand`` with the
        reflection undone, for drawing the hand as it is (a reflection would draw its mirror)."""
        return reflect_y(self.world_from_hand) if self.mirrored else self.world_from_hand

    @property
    def hand_from_world(self) -> np.ndarray:
        """4x4 placement of the model's world frame in the hand frame."""
        return np.linalg.inv(self.world_from_hand)

    def span_m(self, span, unit: str = "hl"):
        """Lengths in model units (metres) from hand lengths (``unit="hl"``) or metres.

        ``span`` is a number or an array; a number gives a float, an array an array.

        Raises
        ------
        OptionError
            ``unit`` is neither ``hl`` nor ``m``.
        """
        value = np.asarray(span, dtype=float) * (self.hand_length if _unit(unit) == "hl" else 1.0)
        return float(value) if value.ndim == 0 else value

    def span_hl(self, span, unit: str = "m"):
        """Lengths in hand lengths from model units (``unit="m"``) or hand lengths."""
        value = np.asarray(span, dtype=float) / (self.hand_length if _unit(unit) == "m" else 1.0)
        return float(value) if value.ndim == 0 else value

    def digit(self, name: str) -> Digit:
        """The digit called ``name``; raises NotFoundError listing the hand's digits."""
        try:
            return self.digits[name]
        except KeyError:
            raise NotFoundError("digit", name, self.digits, where=f"hand '{self.name}'") from None

    @property
    def fingers(self) -> tuple[str, ...]:
        """Names of the digits other than the thumb, in order."""
        return tuple(d for d in self.digits if d != "thumb")

    def frame_id(self, name: str) -> int:
        """Pinocchio frame id of ``name`` (see :func:`frame_id`); raises FrameNotFound."""
        return frame_id(self.model, name, where=self.name)


def _unit(unit: str) -> str:
    if unit not in ("hl", "m"):
        raise OptionError("unit", f"must be 'hl' (hand lengths) or 'm' (metres), got {unit!r}")
    return unit


def reflect_y(placement: np.ndarray) -> np.ndarray:
    """A 4x4 placement with its y axis reversed: the frame mirrored across its x-z plane."""
    out = np.array(placement, dtype=float)
    out[:3, 1] = -out[:3, 1]
    return out

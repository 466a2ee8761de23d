"""Hand specs: which joints and frames of a model form each digit, and where the hand frame is.

A spec is what a designer writes (or lets handpinch detect) to tell the toolkit how to read a
hand model. ``docs/hand-spec.md`` documents the YAML form.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import pinocchio as pin

from .paper import DIGITS


@dataclass(frozen=True)
class DigitSpec:
    """How one digit is read from the model.

    Attributes
    ----------
    name : digit name (``thumb``, ``index``, ``middle``, ``ring``, ``little`` or the hand's own).
    joints : the independent joints its grid spans, root to tip (mimic joints follow them).
    tip : frame of the fingertip point.
    distal : frame of the distal joint (start of the distal phalanx); default: the joint frame of
        the tip frame's parent joint.
    points : frames of the phalanx points root to tip (knuckle, PIP, DIP, tip) for lateral
        pinch; default: the distinct joint origins of the chain, then the tip.
    ranges : joint range overrides ``joint -> (lower, upper)`` in radians (e.g. for continuous
        joints or to restrict a range).
    """

    name: str
    joints: tuple[str, ...]
    tip: str
    distal: str | None = None
    points: tuple[str, ...] | None = None
    ranges: dict[str, tuple[float, float]] = field(default_factory=dict)


@dataclass(frozen=True)
class HandSpec:
    """How a whole hand is read from its model.

    Attributes
    ----------
    digits : digit specs in the order thumb, index, middle, ring, little (those present).
    hand_frame : name of a model frame that is the paper's hand frame ``P_o x_o y_o z_o``
        (z_o along the fingers, x_o toward the palm side, y_o toward the thumb), or None for a
        frame given by ``hand_rotation``/``hand_origin`` in the model's world frame.
    hand_rotation : 3x3 rotation (rows: nothing special; columns are x_o, y_o, z_o expressed in
        the world frame), used when ``hand_frame`` is None. None means identity.
    hand_origin : origin of the hand frame in the world frame, used when ``hand_frame`` is None.
    hand_length : hand length HL in model units; None to estimate it.
    name : hand name shown in reports.
    """

    digits: dict[str, DigitSpec]
    hand_frame: str | None = None
    hand_rotation: tuple[tuple[float, ...], ...] | None = None
    hand_origin: tuple[float, float, float] | None = None
    hand_length: float | None = None
    name: str | None = None


def spec_from_names(model: pin.Model) -> HandSpec | None:
    """Read a hand whose joints and frames follow handpinch's naming (``index_mcp_fe``, ``thumb_tip``).

    Returns None when the model does not follow it (some digit lacks a ``<digit>_tip`` frame or
    any joint whose name starts with ``<digit>_``).
    """
    digits: dict[str, DigitSpec] = {}
    frame_names = {f.name for f in model.frames}
    for digit in DIGITS:
        tip = f"{digit}_tip"
        joints = tuple(
            model.names[j]
            for j in range(1, model.njoints)
            if model.names[j].startswith(f"{digit}_") and model.joints[j].nq > 0
        )
        if not joints:
            continue
        if tip not in frame_names:
            return None
        digits[digit] = DigitSpec(name=digit, joints=joints, tip=tip)
    if "thumb" not in digits or len(digits) < 2:
        return None
    return HandSpec(digits=digits)

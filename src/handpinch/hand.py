"""A hand: its Pinocchio model, which chain is which digit, the hand frame and the hand length."""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from . import paper
from .errors import ModelError, NotFoundError, SpecError
from .spec import DigitSpec, HandSpec, spec_from_names

# Joint origins closer than this (in model units) are one phalanx point.
_SAME_POINT = 1e-9


@dataclass(frozen=True)
class Digit:
    """One digit of a hand, resolved against the model.

    Attributes
    ----------
    name : digit name.
    joints : independent joints the grid spans, root to tip.
    lower, upper : their ranges in radians (or metres for prismatic joints), shape (k,).
    chain : Pinocchio joint ids from the digit's root to its distal joint (mimic joints included).
    distal : frame of the distal joint; tip : frame of the fingertip.
    points : frames of the phalanx points root to tip (the last is the tip).
    """

    name: str
    joints: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    chain: tuple[int, ...]
    distal: str
    tip: str
    points: tuple[str, ...]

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
    world_from_hand : 4x4 placement of the hand frame in the model's world frame.
    hand_length : hand length HL in model units (1.0 for the paper's normalised hands).
    q0 : configuration used for every joint outside the digits' grids (neutral by default).
    source : the file the model came from, if any; package_dirs : where meshes are looked up.
    """

    name: str
    model: pin.Model
    digits: dict[str, Digit]
    world_from_hand: np.ndarray
    hand_length: float
    q0: np.ndarray
    source: Path | None = None
    package_dirs: tuple[str, ...] = field(default_factory=tuple)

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
        """Pinocchio frame id of ``name``; raises NotFoundError listing frames."""
        if not self.model.existFrame(name):
            raise NotFoundError("frame", name, [f.name for f in self.model.frames], where=self.name)
        return self.model.getFrameId(name)


def load_hand(
    source: str | os.PathLike,
    spec: HandSpec | str | os.PathLike | None = None,
    *,
    package_dirs: tuple[str, ...] | list[str] = (),
    xacro_args: dict[str, str] | None = None,
) -> Hand:
    """Load a hand from a paper case name or a model file.

    Parameters
    ----------
    source : ``case1`` .. ``case4`` (the paper's hands) or a path to a ``.urdf`` file.
    spec : a HandSpec, or a path to a YAML hand spec; None to read digits from the model.
    package_dirs : folders in which ``package://`` mesh paths are resolved.
    xacro_args : arguments for a ``.xacro`` source.

    Raises
    ------
    ModelError
        The file is missing or malformed; the message names it.
    SpecError, NotFoundError
        The spec names joints or frames the model does not have.
    """
    text = str(source)
    if text in paper.CASES:
        path = paper.case_urdf(text)
        model = _build_urdf(path)
        hand_spec = spec_from_names(model)
        assert hand_spec is not None, f"{path} does not follow handpinch naming"
        hand_spec = HandSpec(digits=hand_spec.digits, hand_length=paper.HAND_LENGTH, name=text)
        return build_hand(model, hand_spec, source=path, package_dirs=tuple(package_dirs))
    path = Path(source)
    if not path.exists():
        raise ModelError(f"{path}: no such file (expected a URDF, or one of {', '.join(paper.CASES)})")
    model = _build_urdf(path)
    if spec is None:
        hand_spec = spec_from_names(model)
        if hand_spec is None:
            raise SpecError(f"{path}: cannot tell which joints form which digit; give a hand spec")
    elif isinstance(spec, HandSpec):
        hand_spec = spec
    else:
        raise SpecError(f"{spec}: hand spec files are not supported yet")
    if hand_spec.name is None:
        hand_spec = HandSpec(**{**hand_spec.__dict__, "name": path.stem})
    dirs = tuple(package_dirs) or (str(path.parent),)
    return build_hand(model, hand_spec, source=path, package_dirs=dirs)


def _build_urdf(path: Path) -> pin.Model:
    if path.is_dir():
        raise ModelError(f"{path}: is a folder, not a URDF file")
    try:
        return pin.buildModelFromUrdf(str(path), mimic=True)
    except Exception as exc:  # Pinocchio raises ValueError/RuntimeError with urdfdom's text
        reason = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise ModelError(f"{path}: not a valid URDF: {reason}") from None


def build_hand(
    model: pin.Model,
    spec: HandSpec,
    *,
    source: Path | None = None,
    package_dirs: tuple[str, ...] = (),
) -> Hand:
    """Resolve a HandSpec against a Pinocchio model into a Hand."""
    name = spec.name or model.name or "hand"
    where = str(source) if source else name
    q0 = pin.neutral(model)
    data = model.createData()
    pin.framesForwardKinematics(model, data, q0)
    world_from_hand = _hand_placement(model, data, spec, where)
    digits = {}
    for digit_name, digit_spec in spec.digits.items():
        digits[digit_name] = _resolve_digit(model, data, digit_spec, where)
    hand_length = spec.hand_length
    if hand_length is None:
        hand_length = _estimate_hand_length(model, data, digits, world_from_hand)
    if not np.isfinite(hand_length) or hand_length <= 0:
        raise SpecError(f"{where}: hand length must be positive, got {hand_length}")
    return Hand(
        name=name,
        model=model,
        digits=digits,
        world_from_hand=world_from_hand,
        hand_length=float(hand_length),
        q0=q0,
        source=source,
        package_dirs=package_dirs,
    )


def _hand_placement(model: pin.Model, data: pin.Data, spec: HandSpec, where: str) -> np.ndarray:
    if spec.hand_frame is not None:
        if not model.existFrame(spec.hand_frame):
            raise NotFoundError("frame", spec.hand_frame, [f.name for f in model.frames], where)
        return data.oMf[model.getFrameId(spec.hand_frame)].homogeneous.copy()
    placement = np.eye(4)
    if spec.hand_rotation is not None:
        rotation = np.asarray(spec.hand_rotation, dtype=float)
        if rotation.shape != (3, 3) or not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-6):
            raise SpecError(f"{where}: hand_rotation must be a 3x3 rotation matrix")
        placement[:3, :3] = rotation
    if spec.hand_origin is not None:
        placement[:3, 3] = np.asarray(spec.hand_origin, dtype=float)
    return placement


def _resolve_digit(model: pin.Model, data: pin.Data, spec: DigitSpec, where: str) -> Digit:
    joint_names = [model.names[j] for j in range(1, model.njoints)]
    ids = []
    for joint in spec.joints:
        if not model.existJointName(joint):
            raise NotFoundError("joint", joint, joint_names, where=f"{where} (digit {spec.name})")
        jid = model.getJointId(joint)
        if model.joints[jid].nv != 1 or model.joints[jid].nq == 0:
            raise SpecError(
                f"{where}: joint '{joint}' of digit {spec.name} is not a 1-DoF independent joint"
            )
        ids.append(jid)
    if not ids:
        raise SpecError(f"{where}: digit {spec.name} has no movable joint")
    frame_names = [f.name for f in model.frames]
    if not model.existFrame(spec.tip):
        raise NotFoundError("frame", spec.tip, frame_names, where=f"{where} (tip of {spec.name})")
    tip_joint = model.frames[model.getFrameId(spec.tip)].parentJoint
    supports = list(model.supports[tip_joint])
    for joint, jid in zip(spec.joints, ids, strict=True):
        if jid not in supports:
            raise SpecError(
                f"{where}: joint '{joint}' is not on the chain from the root to '{spec.tip}'"
            )
    # The grid's axes run root to tip whatever order the spec lists the joints in.
    order = sorted(range(len(ids)), key=lambda k: supports.index(ids[k]))
    ids = [ids[k] for k in order]
    spec = DigitSpec(**{**spec.__dict__, "joints": tuple(spec.joints[k] for k in order)})
    start = supports.index(ids[0])
    chain = tuple(supports[start:])
    distal = spec.distal or model.names[tip_joint]
    if not model.existFrame(distal):
        raise NotFoundError("frame", distal, frame_names, where=f"{where} (distal of {spec.name})")
    points = spec.points or _default_points(model, chain, spec.tip)
    for frame in points:
        if not model.existFrame(frame):
            raise NotFoundError("frame", frame, frame_names, where=f"{where} (points of {spec.name})")
    lower, upper = [], []
    for joint, jid in zip(spec.joints, ids, strict=True):
        lo, hi = spec.ranges.get(joint, _model_range(model, jid))
        if not (np.isfinite(lo) and np.isfinite(hi)):
            raise SpecError(
                f"{where}: joint '{joint}' has no finite range (continuous?); give one in the spec"
            )
        if lo > hi:
            raise SpecError(f"{where}: joint '{joint}' has an inverted range [{lo}, {hi}]")
        lower.append(lo)
        upper.append(hi)
    return Digit(
        name=spec.name,
        joints=tuple(spec.joints),
        lower=np.array(lower, dtype=float),
        upper=np.array(upper, dtype=float),
        chain=chain,
        distal=distal,
        tip=spec.tip,
        points=tuple(points),
    )


def _model_range(model: pin.Model, jid: int) -> tuple[float, float]:
    joint = model.joints[jid]
    if joint.nq == 2:  # continuous (unbounded revolute): no range in the model
        return (float("nan"), float("nan"))
    return float(model.lowerPositionLimit[joint.idx_q]), float(model.upperPositionLimit[joint.idx_q])


def _default_points(model: pin.Model, chain: tuple[int, ...], tip: str) -> tuple[str, ...]:
    """Joint origins of the chain that are distinct phalanx points, then the tip.

    A joint whose successor sits at the same origin (an A/A joint before an F/E joint) is left
    out: the later joint names that point.
    """
    points = []
    for k, jid in enumerate(chain):
        following = chain[k + 1] if k + 1 < len(chain) else None
        if following is not None:
            offset = np.linalg.norm(model.jointPlacements[following].translation)
            if offset < _SAME_POINT:
                continue
        points.append(model.names[jid])
    points.append(tip)
    return tuple(points)


def _estimate_hand_length(
    model: pin.Model, data: pin.Data, digits: dict[str, Digit], world_from_hand: np.ndarray
) -> float:
    """HL: the largest fingertip distance from the hand-frame origin at the reference posture."""
    hand_from_world = np.linalg.inv(world_from_hand)
    lengths = []
    for name, digit in digits.items():
        if name == "thumb":
            continue
        p = data.oMf[model.getFrameId(digit.tip)].translation
        lengths.append(np.linalg.norm(hand_from_world[:3, :3] @ p + hand_from_world[:3, 3]))
    return max(lengths) if lengths else float("nan")

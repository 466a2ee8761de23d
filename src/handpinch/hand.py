"""A hand: its Pinocchio model, which chain is which digit, the hand frame and the hand length."""

from __future__ import annotations

import os
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from . import paper
from .autodetect import detect, thumb_side
from .errors import ModelError, NotFoundError, SpecError
from .loaders import apply_couplings, build_model, lock_outside, open_model
from .spec import DigitSpec, HandSpec, read_spec, spec_from_names, with_name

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
    units : per joint, ``rad`` (revolute) or ``m`` (prismatic).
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
    spec : the complete spec the hand was built from (detected items filled in).
    handedness : ``right`` or ``left``: the side of the hand the thumb is on, whatever frame
        it is evaluated in (a right hand has its thumb on +y_o of a right-handed frame).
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

    def span_m(self, span, unit: str = "hl"):
        """Lengths in model units (metres) from hand lengths (``unit="hl"``) or metres.

        ``span`` is a number or an array; a number gives a float, an array an array.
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
        """Pinocchio frame id of ``name``; raises NotFoundError listing frames."""
        if not self.model.existFrame(name):
            raise NotFoundError("frame", name, [f.name for f in self.model.frames], where=self.name)
        return _point_frame(self.model, name)


def reflect_y(placement: np.ndarray) -> np.ndarray:
    """A 4x4 placement with its y axis reversed: the frame mirrored across its x-z plane."""
    out = np.array(placement, dtype=float)
    out[:3, 1] = -out[:3, 1]
    return out


def _thumb_side_in(model: pin.Model, data: pin.Data, digits: dict[str, Digit],
                  world_from_hand: np.ndarray) -> float:
    """+1 when the thumb lies on +y_o of ``world_from_hand``, -1 on -y_o; +1 without a thumb
    or a finger (``autodetect.thumb_side`` on the digits' base joints and tips, zero posture)."""
    thumb = digits.get("thumb")
    fingers = [d for n, d in digits.items() if n != "thumb"]
    if thumb is None or not fingers:
        return 1.0
    return thumb_side(data.oMi[thumb.chain[0]].translation,
                      data.oMf[frame_by_name(model, thumb.tip)].translation,
                      [data.oMi[d.chain[0]].translation for d in fingers], world_from_hand[:3, 1])


def _unit(unit: str) -> str:
    if unit not in ("hl", "m"):
        raise ValueError(f"unit must be 'hl' (hand lengths) or 'm' (metres), got {unit!r}")
    return unit


def load_hand(
    source: str | os.PathLike,
    spec: HandSpec | str | os.PathLike | None = None,
    *,
    package_dirs: tuple[str, ...] | list[str] = (),
    xacro_args: dict[str, str] | None = None,
    root: str | None = None,
) -> Hand:
    """Load a hand from a paper case name or a model file.

    Parameters
    ----------
    source : ``case1`` .. ``case4`` (the paper's hands) or a path to a ``.urdf``, ``.xacro`` or
        MuJoCo MJCF ``.xml`` file.
    spec : a HandSpec, or a path to a YAML hand spec (``docs/hand-spec.md``); None to detect
        the digits and the hand frame (``handpinch.autodetect``). A spec overrides detection
        item by item.
    package_dirs : folders in which ``package://`` mesh paths are resolved (meshes are only
        read from these and from the model's own folder).
    xacro_args : arguments for a ``.xacro`` source.
    root : a link at which the hand is cut out of a larger robot: joints that do not move that
        link's subtree are locked at their neutral value (overrides the spec's ``root``).

    Raises
    ------
    ModelError
        The file is missing, malformed, unsafe or unusable; the message names it.
    SpecError, NotFoundError
        The spec is malformed or names joints, links or frames the model does not have.
    """
    text = str(source)
    if text in paper.CASES:
        path = paper.case_urdf(text)
        if spec is not None or root is not None:
            source = path  # a spec or a cut applies to the case's URDF like to any other
        else:
            model = pin.buildModelFromUrdf(str(path), mimic=True)
            hand_spec = spec_from_names(model)
            if hand_spec is None:
                raise ModelError(path, "does not follow handpinch's joint naming; rebuild it with handpinch build")
            hand_spec = HandSpec(digits=hand_spec.digits, hand_length=paper.HAND_LENGTH, name=text)
            return build_hand(model, hand_spec, source=path, package_dirs=tuple(package_dirs))
    given = spec if isinstance(spec, HandSpec) or spec is None else read_spec(spec)
    path = Path(source)
    mf = open_model(path, tuple(package_dirs), xacro_args)
    where = str(path)
    model = build_model(mf)
    couplings = {**mf.couplings, **(given.couplings if given else {})}
    model = apply_couplings(model, couplings, where)
    cut = root or (given.root if given else None)
    model = lock_outside(model, cut, where)
    hand_spec = _complete_spec(model, mf, given, where)
    hand_spec = with_name(replace(hand_spec, root=cut, couplings=couplings), path.stem)
    model = _add_tip_frames(model, hand_spec, where)
    dirs = tuple(package_dirs) or (str(path.parent),)
    return build_hand(model, hand_spec, source=path, package_dirs=dirs)


def _complete_spec(model: pin.Model, mf, given: HandSpec | None, where: str) -> HandSpec:
    """The given spec, with whatever it leaves out taken from detection."""
    named = spec_from_names(model)
    if given is None and named is not None and _covers(model, named):
        return named  # handpinch's own naming: the model frame is the hand frame
    needs_detection = (
        given is None
        or not given.digits_given
        or any(not d.joints or (d.tip is None and d.tip_offset is None) for d in given.digits.values())
        or (given.hand_frame is None and given.hand_rotation is None)
    )
    found = detect(model, mf, where) if needs_detection else None
    if given is None:
        given = HandSpec(digits={}, digits_given=False)
    digits = {}
    if given.digits_given:
        for name, d in given.digits.items():
            if not d.joints or (d.tip is None and d.tip_offset is None):
                chain = found.digits.get(name) if found else None
                if chain is None:
                    valid = found.digits if found else ()
                    raise NotFoundError("digit", name, valid, where=f"{where} (detected digits)")
                if not d.joints:
                    d = replace(d, joints=chain.independent)
                if d.tip is None and d.tip_offset is None:
                    d = replace(d, tip=chain.tip_frame or f"{name}_tip", tip_offset=chain.tip_offset)
            digits[name] = d
    else:
        for name, chain in found.digits.items():
            digits[name] = DigitSpec(name=name, joints=chain.independent,
                                     tip=chain.tip_frame or f"{name}_tip", tip_offset=chain.tip_offset)
    joint_names = [model.names[j] for j in range(1, model.njoints)]
    for joint in given.ranges:
        if not model.existJointName(joint):
            raise NotFoundError("joint", joint, joint_names, where=f"{where} (ranges)")
    digits = {
        n: replace(d, ranges={**{j: r for j, r in given.ranges.items() if j in d.joints}, **d.ranges})
        for n, d in digits.items()
    }
    rotation, origin = given.hand_rotation, given.hand_origin
    handedness = found.handedness if found is not None else given.handedness
    if given.hand_frame is None and rotation is None and found is not None:
        rotation = tuple(tuple(float(v) for v in row) for row in found.rotation)
        if origin is None:
            origin = tuple(float(v) for v in found.origin)
    return replace(given, digits=digits, hand_rotation=rotation, hand_origin=origin,
                   digits_given=True, handedness=handedness)


def _point_frame(model: pin.Model, name: str) -> int:
    """Frame id of a digit point: MJCF models often name a body and its joint alike, and digit
    points are joint frames, so a joint frame wins."""
    for kind in (pin.FrameType.JOINT, pin.FrameType.BODY, pin.FrameType.OP_FRAME):
        if model.existFrame(name, kind):
            return model.getFrameId(name, kind)
    return model.getFrameId(name)


def frame_by_name(model: pin.Model, name: str) -> int:
    """Frame id of ``name``, preferring a link (body) frame when a joint has the same name."""
    for kind in (pin.FrameType.BODY, pin.FrameType.JOINT, pin.FrameType.OP_FRAME,
                 pin.FrameType.FIXED_JOINT, pin.FrameType.SENSOR):
        if model.existFrame(name, kind):
            return model.getFrameId(name, kind)
    return model.getFrameId(name)


def _covers(model: pin.Model, spec: HandSpec) -> bool:
    """True when a name-based spec accounts for every independent joint of the model."""
    used = {j for d in spec.digits.values() for j in d.joints}
    free = {model.names[j] for j in range(1, model.njoints) if model.joints[j].nq > 0}
    return free <= used


def _add_tip_frames(model: pin.Model, spec: HandSpec, where: str) -> pin.Model:
    """Add a frame for every tip given as an offset from a link or joint frame."""
    for d in spec.digits.values():
        if d.tip_offset is None or model.existFrame(d.tip):
            continue
        parent, xyz = d.tip_offset
        if not model.existFrame(parent):
            valid = [f.name for f in model.frames]
            raise NotFoundError("frame", parent, valid, where=f"{where} (tip of {d.name})")
        pf = frame_by_name(model, parent)
        frame = model.frames[pf]
        offset = pin.SE3(np.eye(3), np.asarray(xyz, dtype=float))
        joint, placement = frame.parentJoint, frame.placement * offset
        model.addFrame(pin.Frame(d.tip, joint, pf, placement, pin.FrameType.OP_FRAME))
    return model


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
    world_from_hand, handedness = _mirror_left(model, data, digits, world_from_hand, spec.mirror)
    hand_length = spec.hand_length
    if hand_length is None:
        hand_length = _estimate_hand_length(model, data, digits, world_from_hand)
    if not np.isfinite(hand_length) or hand_length <= 0:
        raise SpecError(where, None, f"hand length must be positive, got {hand_length}")
    return Hand(
        name=name,
        model=model,
        digits=digits,
        world_from_hand=world_from_hand,
        hand_length=float(hand_length),
        q0=q0,
        source=source,
        package_dirs=package_dirs,
        spec=spec,
        handedness=handedness,
    )


def _mirror_left(model: pin.Model, data: pin.Data, digits: dict[str, Digit],
                 world_from_hand: np.ndarray, mirror: bool | None) -> tuple[np.ndarray, str]:
    """The hand frame to evaluate in, and the handedness.

    The paper's lateral and tip conditions take the thumb on +y_o (a right hand). A frame with
    the thumb on -y_o is reflected across its x_o-z_o plane (unless ``mirror`` is False), so a
    left hand is evaluated as the right hand it mirrors. Handedness is a property of the model:
    the thumb's side times the frame's orientation (det +1 or -1).
    """
    side = _thumb_side_in(model, data, digits, world_from_hand)
    orientation = 1.0 if np.linalg.det(world_from_hand[:3, :3]) > 0 else -1.0
    handedness = "right" if side * orientation > 0 else "left"
    if side < 0 and mirror is not False:
        world_from_hand = reflect_y(world_from_hand)
    return world_from_hand, handedness


def _hand_placement(model: pin.Model, data: pin.Data, spec: HandSpec, where: str) -> np.ndarray:
    if spec.hand_frame is not None:
        if not model.existFrame(spec.hand_frame):
            raise NotFoundError("frame", spec.hand_frame, [f.name for f in model.frames], where)
        return data.oMf[frame_by_name(model, spec.hand_frame)].homogeneous.copy()
    placement = np.eye(4)
    if spec.hand_rotation is not None:
        rotation = np.asarray(spec.hand_rotation, dtype=float)
        if rotation.shape != (3, 3) or not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-6):
            raise SpecError(where, None, "hand_rotation must be a 3x3 orthonormal matrix "
                           "(a rotation, or its mirror for a left hand)")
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
            raise SpecError(where, None, f"joint '{joint}' of digit {spec.name} is not a 1-DoF independent joint"
            )
        ids.append(jid)
    if not ids:
        raise SpecError(where, None, f"digit {spec.name} has no movable joint")
    frame_names = [f.name for f in model.frames]
    if not model.existFrame(spec.tip):
        raise NotFoundError("frame", spec.tip, frame_names, where=f"{where} (tip of {spec.name})")
    tip_joint = model.frames[_point_frame(model, spec.tip)].parentJoint
    supports = list(model.supports[tip_joint])
    for joint, jid in zip(spec.joints, ids, strict=True):
        if jid not in supports:
            raise SpecError(where, None, f"joint '{joint}' is not on the chain from the root to '{spec.tip}'"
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
            raise SpecError(where, None, f"joint '{joint}' has no finite range (continuous?); give one in the spec"
            )
        if lo > hi:
            raise SpecError(where, None, f"joint '{joint}' has an inverted range [{lo}, {hi}]")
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
        units=tuple("m" if _is_prismatic(model.joints[jid]) else "rad" for jid in ids),
    )


def _is_prismatic(joint) -> bool:
    # Pinocchio names its prismatic joints JointModelPX/PY/PZ and JointModelPrismaticUnaligned.
    name = joint.shortname()
    return name.startswith("JointModelP") and not name.startswith("JointModelPlanar")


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
    """HL: the largest fingertip height along z_o above the hand-frame origin, zero posture.

    Fingers only (the thumb is excluded); with no finger, the thumb tip is used.
    """
    hand_from_world = np.linalg.inv(world_from_hand)
    lengths = []
    names = [n for n in digits if n != "thumb"] or list(digits)
    for name in names:
        p = data.oMf[frame_by_name(model, digits[name].tip)].translation
        lengths.append(float((hand_from_world[:3, :3] @ p + hand_from_world[:3, 3])[2]))
    return max(lengths) if lengths else float("nan")

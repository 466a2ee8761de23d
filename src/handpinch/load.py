"""Loading a hand: model file -> Pinocchio model -> completed spec -> Hand.

``load_hand`` reads a file (or names a paper case), applies couplings and ``--root``, fills in
whatever the spec leaves out from detection (``autodetect``), adds the tip frames the model
lacks and hands over to ``build_hand``, which resolves the complete spec against the model and
keeps the fully resolved spec in ``Hand.spec``.
"""

from __future__ import annotations

import os
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin

from . import couplings as coupling
from . import paper
from .autodetect import Detection, detect, thumb_side
from .errors import ModelError, NotFoundError, SpecError
from .hand import Digit, Hand, frame_id, reflect_y, to_frame
from .loaders import ModelFile, apply_couplings, build_model, lock_outside, open_model
from .spec import DigitSpec, HandSpec, read_spec, spec_from_names, with_name

__all__ = ["build_hand", "load_hand"]

# Joint origins closer than this (in model units) are one phalanx point.
_SAME_POINT = 1e-9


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
    SpecError, NotFoundError, FrameNotFound
        The spec is malformed or names joints, links or frames the model does not have.
    """
    text = str(source)
    if text in paper.CASES:
        path = paper.case_urdf(text)
        if spec is None and root is None:
            return _paper_hand(text, path, tuple(package_dirs))
        source = path  # a spec or a cut applies to the case's URDF like to any other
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


def _paper_hand(case: str, path: Path, package_dirs: tuple[str, ...]) -> Hand:
    model = pin.buildModelFromUrdf(str(path), mimic=True)
    named = spec_from_names(model)
    if named is None:
        raise ModelError(path, "does not follow handpinch's joint naming; rebuild it with handpinch build")
    spec = HandSpec(digits=named.digits, hand_length=paper.HAND_LENGTH, name=case)
    return build_hand(model, spec, source=path, package_dirs=package_dirs)


def _needs_detection(given: HandSpec | None) -> bool:
    return (
        given is None
        or not given.digits_given
        or any(not d.joints or (d.tip is None and d.tip_offset is None) for d in given.digits.values())
        or (given.hand_frame is None and given.hand_rotation is None)
    )


def _complete_spec(model: pin.Model, mf: ModelFile, given: HandSpec | None, where: str) -> HandSpec:
    """The given spec, with whatever it leaves out taken from detection."""
    named = spec_from_names(model)
    if given is None and named is not None and _covers(model, named):
        return named  # handpinch's own naming: the model frame is the hand frame
    found = detect(model, mf, where) if _needs_detection(given) else None
    if given is None:
        given = HandSpec(digits={}, digits_given=False)
    digits = _complete_digits(given, found, where)
    joint_names = [model.names[j] for j in range(1, model.njoints)]
    for joint in given.ranges:
        if not model.existJointName(joint):
            raise NotFoundError("joint", joint, joint_names, where=f"{where} (ranges)")
    rotation, origin = given.hand_rotation, given.hand_origin
    if given.hand_frame is None and rotation is None and found is not None:
        rotation = tuple(tuple(float(v) for v in row) for row in found.rotation)
        if origin is None:
            x, y, z = (float(v) for v in found.origin)
            origin = (x, y, z)
    return replace(given, digits=digits, hand_rotation=rotation, hand_origin=origin,
                   digits_given=True)


def _complete_digits(given: HandSpec, found: Detection | None, where: str) -> dict[str, DigitSpec]:
    """The given digits with detected joints and tips where they have none, or all detected."""
    if not given.digits_given:
        if found is None:
            raise ModelError(where, "no digits given and none detected")
        return {
            name: DigitSpec(name=name, joints=chain.independent,
                            tip=chain.tip_frame or f"{name}_tip", tip_offset=chain.tip_offset)
            for name, chain in found.digits.items()
        }
    digits = {}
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
    return digits


def _covers(model: pin.Model, spec: HandSpec) -> bool:
    """True when a name-based spec accounts for every independent joint of the model."""
    used = {j for d in spec.digits.values() for j in d.joints}
    free = {model.names[j] for j in range(1, model.njoints) if model.joints[j].nq > 0}
    return free <= used


def _add_tip_frames(model: pin.Model, spec: HandSpec, where: str) -> pin.Model:
    """Add a frame for every tip given as an offset from a link or joint frame."""
    for d in spec.digits.values():
        if d.tip_offset is None or d.tip is None or model.existFrame(d.tip):
            continue
        parent, xyz = d.tip_offset
        pf = frame_id(model, parent, where=f"{where} (digits.{d.name}.tip.parent)")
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
    """Resolve a HandSpec against a Pinocchio model into a Hand.

    The Hand's ``spec`` is the spec fully resolved: every digit's joints (root to tip), ranges,
    tip, distal frame and points, the hand frame as rotation and origin, the hand length and
    the handedness, so that it alone reproduces the Hand on the same model.

    Raises
    ------
    SpecError, NotFoundError, FrameNotFound
        The spec names joints or frames the model lacks, or values it cannot use.
    """
    name = spec.name or model.name or "hand"
    where = str(source) if source else name
    cross = coupling.cross_table(model, spec.couplings, where)
    q0 = coupling.set_followers(model, cross, pin.neutral(model))
    data = model.createData()
    pin.framesForwardKinematics(model, data, q0)
    world_from_hand = _hand_placement(model, data, spec, where)
    digits = {n: _resolve_digit(model, spec, d, where, cross) for n, d in spec.digits.items()}
    world_from_hand, handedness = _mirror_left(model, data, digits, world_from_hand, spec.mirror)
    hand_length = spec.hand_length
    if hand_length is None:
        hand_length = _estimate_hand_length(model, data, digits, world_from_hand)
    if not np.isfinite(hand_length) or hand_length <= 0:
        raise SpecError(where, "hand_length", f"must be positive, got {hand_length}")
    resolved = _resolved_spec(spec, name, digits, world_from_hand, float(hand_length), handedness)
    return Hand(
        name=name,
        model=model,
        digits=digits,
        world_from_hand=world_from_hand,
        hand_length=float(hand_length),
        q0=q0,
        source=source,
        package_dirs=package_dirs,
        spec=resolved,
        handedness=handedness,
        couplings=cross,
    )


def _resolved_spec(
    spec: HandSpec, name: str, digits: dict[str, Digit], world_from_hand: np.ndarray,
    hand_length: float, handedness: str,
) -> HandSpec:
    """The spec with every item read off the resolved hand."""
    resolved = {
        n: DigitSpec(
            name=n, joints=d.joints, tip=d.tip, distal=d.distal, points=d.points,
            ranges={j: (float(lo), float(hi)) for j, lo, hi in zip(d.joints, d.lower, d.upper, strict=True)},
            tip_offset=spec.digits[n].tip_offset,
        )
        for n, d in digits.items()
    }
    x, y, z = (float(v) for v in world_from_hand[:3, 3])
    return replace(
        spec, digits=resolved, name=name, hand_frame=None,
        hand_rotation=tuple(tuple(float(v) for v in row) for row in world_from_hand[:3, :3]),
        hand_origin=(x, y, z), hand_length=hand_length, ranges={}, digits_given=True,
        handedness=handedness,
    )


def _thumb_side_in(model: pin.Model, data: pin.Data, digits: dict[str, Digit],
                   world_from_hand: np.ndarray) -> float:
    """+1 when the thumb lies on +y_o of ``world_from_hand``, -1 on -y_o; +1 without a thumb
    or a finger (``autodetect.thumb_side`` on the digits' base joints and tips, zero posture)."""
    thumb = digits.get("thumb")
    fingers = [d for n, d in digits.items() if n != "thumb"]
    if thumb is None or not fingers:
        return 1.0
    return thumb_side(data.oMi[thumb.chain[0]].translation,
                      data.oMf[frame_id(model, thumb.tip)].translation,
                      [data.oMi[d.chain[0]].translation for d in fingers], world_from_hand[:3, 1])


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
        fid = frame_id(model, spec.hand_frame, where=f"{where} (hand_frame)")
        return data.oMf[fid].homogeneous.copy()
    placement = np.eye(4)
    if spec.hand_rotation is not None:
        rotation = np.asarray(spec.hand_rotation, dtype=float)
        if rotation.shape != (3, 3) or not np.allclose(rotation.T @ rotation, np.eye(3), atol=1e-6):
            raise SpecError(where, "hand_frame.rotation", "must be a 3x3 orthonormal matrix "
                            "(a rotation, or its mirror for a left hand)")
        placement[:3, :3] = rotation
    if spec.hand_origin is not None:
        placement[:3, 3] = np.asarray(spec.hand_origin, dtype=float)
    return placement


def _digit_joint_ids(model: pin.Model, spec: DigitSpec, where: str) -> list[int]:
    joint_names = [model.names[j] for j in range(1, model.njoints)]
    key = f"digits.{spec.name}.joints"
    ids = []
    for joint in spec.joints:
        if not model.existJointName(joint):
            raise NotFoundError("joint", joint, joint_names, where=f"{where} ({key})")
        jid = model.getJointId(joint)
        if model.joints[jid].nv != 1 or model.joints[jid].nq == 0:
            raise SpecError(where, key, f"joint '{joint}' is not a 1-DoF independent joint")
        ids.append(jid)
    if not ids:
        raise SpecError(where, key, f"digit {spec.name} has no movable joint")
    return ids


def _resolve_digit(
    model: pin.Model, hand_spec: HandSpec, spec: DigitSpec, where: str, cross: coupling.Couplings
) -> Digit:
    ids = _digit_joint_ids(model, spec, where)
    key = f"digits.{spec.name}"
    if spec.tip is None:
        raise SpecError(where, f"{key}.tip", "no tip frame given or detected")
    tip_joint = model.frames[frame_id(model, spec.tip, where=f"{where} ({key}.tip)")].parentJoint
    supports = list(model.supports[tip_joint])
    for joint, jid in zip(spec.joints, ids, strict=True):
        off_chain_driver = any(d == joint and model.getJointId(f) in supports for f, (d, _, _) in cross.items())
        if jid not in supports and not off_chain_driver:
            raise SpecError(where, f"{key}.joints", f"joint '{joint}' is not on the chain from the root "
                            f"to '{spec.tip}'")
    # The grid's axes run root to tip whatever order the spec lists the joints in; a
    # cross-branch follower's axis is its driver's.
    joints, positions, driven = coupling.digit_axes(model, spec.joints, supports, cross, where, spec.name)
    ids = [model.getJointId(j) for j in joints]
    chain = tuple(supports[positions[0]:])
    distal = spec.distal or model.names[tip_joint]
    frame_id(model, distal, where=f"{where} ({key}.distal)")
    points = spec.points or _default_points(model, chain, spec.tip)
    for frame in points:
        frame_id(model, frame, where=f"{where} ({key}.points)")
    lower, upper = [], []
    for joint, jid in zip(joints, ids, strict=True):
        given = spec.ranges.get(joint, hand_spec.ranges.get(joint))
        lo, hi = given if given is not None else _model_range(model, jid)
        if not (np.isfinite(lo) and np.isfinite(hi)):
            raise SpecError(where, f"{key}.ranges.{joint}",
                            f"joint '{joint}' has no finite range (continuous?); give one in the spec")
        if lo > hi:
            raise SpecError(where, f"{key}.ranges.{joint}", f"joint '{joint}' has an inverted range [{lo}, {hi}]")
        lower.append(lo)
        upper.append(hi)
    return Digit(
        name=spec.name,
        joints=joints,
        lower=np.array(lower, dtype=float),
        upper=np.array(upper, dtype=float),
        chain=chain,
        distal=distal,
        tip=spec.tip,
        points=tuple(points),
        units=tuple("m" if _is_prismatic(model.joints[jid]) else "rad" for jid in ids),
        driven=driven,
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

    Fingers only (the thumb is excluded); with no finger, the thumb tip is used. The tip is
    the frame the digit is sampled at (``frame_id``), so HL and the samples agree.
    """
    hand_from_world = np.linalg.inv(world_from_hand)
    names = [n for n in digits if n != "thumb"] or list(digits)
    lengths = [float(to_frame(hand_from_world, data.oMf[frame_id(model, digits[n].tip)].translation)[2])
               for n in names]
    return max(lengths) if lengths else float("nan")

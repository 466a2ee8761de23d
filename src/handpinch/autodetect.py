"""Finding the digits, the thumb, the finger order, the tips and the hand frame of any hand model.

The rules (``docs/hand-spec.md`` repeats them for designers):

- **Palm**: starting at the model root, joints with a single child joint are wrist joints; the
  first joint (or the root) with two or more child joints carries the palm.
- **Digits**: each child joint of the palm starts one serial chain (at a further branching the
  longest branch is followed). A chain without an independent 1-DoF joint is not a digit.
- **Thumb**: a chain whose joint or link names contain ``thumb`` or a ``th`` prefix (``THJ1``,
  ``th_tip``), when exactly one chain does; otherwise geometry: at the zero posture the fingers
  point the same way and the thumb does not, so the thumb is the chain whose base-to-tip
  direction agrees least with the mean direction of the others.
- **Hand frame**: z_o is the mean base-to-tip direction of the fingers at the zero posture;
  the across-palm axis is the principal axis of the finger bases; x_o is perpendicular to both,
  signed so that flexing the fingers (each joint toward the larger end of its range) moves the
  tips toward +x_o (the palm side); y_o = z_o x x_o. The origin is the thumb's base joint (the
  paper puts the thumb base at P_o), or the centroid of the finger bases for a hand without
  thumb. A right hand then has its thumb on +y_o; a left hand on -y_o (``handedness``), and
  ``handpinch.hand`` reflects a left hand's frame so that it is evaluated as its mirror image.
- **Finger order**: index..little by name (``index``/``ff``, ``middle``/``mf``, ``ring``/``rf``,
  ``little``/``pinky``/``lf``/``pf``) when every finger has a distinct one, else by position
  across the palm starting next to the thumb.
- **Tip**: a frame on the distal joint whose name contains ``tip`` (the farthest one along the
  distal link), else the end of the distal link's geometry along the direction of the last
  phalanx, else the last joint offset repeated once more along that direction.
"""

from __future__ import annotations

import re
from collections.abc import Iterable, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .errors import ModelError
from .hand import frame_id
from .loaders.geometry import LinkGeometry, distal_points, link_geometry
from .loaders.modelfile import ModelFile

FINGERS = ("index", "middle", "ring", "little")
_HINTS = {
    "thumb": ("thumb", "th"),
    "index": ("index", "ff", "if", "first"),
    "middle": ("middle", "mf"),
    "ring": ("ring", "rf"),
    "little": ("little", "pinky", "pinkie", "lf", "pf"),
}


@dataclass(frozen=True)
class Chain:
    """One serial chain hanging from the palm: joint ids root to tip and names found on it."""

    joints: tuple[int, ...]
    independent: tuple[str, ...]
    base: np.ndarray  # first joint origin, world frame, zero posture
    tip: np.ndarray  # tip point, world frame, zero posture
    tip_frame: str | None  # an existing frame, or None when the tip is an added offset
    tip_offset: tuple[str, tuple[float, float, float]] | None


@dataclass(frozen=True)
class Detection:
    """What detection found: digit name -> chain, and the hand frame in the world frame."""

    digits: dict[str, Chain]
    rotation: np.ndarray  # columns x_o, y_o, z_o in the world frame
    origin: np.ndarray
    handedness: str


def find_chains(model: pin.Model, where: str) -> list[list[int]]:
    """Serial chains (joint ids root to tip) hanging from the palm."""
    children: dict[int, list[int]] = {j: [] for j in range(model.njoints)}
    for j in range(1, model.njoints):
        children[model.parents[j]].append(j)
    size: dict[int, int] = {}
    for j in reversed(range(model.njoints)):
        size[j] = 1 + sum(size[c] for c in children[j])
    palm = 0
    while len(children[palm]) == 1:
        palm = children[palm][0]
    chains = []
    for start in children[palm]:
        chain = [start]
        while children[chain[-1]]:
            chain.append(max(children[chain[-1]], key=lambda c: size[c]))
        if any(_independent(model, j) for j in chain):
            chains.append(chain)
    if len(chains) < 2:
        raise ModelError(where, f"found {len(chains)} digit chain(s) below the palm; a hand needs at "
                         "least two (give the digits in a hand spec, or --root to cut the hand out of "
                         "a larger robot)")
    return chains


def _independent(model: pin.Model, jid: int) -> bool:
    joint = model.joints[jid]
    return joint.nq > 0 and joint.nv == 1 and joint.shortname() != "JointModelMimic"


def _frames_on(model: pin.Model, joints: Iterable[int]) -> list[pin.Frame]:
    ids = set(joints)
    return [f for f in model.frames if f.parentJoint in ids and f.type in (pin.BODY, pin.OP_FRAME)]


def _hint(model: pin.Model, chain: Sequence[int]) -> str | None:
    """Digit name suggested by the chain's joint and link names (the most frequent one)."""
    names = [model.names[j] for j in chain] + [f.name for f in _frames_on(model, chain)]
    votes: dict[str, int] = {}
    for name in names:
        for token in re.split(r"[^a-z0-9]+", name.lower()):
            for digit, prefixes in _HINTS.items():
                if any(token.startswith(p) for p in prefixes) and not token.startswith("thr"):
                    votes[digit] = votes.get(digit, 0) + 1
    return max(votes, key=lambda d: votes[d]) if votes else None


def _tip(
    model: pin.Model, data: pin.Data, geometry: LinkGeometry | None, chain: list[int]
) -> tuple[np.ndarray, str, tuple[float, float, float] | None]:
    """Tip point (world), and the frame it is (offset None), or the parent frame and offset to add.

    Without a tip frame, the tip is the distal geometry's farthest point along the last
    phalanx (``geometry``: the model file's links, meshes included), else the last joint
    offset repeated.

    Frame names are those that ``frame_id`` resolves to the frame meant, so the tip and the
    offset's parent are found again by name when the spec is written out and read back.
    """
    last = chain[-1]
    o_last = data.oMi[last]
    prev = data.oMi[chain[-2]].translation if len(chain) > 1 else data.oMi[model.parents[chain[0]]].translation
    seg = o_last.translation - prev
    length = float(np.linalg.norm(seg))
    direction = seg / length if length > 1e-9 else o_last.rotation[:, 2]
    named = [i for i, f in enumerate(model.frames) if f.parentJoint == last
             and f.type in (pin.BODY, pin.OP_FRAME) and "tip" in f.name.lower()
             and frame_id(model, f.name) == i]
    if named:
        best = max(named, key=lambda i: float((data.oMf[i].translation - o_last.translation) @ direction))
        return data.oMf[best].translation.copy(), model.frames[best].name, None
    local_dir = o_last.rotation.T @ direction
    points = distal_points(model, geometry, last)
    reach = length
    if points is not None and len(points):
        reach = float(np.max(points @ local_dir))
    if not reach > 1e-6:
        reach = max(length, 1e-3)
    offset = local_dir * reach  # in the distal joint's frame
    tip = o_last.act(offset)
    # Express the offset from the distal link when there is one: links are what designers name.
    bodies = [f for f in _frames_on(model, [last]) if f.type == pin.BODY]
    parent = bodies[0].name if bodies else model.names[last]
    if model.frames[frame_id(model, parent)].parentJoint != last:  # the name is another joint's
        parent = model.names[last]
    placement = model.frames[frame_id(model, parent)].placement
    x, y, z = (float(v) for v in placement.actInv(offset))
    return tip, parent, (x, y, z)


def detect(model: pin.Model, mf: ModelFile | None = None, where: str = "hand") -> Detection:
    """Detect digits and the hand frame of a model (see the module docstring for the rules).

    Parameters
    ----------
    model : the Pinocchio model (hand joints movable, everything else locked).
    mf : the ``ModelFile`` it came from, for link geometry; None to skip geometry.
    where : name of the model for messages.
    """
    data = model.createData()
    q0 = pin.neutral(model)
    pin.framesForwardKinematics(model, data, q0)
    chains = []
    geometry = link_geometry(mf)  # each link's geometry read once for all digits
    for ids in find_chains(model, where):
        tip, frame, offset = _tip(model, data, geometry, ids)
        tip_offset = None if offset is None else (frame, offset)
        chains.append(Chain(tuple(ids), tuple(model.names[j] for j in ids if _independent(model, j)),
                            data.oMi[ids[0]].translation.copy(), tip,
                            frame if offset is None else None, tip_offset))
    hints = [_hint(model, c.joints) for c in chains]
    thumb = _find_thumb(chains, hints)
    fingers = [k for k in range(len(chains)) if k != thumb]
    rotation, origin = _hand_frame(model, q0, chains, fingers, thumb)
    y = rotation[:, 1]
    side = 1.0
    if thumb is not None:
        side = thumb_side(chains[thumb].base, chains[thumb].tip, [chains[k].base for k in fingers], y)
    # Next to the thumb first: largest coordinate toward the thumb side.
    fingers.sort(key=lambda k: -side * float(chains[k].base @ y))
    names = _finger_names([hints[k] for k in fingers])
    digits = {"thumb": chains[thumb]} if thumb is not None else {}
    order = {name: chains[k] for name, k in zip(names, fingers, strict=True)}
    digits.update({name: order[name] for name in sorted(order, key=_digit_rank)})
    return Detection(digits, rotation, origin, "right" if side > 0 else "left")


def thumb_side(thumb_base: np.ndarray, thumb_tip: np.ndarray, finger_bases, y: np.ndarray) -> float:
    """+1 when the thumb (the middle of its base and tip) lies on the +y side of the finger
    bases' centroid, else -1: with x_o toward the palm and z_o along the fingers of a
    right-handed frame, +1 is a right hand and -1 a left hand."""
    thumb_mid = 0.5 * (np.asarray(thumb_base, dtype=float) + np.asarray(thumb_tip, dtype=float))
    bases = np.mean(np.asarray(finger_bases, dtype=float), axis=0)
    return 1.0 if float((thumb_mid - bases) @ np.asarray(y, dtype=float)) >= 0 else -1.0


def _digit_rank(name: str) -> int:
    order = ("thumb", *FINGERS)
    return order.index(name) if name in order else len(order)


def _find_thumb(chains: list[Chain], hints: list[str | None]) -> int | None:
    named = [k for k, h in enumerate(hints) if h == "thumb"]
    if len(named) == 1:
        return named[0]
    dirs = [_unit(c.tip - c.base) for c in chains]
    if len(chains) == 2:
        return None  # two chains: nothing tells a thumb from a finger without names
    score = []
    for k in range(len(chains)):
        others = _unit(np.sum([d for i, d in enumerate(dirs) if i != k], axis=0))
        score.append(float(dirs[k] @ others))
    return int(np.argmin(score))


def _finger_names(hints: list[str | None]) -> list[str]:
    if len(hints) > len(FINGERS):
        return [f"finger{k + 1}" for k in range(len(hints))]
    if all(h in FINGERS for h in hints) and len(set(hints)) == len(hints):
        return list(hints)  # type: ignore[arg-type]
    return list(FINGERS[: len(hints)])


def _unit(v: np.ndarray) -> np.ndarray:
    n = float(np.linalg.norm(v))
    return v / n if n > 1e-12 else v


def _hand_frame(model, q0, chains, fingers, thumb) -> tuple[np.ndarray, np.ndarray]:
    z = _unit(np.sum([_unit(chains[k].tip - chains[k].base) for k in fingers], axis=0))
    bases = np.array([chains[k].base for k in fingers])
    if len(fingers) >= 2:
        flat = bases - bases.mean(axis=0)
        flat = flat - np.outer(flat @ z, z)
        across = np.linalg.svd(flat, full_matrices=False)[2][0]
    elif thumb is not None:
        across = chains[thumb].base - bases[0]
        across = across - (across @ z) * z
    else:
        across = np.cross(z, [1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.cross(z, [0.0, 1.0, 0.0])
    x = _unit(np.cross(z, _unit(across)))
    if _flexion(model, q0, chains, fingers) @ x < 0:
        x = -x
    y = np.cross(z, x)
    origin = chains[thumb].base.copy() if thumb is not None else bases.mean(axis=0)
    return np.column_stack([x, y, z]), origin


def _flexion(model, q0, chains, fingers) -> np.ndarray:
    """Sum of fingertip displacements when each joint moves toward the larger end of its range."""
    data0, data = model.createData(), model.createData()
    pin.forwardKinematics(model, data0, q0)
    total = np.zeros(3)
    for k in fingers:
        c = chains[k]
        tip_local = data0.oMi[c.joints[-1]].actInv(c.tip)
        for jid in c.joints:
            if not _independent(model, jid) or model.joints[jid].nq != 1:
                continue
            i = model.joints[jid].idx_q
            lo, hi = model.lowerPositionLimit[i], model.upperPositionLimit[i]
            if not (np.isfinite(lo) and np.isfinite(hi)):
                continue
            q = q0.copy()
            # Flexion ranges are the long side of a joint's range ([-0.26, 1.57] rad).
            q[i] = 0.5 * (hi if abs(hi) >= abs(lo) else lo)
            pin.forwardKinematics(model, data, q)
            total += data.oMi[c.joints[-1]].act(tip_local) - c.tip
    return total

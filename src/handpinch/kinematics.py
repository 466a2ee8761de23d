"""Frame positions of a digit over its whole joint grid, in the hand frame.

A digit is a serial chain and its grid is a Cartesian product, so the placement of the chain's
k-th joint depends only on the grid axes of the joints before it. Placements are composed level
by level with numpy broadcasting (one array axis per grid axis, size 1 until that joint is
reached), and only positions of the requested frames are ever materialised at full grid size:
a frame on joint J is ``p + R @ w(q_J)``, with the rotation R of the joint before J (smaller
than the grid by J's axis) and a small per-sample vector w. Pinocchio's model is the source of
truth for every joint placement, axis, mimic relation and frame placement.
"""

from __future__ import annotations

import os
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .errors import MemoryBudgetError, ModelError
from .grid import JointGrid
from .hand import Digit, Hand

#: Output bytes per configuration and frame (3 float64).
BYTES_PER_POINT = 3 * 8
# Temporaries of one block are kept near this size so that the peak stays close to the output.
_BLOCK_BYTES = 64 * 2**20


@dataclass(frozen=True)
class _Link:
    """One Pinocchio joint of a chain: q = scaling * x[axis] + offset (or fixed at ``offset``)."""

    joint_id: int
    rotation: np.ndarray  # placement in the parent joint frame
    translation: np.ndarray
    axis: np.ndarray  # unit motion axis in the joint frame
    prismatic: bool
    grid_axis: int | None  # None: not driven by the grid, fixed at ``offset``
    scaling: float
    offset: float


@dataclass(frozen=True)
class DigitSamples:
    """Positions of frames of one digit over its grid, in the hand frame.

    Attributes
    ----------
    digit : digit name; grid : the JointGrid sampled.
    positions : frame name -> (N, 3) float64, configurations in the grid's flat (C) order.
    distal_frame, tip_frame, point_frames : which entries are the distal joint, the tip and the
        phalanx points.
    """

    digit: str
    grid: JointGrid
    positions: dict[str, np.ndarray]
    distal_frame: str
    tip_frame: str
    point_frames: tuple[str, ...]

    @property
    def size(self) -> int:
        """Number of configurations."""
        return self.grid.size

    @property
    def distal(self) -> np.ndarray:
        """Distal-joint positions, (N, 3)."""
        return self.positions[self.distal_frame]

    @property
    def tip(self) -> np.ndarray:
        """Fingertip positions, (N, 3)."""
        return self.positions[self.tip_frame]

    def phalanx_points(self) -> np.ndarray:
        """Phalanx points root to tip stacked as (N, P, 3) (a copy)."""
        return np.stack([self.positions[f] for f in self.point_frames], axis=1)


def estimate_bytes(grid: JointGrid, n_frames: int) -> int:
    """Bytes of output that sampling ``n_frames`` frames over ``grid`` allocates."""
    return grid.size * n_frames * BYTES_PER_POINT


def available_memory() -> int:
    """Bytes of memory available to this process now (MemAvailable, or physical memory)."""
    try:
        with open("/proc/meminfo", encoding="ascii") as fh:
            for line in fh:
                if line.startswith("MemAvailable:"):
                    return int(line.split()[1]) * 1024
    except OSError:
        pass
    return os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES")


def check_memory(nbytes: int, what: str, limit: int | None = None) -> None:
    """Refuse an allocation that would not fit, before making it.

    Parameters
    ----------
    nbytes : bytes the request needs.
    what : what is being allocated, for the message.
    limit : budget in bytes; default 80 % of the memory available now, or the
        ``HANDPINCH_MEMORY_LIMIT`` environment variable (bytes).

    Raises
    ------
    MemoryBudgetError
        With the size needed and what to do instead.
    """
    if limit is None:
        env = os.environ.get("HANDPINCH_MEMORY_LIMIT")
        limit = int(float(env)) if env else int(0.8 * available_memory())
    if nbytes > limit:
        raise MemoryBudgetError(
            f"{what} needs {nbytes / 2**30:.2f} GiB but only {limit / 2**30:.2f} GiB may be used; "
            "use a coarser grid (--res res1/res2 or a larger step), fewer frames, "
            "or stream it block by block with handpinch.kinematics.iter_blocks"
        )


def sample_digit(
    hand: Hand,
    digit: str | Digit,
    grid: JointGrid | None = None,
    *,
    resolution: str = "res1",
    frames: Sequence[str] | None = None,
    memory_limit: int | None = None,
) -> DigitSamples:
    """Positions of a digit's frames over its whole grid, in the hand frame.

    Parameters
    ----------
    hand : the hand.
    digit : digit name or Digit.
    grid : the grid; default ``JointGrid.for_digit(digit, resolution)``.
    frames : frames to compute; default the distal joint, the tip and the phalanx points.
    memory_limit : budget in bytes for the output (see ``check_memory``).

    Raises
    ------
    MemoryBudgetError
        Before allocating, when the output would not fit.
    """
    d = hand.digit(digit) if isinstance(digit, str) else digit
    grid = grid if grid is not None else JointGrid.for_digit(d, resolution)
    names = _frame_list(d, frames)
    check_memory(estimate_bytes(grid, len(names)), f"{d.name} positions over {grid.size:,} configurations", memory_limit)
    out = {name: np.empty((grid.size, 3)) for name in names}
    for start, stop, block in iter_blocks(hand, d, grid, frames=names):
        for name in names:
            out[name][start:stop] = block[name]
    return DigitSamples(d.name, grid, out, d.distal, d.tip, d.points)


def iter_blocks(
    hand: Hand,
    digit: str | Digit,
    grid: JointGrid,
    *,
    frames: Sequence[str] | None = None,
    block_bytes: int = _BLOCK_BYTES,
    progress: Callable[[int], None] | None = None,
) -> Iterator[tuple[int, int, dict[str, np.ndarray]]]:
    """Frame positions over a grid, block by block, so any grid size fits in memory.

    Blocks split the grid's first axis, so each block is a contiguous range of flat indices.

    Yields
    ------
    start, stop, positions : flat index range and ``frame -> (stop - start, 3)`` arrays.
    """
    d = hand.digit(digit) if isinstance(digit, str) else digit
    names = _frame_list(d, frames)
    base_r, base_t, links = _chain(hand, d, grid)
    attached = [_attach(hand, links, name) for name in names]
    rest = grid.size // grid.shape[0]
    rows = max(1, block_bytes // max(1, rest * BYTES_PER_POINT * 4))
    first = grid.values[0]
    done = 0
    for lo in range(0, first.size, rows):
        hi = min(first.size, lo + rows)
        values = (first[lo:hi], *grid.values[1:])
        block = _positions(base_r, base_t, links, values, attached)
        start, stop = lo * rest, hi * rest
        yield start, stop, dict(zip(names, block, strict=True))
        done = stop
        if progress is not None:
            progress(done)


def frame_positions(hand: Hand, digit: str | Digit, angles: np.ndarray, frames: Sequence[str] | None = None) -> dict[str, np.ndarray]:
    """Frame positions (hand frame) at explicit joint values ``angles`` of shape (n, k)."""
    d = hand.digit(digit) if isinstance(digit, str) else digit
    a = np.atleast_2d(np.asarray(angles, dtype=float))
    names = _frame_list(d, frames)
    if a.shape[1] != d.dof:
        raise ValueError(f"digit {d.name} has {d.dof} joints, got angles of shape {a.shape}")
    # Each configuration is a 1-sample grid: compose without a Cartesian product.
    grid = JointGrid(d.joints, tuple(np.zeros(1) for _ in d.joints))
    base_r, base_t, links = _chain(hand, d, grid)
    attached = [_attach(hand, links, name) for name in names]
    values = tuple(a[:, k] for k in range(d.dof))
    out = _positions(base_r, base_t, links, values, attached, product=False)
    return dict(zip(names, out, strict=True))


def configuration(hand: Hand, digit: str | Digit, angles: np.ndarray, q: np.ndarray | None = None) -> np.ndarray:
    """A full Pinocchio configuration with the digit's joints set to ``angles`` (shape (k,)).

    Other joints keep their value in ``q`` (default ``hand.q0``); mimic joints follow in
    Pinocchio itself. Continuous joints (nq = 2) are set as (cos, sin).
    """
    d = hand.digit(digit) if isinstance(digit, str) else digit
    q = (hand.q0 if q is None else q).copy()
    for name, value in zip(d.joints, np.asarray(angles, dtype=float), strict=True):
        joint = hand.model.joints[hand.model.getJointId(name)]
        if joint.nq == 2:
            q[joint.idx_q : joint.idx_q + 2] = (np.cos(value), np.sin(value))
        else:
            q[joint.idx_q] = value
    return q


# --------------------------------------------------------------------------- internals


def _frame_list(d: Digit, frames: Sequence[str] | None) -> list[str]:
    if frames is None:
        frames = (d.distal, d.tip, *d.points)
    return list(dict.fromkeys(frames))  # unique, order kept


def _chain(hand: Hand, d: Digit, grid: JointGrid) -> tuple[np.ndarray, np.ndarray, list[_Link]]:
    """The chain's links and the hand-frame placement of the joint it hangs from."""
    model = hand.model
    data = model.createData()
    pin.forwardKinematics(model, data, hand.q0)
    hand_from_world = np.linalg.inv(hand.world_from_hand)
    parent = model.parents[d.chain[0]]
    base = hand_from_world @ data.oMi[parent].homogeneous
    axis_of = {model.getJointId(name): k for k, name in enumerate(grid.joints)}
    mimicked = dict(zip(model.mimicking_joints, model.mimicked_joints, strict=True))
    links = []
    for jid in d.chain:
        joint = model.joints[jid]
        placement = model.jointPlacements[jid]
        ref, scaling, offset = jid, 1.0, 0.0
        if joint.shortname() == "JointModelMimic":
            inner = joint.extract()
            ref, scaling, offset = mimicked[jid], float(inner.scaling), float(inner.offset)
        motion = _motion_axis(model, data, jid)
        if motion is None:
            raise ModelError(f"{hand.name}: joint '{model.names[jid]}' of digit {d.name} is not a 1-DoF joint")
        axis, prismatic = motion
        if ref != jid and scaling != 0.0:  # a mimic's motion subspace is scaling * axis
            axis = axis / scaling
        grid_axis = axis_of.get(ref)
        if grid_axis is None:  # not driven by the grid: frozen at its q0 value
            offset = scaling * _joint_value(model, hand.q0, ref) + offset
            scaling = 0.0
        links.append(
            _Link(jid, placement.rotation.copy(), placement.translation.copy(), axis / np.linalg.norm(axis),
                  prismatic, grid_axis, scaling, offset)
        )
    return base[:3, :3], base[:3, 3], links


def _motion_axis(model: pin.Model, data: pin.Data, jid: int) -> tuple[np.ndarray, bool] | None:
    """Unit axis of a 1-DoF joint from its motion subspace; prismatic if it translates."""
    joint = model.joints[jid]
    if joint.nv != 1 and joint.shortname() != "JointModelMimic":
        return None
    jdata = joint.createData()
    joint.calc(jdata, pin.neutral(model))
    s = np.asarray(jdata.S).reshape(-1)
    linear, angular = s[:3], s[3:]
    if np.linalg.norm(angular) > 1e-12 and np.linalg.norm(linear) < 1e-12:
        return angular, False
    if np.linalg.norm(linear) > 1e-12 and np.linalg.norm(angular) < 1e-12:
        return linear, True
    return None


def _joint_value(model: pin.Model, q: np.ndarray, jid: int) -> float:
    joint = model.joints[jid]
    if joint.nq == 2:
        return float(np.arctan2(q[joint.idx_q + 1], q[joint.idx_q]))
    return float(q[joint.idx_q])


def _attach(hand: Hand, links: list[_Link], frame: str) -> tuple[int, np.ndarray]:
    """(index of the chain link the frame hangs from, frame translation in that joint frame)."""
    f = hand.model.frames[hand.frame_id(frame)]
    ids = [link.joint_id for link in links]
    if f.parentJoint not in ids:
        raise ModelError(f"{hand.name}: frame '{frame}' is not on the digit's chain")
    return ids.index(f.parentJoint), f.placement.translation.copy()


def _rotations(axis: np.ndarray, theta: np.ndarray) -> np.ndarray:
    """Rodrigues: rotations about a unit axis by angles theta, shape theta.shape + (3, 3)."""
    k = np.array([[0.0, -axis[2], axis[1]], [axis[2], 0.0, -axis[0]], [-axis[1], axis[0], 0.0]])
    c, s = np.cos(theta)[..., None, None], np.sin(theta)[..., None, None]
    return np.eye(3) * c + s * k + (1.0 - c) * np.outer(axis, axis)


def _matvec(r: np.ndarray, v: np.ndarray) -> np.ndarray:
    return r[..., :, 0] * v[..., None, 0] + r[..., :, 1] * v[..., None, 1] + r[..., :, 2] * v[..., None, 2]


def _positions(base_r, base_t, links, values, attached, product: bool = True) -> list[np.ndarray]:
    """Positions of the attached frames; ``product`` False evaluates paired samples instead."""
    ndim = len(values)
    shape = tuple(v.size for v in values)
    lead = (1,) * ndim if product else (1,)
    r = base_r.reshape(lead + (3, 3))
    p = base_t.reshape(lead + (3,))
    deepest = max(k for k, _ in attached)
    out: list[np.ndarray | None] = [None] * len(attached)
    for k, link in enumerate(links[: deepest + 1]):
        if link.grid_axis is None:
            q = np.full(lead, link.offset)
        elif product:
            q = link.scaling * values[link.grid_axis] + link.offset
            q = q.reshape(tuple(-1 if a == link.grid_axis else 1 for a in range(ndim)))
        else:
            q = link.scaling * values[link.grid_axis] + link.offset
        if link.prismatic:
            local_r = np.broadcast_to(np.eye(3), q.shape + (3, 3))
            local_t = q[..., None] * link.axis
        else:
            local_r = _rotations(link.axis, q)
            local_t = np.zeros(q.shape + (3,))
        m = link.rotation @ local_r  # joint frame after the motion, in the parent joint frame
        for i, (kk, f_t) in enumerate(attached):
            if kk == k:
                w = link.translation + _matvec(link.rotation, local_t) + _matvec(m, f_t)
                out[i] = p + _matvec(r, w)
        if k < deepest:
            p = p + _matvec(r, link.translation + _matvec(link.rotation, local_t))
            r = r @ m
    full = shape if product else (values[0].size,)
    return [np.broadcast_to(o, full + (3,)).reshape(-1, 3) for o in out]

"""Frame positions of a digit over its whole joint grid, in the hand frame.

A digit is a serial chain and its grid is a Cartesian product, so the placement of the chain's
k-th joint depends only on the grid axes of the joints up to it. Placements are composed level
by level as 3x4 matrices ``[R | p]``, one row per configuration of the axes reached so far.
Adding the n samples of a new axis is one matrix product: the state (P, 12) times a
block-structured (12, n * 12) matrix holding the n joint placements, whose result (P, n * 12) is
already laid out in the grid's C order. A frame position is the same product with a (12, n * 3)
matrix of the frame's point, written straight into the output; axes a frame does not depend on
are columns of that matrix (a small repeat) or a broadcast copy (a large one). Rotations of a
joint are computed once per sample, not per block. Pinocchio's model is the source of truth for
every joint placement, axis, mimic relation and frame placement.
"""

from __future__ import annotations

import math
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
#: Default output per block of ``iter_blocks``, all frames together.
BLOCK_BYTES = 8 * 2**20
# Configurations per unit of work. Units depend on the grid alone, so every position is
# computed by the same sequence of operations whatever the frames asked for or the block size,
# and results are identical to the last bit across calls.
_UNIT = 2**16
# Products are done in row chunks of at most this many multiply-adds: they stay in cache, and
# OpenBLAS runs them on one thread (at or below its 65536 * 4 threshold); on a shared 2-core
# machine its threads made the same product 10x slower.
_CHUNK_MNK = 65536 * 4
# Widest block-structured matrix (columns) before a repeat becomes a broadcast copy instead.
_MAX_COLS = 4096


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


def _format_bytes(n: float) -> str:
    for unit in ("B", "KiB", "MiB", "GiB"):
        if abs(n) < 1024 or unit == "GiB":
            return f"{n:.0f} {unit}" if unit == "B" else f"{n:.2f} {unit}"
        n /= 1024
    raise AssertionError("unreachable")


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
        With the size needed, the budget, and what to do instead.
    """
    if limit is None:
        env = os.environ.get("HANDPINCH_MEMORY_LIMIT")
        limit = int(float(env)) if env else int(0.8 * available_memory())
    if nbytes > limit:
        raise MemoryBudgetError(
            f"{what} needs {_format_bytes(nbytes)} but only {_format_bytes(limit)} may be used; "
            "use a coarser grid (--res res1/res2 or a larger step), fewer frames, "
            "stream it block by block with handpinch.kinematics.iter_blocks, "
            "or raise the budget with HANDPINCH_MEMORY_LIMIT (bytes)"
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
    what = f"{d.name} positions of {len(names)} frames over {grid.size:,} configurations"
    check_memory(estimate_bytes(grid, len(names)), what, memory_limit)
    plan = _Plan.build(hand, d, grid, names)
    out = {name: np.empty((grid.size, 3)) for name in names}
    for start, stop, sel in plan.units():
        plan.fill(sel, [out[name][start:stop] for name in names])
    return DigitSamples(d.name, grid, out, d.distal, d.tip, d.points)


def iter_blocks(
    hand: Hand,
    digit: str | Digit,
    grid: JointGrid,
    *,
    frames: Sequence[str] | None = None,
    block_bytes: int = BLOCK_BYTES,
    progress: Callable[[int], None] | None = None,
) -> Iterator[tuple[int, int, dict[str, np.ndarray]]]:
    """Frame positions over a grid, block by block, so any grid size fits in memory.

    Each block is a contiguous range of flat indices holding about ``block_bytes`` of output
    (at least one unit of up to 65,536 configurations). Values are identical to the last bit
    to those of ``sample_digit``, whatever the block size.

    Yields
    ------
    start, stop, positions : flat index range and ``frame -> (stop - start, 3)`` arrays (new
        arrays for every block, so they may be kept).
    progress : called with the number of configurations done after each block.
    """
    d = hand.digit(digit) if isinstance(digit, str) else digit
    names = _frame_list(d, frames)
    plan = _Plan.build(hand, d, grid, names)
    target = max(1, block_bytes // (BYTES_PER_POINT * len(names)))
    units = plan.units()
    pending = next(units, None)
    while pending is not None:
        group = [pending]
        pending = next(units, None)
        while pending is not None and pending[1] - group[0][0] <= target:
            group.append(pending)
            pending = next(units, None)
        start, stop = group[0][0], group[-1][1]
        block = [np.empty((stop - start, 3)) for _ in names]
        for lo, hi, sel in group:
            plan.fill(sel, [b[lo - start : hi - start] for b in block])
        yield start, stop, dict(zip(names, block, strict=True))
        if progress is not None:
            progress(stop)


def frame_positions(
    hand: Hand, digit: str | Digit, angles: np.ndarray, frames: Sequence[str] | None = None
) -> dict[str, np.ndarray]:
    """Frame positions (hand frame) at explicit joint values ``angles`` of shape (n, k)."""
    d = hand.digit(digit) if isinstance(digit, str) else digit
    a = np.atleast_2d(np.asarray(angles, dtype=float))
    names = _frame_list(d, frames)
    if a.ndim != 2 or a.shape[1] != d.dof:
        raise ValueError(f"digit {d.name} has {d.dof} joints, got angles of shape {a.shape}")
    base, links = _chain(hand, d, d.joints)
    attached = [_attach(hand, links, name) for name in names]
    n = a.shape[0]
    state = np.broadcast_to(base, (n, 3, 4))
    out: list[np.ndarray] = [np.empty(0)] * len(names)
    for k, link in enumerate(links[: max(kk for kk, _ in attached) + 1]):
        x = a[:, link.grid_axis] if link.grid_axis is not None else np.zeros(n)
        q = link.scaling * x + link.offset
        local = _placements(link, q)
        for i, (kk, point) in enumerate(attached):
            if kk == k:
                out[i] = np.matmul(state, local @ point)[..., 0]
        state = np.matmul(state, local)
    return dict(zip(names, out, strict=True))


def configuration(
    hand: Hand, digit: str | Digit, angles: np.ndarray, q: np.ndarray | None = None
) -> np.ndarray:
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


# --------------------------------------------------------------------------- chain from the model


def _frame_list(d: Digit, frames: Sequence[str] | None) -> list[str]:
    if frames is None:
        frames = (d.distal, d.tip, *d.points)
    return list(dict.fromkeys(frames))  # unique, order kept


def _chain(hand: Hand, d: Digit, grid_joints: Sequence[str]) -> tuple[np.ndarray, list[_Link]]:
    """The chain's links and the hand-frame placement (3x4) of the joint it hangs from."""
    model = hand.model
    data = model.createData()
    pin.forwardKinematics(model, data, hand.q0)
    hand_from_world = np.linalg.inv(hand.world_from_hand)
    base = hand_from_world @ data.oMi[model.parents[d.chain[0]]].homogeneous
    axis_of = {model.getJointId(name): k for k, name in enumerate(grid_joints)}
    mimicked = dict(zip(model.mimicking_joints, model.mimicked_joints, strict=True))
    links = []
    for jid in d.chain:
        joint = model.joints[jid]
        placement = model.jointPlacements[jid]
        ref, scaling, offset = jid, 1.0, 0.0
        if joint.shortname() == "JointModelMimic":
            inner = joint.extract()
            ref, scaling, offset = mimicked[jid], float(inner.scaling), float(inner.offset)
        motion = _motion_axis(model, jid)
        if motion is None:
            raise ModelError(
                f"{hand.name}: joint '{model.names[jid]}' of digit {d.name} is not a 1-DoF joint"
            )
        axis, prismatic = motion
        if ref != jid and scaling != 0.0:  # a mimic's motion subspace is scaling * axis
            axis = axis / scaling
        grid_axis = axis_of.get(ref)
        if grid_axis is None:  # not driven by the grid: frozen at its q0 value
            offset = scaling * _joint_value(model, hand.q0, ref) + offset
            scaling = 0.0
        links.append(
            _Link(jid, placement.rotation.copy(), placement.translation.copy(),
                  axis / np.linalg.norm(axis), prismatic, grid_axis, scaling, offset)
        )
    return base[:3, :], links


def _motion_axis(model: pin.Model, jid: int) -> tuple[np.ndarray, bool] | None:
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
    """(index of the link the frame hangs from, homogeneous (4, 1) point in that joint frame)."""
    f = hand.model.frames[hand.frame_id(frame)]
    ids = [link.joint_id for link in links]
    if f.parentJoint not in ids:
        raise ModelError(f"{hand.name}: frame '{frame}' is not on the digit's chain")
    return ids.index(f.parentJoint), np.append(f.placement.translation, 1.0).reshape(4, 1)


def _placements(link: _Link, q: np.ndarray) -> np.ndarray:
    """Placements (n, 4, 4) of the joint frame after motion q, in the parent joint frame."""
    a = np.zeros(q.shape + (4, 4))
    a[..., 3, 3] = 1.0
    if link.prismatic:
        a[..., :3, :3] = link.rotation
        a[..., :3, 3] = link.translation + q[..., None] * (link.rotation @ link.axis)
        return a
    # Rodrigues, once per sample value
    u = link.axis
    k = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
    c, s = np.cos(q)[..., None, None], np.sin(q)[..., None, None]
    a[..., :3, :3] = link.rotation @ (np.eye(3) * c + s * k + (1.0 - c) * np.outer(u, u))
    a[..., :3, 3] = link.translation
    return a


# --------------------------------------------------------------------------- composition on grids


@dataclass(frozen=True)
class _Step:
    """One joint of the chain over the grid.

    ``local`` holds the joint's placement for every sample of ``axis`` (one row if it is not
    driven by the grid); ``points`` the frames hanging from it as (output index, homogeneous
    point per sample (n, 4) in the parent joint frame, the axis that point varies with).
    """

    axis: int | None
    local: np.ndarray
    points: tuple[tuple[int, np.ndarray, int | None], ...]


@dataclass(frozen=True)
class _Plan:
    """What ``fill`` needs for one digit, grid and frame list, computed once."""

    base: np.ndarray  # (3, 4) hand-frame placement of the joint the chain hangs from
    shape: tuple[int, ...]
    steps: tuple[_Step, ...]
    n_out: int

    @classmethod
    def build(cls, hand: Hand, d: Digit, grid: JointGrid, names: Sequence[str]) -> _Plan:
        base, links = _chain(hand, d, grid.joints)
        attached = [_attach(hand, links, name) for name in names]
        steps = []
        for k, link in enumerate(links[: max(kk for kk, _ in attached) + 1]):
            if link.grid_axis is None:
                q = np.array([link.offset])
            else:
                q = link.scaling * grid.values[link.grid_axis] + link.offset
            local = _placements(link, q)
            axis = link.grid_axis if q.size > 1 else None
            if axis is None:
                local = local[:1]
            points = []
            for i, (kk, point) in enumerate(attached):
                if kk == k:
                    h = (local @ point)[..., 0]
                    # A point on a revolute axis through the joint origin does not move with it.
                    same = bool(np.all(h == h[:1]))
                    points.append((i, h[:1] if same else h, None if same else axis))
            steps.append(_Step(axis, local, tuple(points)))
        return cls(base, grid.shape, tuple(steps), len(names))

    def units(self) -> Iterator[tuple[int, int, tuple[slice, ...]]]:
        """Sub-grids (flat start, flat stop, a slice per axis) of up to ``_UNIT`` configurations.

        Trailing axes that fit are taken whole, the next axis is sliced and the leading ones
        are single samples, so every unit is a Cartesian product and a contiguous flat range.
        """
        target = _UNIT
        shape = self.shape
        j = len(shape)
        while j > 0 and math.prod(shape[j - 1 :]) <= target:
            j -= 1
        if j == 0:
            yield 0, math.prod(shape), tuple(slice(0, n) for n in shape)
            return
        inner = math.prod(shape[j:])
        rows = max(1, target // inner)
        rows = math.ceil(shape[j - 1] / math.ceil(shape[j - 1] / rows))  # even blocks
        whole = tuple(slice(0, n) for n in shape[j:])
        start = 0
        for outer in np.ndindex(*shape[: j - 1]):
            lead = tuple(slice(o, o + 1) for o in outer)
            for lo in range(0, shape[j - 1], rows):
                hi = min(shape[j - 1], lo + rows)
                stop = start + (hi - lo) * inner
                yield start, stop, (*lead, slice(lo, hi), *whole)
                start = stop

    def fill(self, sel: tuple[slice, ...], outs: Sequence[np.ndarray]) -> None:
        """Write the positions over the sub-grid ``sel`` into ``outs`` ((n, 3) per frame)."""
        shape = tuple(s.stop - s.start for s in sel)
        state, m = self.base.reshape(1, 12), 0  # one row per configuration of axes < m
        for n, step in enumerate(self.steps):
            for i, h, axis in step.points:
                _write_point(state, m, axis, h if axis is None else h[sel[axis]], shape, outs[i])
            if n + 1 < len(self.steps):
                local = step.local if step.axis is None else step.local[sel[step.axis]]
                state, m = _advance(state, m, step.axis, local, shape)


def _spread(
    a: np.ndarray, axis: int | None, shape: tuple[int, ...], first: int, last: int
) -> np.ndarray:
    """Rows of ``a`` (per sample of ``axis``) laid out over the axes first..last-1, C order."""
    sub = shape[first:last]
    if axis is None:
        return np.broadcast_to(a[0], (math.prod(sub), *a.shape[1:]))
    view = a.reshape(tuple(-1 if k == axis else 1 for k in range(first, last)) + a.shape[1:])
    return np.broadcast_to(view, sub + a.shape[1:]).reshape(math.prod(sub), *a.shape[1:])


def _kron(a: np.ndarray) -> np.ndarray:
    """(12, M * 3 * C) matrix taking a flat 3x4 ``[R | p]`` to the M products ``[R | p] @ a[m]``.

    ``a`` is (M, 4, C): C = 4 for placements, C = 1 for points; the result is laid out as
    (M, 3, C), so a whole block of configurations comes out in the grid's C order.
    """
    m, _, c = a.shape
    g = np.zeros((3, 4, m, 3, c))
    at = a.transpose(1, 0, 2)
    for i in range(3):
        g[i, :, :, i, :] = at
    return g.reshape(12, m * 3 * c)


def _gather(
    state: np.ndarray, axis: int, a: np.ndarray, shape: tuple[int, ...], m: int
) -> np.ndarray:
    """``[R | p] @ a[s]`` where s is each row's own sample of an axis already in the state."""
    n, post = shape[axis], math.prod(shape[axis + 1 : m])
    view = state.reshape(-1, n, post, 3, 4)
    return np.matmul(view, a[None, :, None]).reshape(state.shape[0], -1)


def _advance(
    state: np.ndarray, m: int, axis: int | None, local: np.ndarray, shape: tuple[int, ...]
) -> tuple[np.ndarray, int]:
    """Compose the state with one joint's placements; returns the new state and axes covered."""
    if axis is None:
        return _product(state.reshape(-1, 4), local[0]).reshape(-1, 12), m
    if axis < m:  # a mimic joint following an axis already reached
        return _gather(state, axis, local, shape, m), m
    g = _kron(_spread(local, axis, shape, m, axis + 1))
    return _product(state, g).reshape(-1, 12), axis + 1


def _write_point(
    state: np.ndarray, m: int, axis: int | None, h: np.ndarray, shape: tuple[int, ...],
    out: np.ndarray,
) -> None:
    """Positions ``[R | p] @ h`` of one frame over the sub-grid, straight into ``out``."""
    rows = state.shape[0]
    if axis is not None and axis < m:
        small = _gather(state, axis, h[..., None], shape, m).reshape(rows, 3)
        _repeat(small, math.prod(shape[m:]), out)
        return
    cols = math.prod(shape[m:])
    if cols * 3 <= _MAX_COLS:  # every remaining axis as columns of one product
        k = _kron(_spread(h[..., None], axis, shape, m, len(shape)))
        _product(state, k, out.reshape(rows, cols * 3))
        return
    span = m if axis is None else axis + 1
    small = _product(state, _kron(_spread(h[..., None], axis, shape, m, span)))
    _repeat(small.reshape(-1, 3), math.prod(shape[span:]), out)


def _product(a: np.ndarray, b: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
    """``a @ b`` (into ``out``) in row chunks of at most ``_CHUNK_MNK`` multiply-adds."""
    if out is None:
        out = np.empty((a.shape[0], b.shape[1]))
    rows = max(1, _CHUNK_MNK // (a.shape[1] * b.shape[1]))
    for lo in range(0, a.shape[0], rows):
        np.matmul(a[lo : lo + rows], b, out=out[lo : lo + rows])
    return out


def _repeat(pos: np.ndarray, times: int, out: np.ndarray) -> None:
    """out = each row of ``pos`` repeated ``times`` times in a row (C order)."""
    if times == 1:
        out[...] = pos
        return
    # Tile by a divisor of ``times`` so that the broadcast copy runs over long contiguous rows.
    width = next(w for w in range(min(times, _MAX_COLS // 3), 0, -1) if times % w == 0)
    tiled = np.tile(pos, (1, width))
    np.copyto(out.reshape(pos.shape[0], times // width, width * 3), tiled[:, None, :])

"""Placements of a serial chain composed over a Cartesian joint grid (used by ``kinematics``).

A digit is a serial chain and its grid is a Cartesian product, so the placement of the chain's
k-th joint depends only on the grid axes of the joints up to it. Placements are composed level
by level as 3x4 matrices ``[R | p]``, one row per configuration of the axes reached so far.
Adding the n samples of a new axis is one matrix product: the state (P, 12) times a
block-structured (12, n * 12) matrix holding the n joint placements, whose result (P, n * 12) is
already laid out in the grid's C order. A frame position is the same product with a (12, n * 3)
matrix of the frame's point, written straight into the output; axes a frame does not depend on
are columns of that matrix (a small repeat) or a broadcast copy (a large one). Rotations of a
joint are computed once per sample, not per block. Pinocchio's model is the source of truth for
every joint placement, axis, mimic relation and frame placement; cross-branch couplings, which
Pinocchio cannot express, come from ``hand.couplings`` (``handpinch.couplings``).
"""

from __future__ import annotations

import math
from collections.abc import Iterator, Sequence
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .errors import ModelError
from .grid import JointGrid
from .hand import Digit, Hand

# Configurations per unit of work. Units depend on the grid alone, so every position is
# computed by the same sequence of operations whatever the frames asked for or the block size,
# and results are identical to the last bit across calls.
UNIT = 2**16
# Products are done in row chunks of at most this many multiply-adds: they stay in cache, and
# OpenBLAS runs them on one thread (at or below its 65536 * 4 threshold); on a shared 2-core
# machine its threads made the same product 10x slower.
_CHUNK_MNK = 65536 * 4
# Widest block-structured matrix (columns) before a repeat becomes a broadcast copy instead.
_MAX_COLS = 4096


@dataclass(frozen=True)
class Link:
    """One Pinocchio joint of a chain: q = scaling * x[axis] + offset (or fixed at ``offset``)."""

    joint_id: int
    rotation: np.ndarray  # placement in the parent joint frame
    translation: np.ndarray
    axis: np.ndarray  # unit motion axis in the joint frame
    prismatic: bool
    grid_axis: int | None  # None: not driven by the grid, fixed at ``offset``
    scaling: float
    offset: float


def chain(hand: Hand, d: Digit, grid_joints: Sequence[str]) -> tuple[np.ndarray, list[Link]]:
    """The chain's links and the hand-frame placement (3x4) of the joint it hangs from."""
    model = hand.model
    data = model.createData()
    pin.forwardKinematics(model, data, hand.q0)
    # For a left hand this is a reflection (det -1). Only positions are read from the products,
    # and a reflection maps them like any affine map; no rotation is re-orthonormalised.
    base = hand.hand_from_world @ data.oMi[model.parents[d.chain[0]]].homogeneous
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
            raise ModelError(hand.name, f"joint '{model.names[jid]}' of digit {d.name} is not a 1-DoF joint",
                             joint=model.names[jid])
        axis, prismatic = motion
        if ref != jid and scaling != 0.0:  # a mimic's motion subspace is scaling * axis
            axis = axis / scaling
        # A cross-branch follower (or a mimic of one) moves with its driver's grid axis.
        driver = hand.couplings.get(model.names[ref])
        if driver is not None:
            ref, scaling, offset = model.getJointId(driver[0]), scaling * driver[1], scaling * driver[2] + offset
        grid_axis = axis_of.get(ref)
        if grid_axis is None:  # not driven by the grid: frozen at its q0 value
            offset = scaling * _joint_value(model, hand.q0, ref) + offset
            scaling = 0.0
        links.append(
            Link(
                jid,
                placement.rotation.copy(),
                placement.translation.copy(),
                axis / np.linalg.norm(axis),
                prismatic,
                grid_axis,
                scaling,
                offset,
            )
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


def attach(hand: Hand, links: list[Link], frame: str) -> tuple[int, np.ndarray]:
    """(index of the link the frame hangs from, homogeneous (4, 1) point in that joint frame)."""
    f = hand.model.frames[hand.frame_id(frame)]
    ids = [link.joint_id for link in links]
    if f.parentJoint not in ids:
        raise ModelError(hand.name, f"frame '{frame}' is not on the digit's chain",
                         joint=hand.model.names[f.parentJoint])
    return ids.index(f.parentJoint), np.append(f.placement.translation, 1.0).reshape(4, 1)


def placements(link: Link, q: np.ndarray) -> np.ndarray:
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
class Plan:
    """What ``fill`` needs for one digit, grid and frame list, computed once."""

    base: np.ndarray  # (3, 4) hand-frame placement of the joint the chain hangs from
    shape: tuple[int, ...]
    steps: tuple[_Step, ...]

    @classmethod
    def build(cls, hand: Hand, d: Digit, grid: JointGrid, names: Sequence[str]) -> Plan:
        base, links = chain(hand, d, grid.joints)
        attached = [attach(hand, links, name) for name in names]
        steps = []
        for k, link in enumerate(links[: max((kk for kk, _ in attached), default=-1) + 1]):
            if link.grid_axis is None:
                q = np.array([link.offset])
            else:
                q = link.scaling * grid.values[link.grid_axis] + link.offset
            local = placements(link, q)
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
        return cls(base, grid.shape, tuple(steps))

    def units(self) -> Iterator[tuple[int, int, tuple[slice, ...]]]:
        """Sub-grids (flat start, flat stop, a slice per axis) of up to ``UNIT`` configurations.

        Trailing axes that fit are taken whole, the next axis is sliced and the leading ones
        are single samples, so every unit is a Cartesian product and a contiguous flat range.
        """
        target = UNIT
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
    state: np.ndarray,
    m: int,
    axis: int | None,
    h: np.ndarray,
    shape: tuple[int, ...],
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

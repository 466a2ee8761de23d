"""A digit as a function of its joint values: batched positions, analytic Jacobians, Lipschitz bounds.

The converged measure searches a partner digit's *continuous* joint box, so it needs the
digit's frame positions at arbitrary joint values, their derivatives for Gauss-Newton steps,
and bounds on how fast a direction or a point can move per radian, which turn "no grid node
is close" into "no configuration of the box can be close". All three are read from the same
chain of Pinocchio joint placements, axes and mimic relations that ``handpinch.kinematics``
composes over grids (``handpinch._composition.chain``), so a position here equals
``kinematics.frame_positions`` and the tests compare the Jacobians with Pinocchio's.

For a revolute joint with world axis ``a`` through ``o``, a point ``p`` moves as
``dp/dq = a x (p - o)``; a prismatic joint moves it along ``a``. A left hand's hand frame is a
mirror image (det -1), under which a cross product changes sign, hence ``_handedness``.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass, field

import numpy as np

from .._composition import Link, attach, chain, placements
from ..errors import OptionError
from ..hand import Hand


@dataclass(frozen=True)
class ChainModel:
    """One digit of a hand as a batched function of its grid joints.

    Attributes
    ----------
    digit : digit name.
    joints : the digit's independent joints (``Digit.joints``), k of them.
    lower, upper : (k,) the joint box, radians (metres for a prismatic joint).
    distal, tip, points : frame names of the distal joint, the tip and the phalanx points.
    """

    digit: str
    joints: tuple[str, ...]
    lower: np.ndarray
    upper: np.ndarray
    distal: str
    tip: str
    points: tuple[str, ...]
    _base: np.ndarray = field(repr=False)
    _links: tuple[Link, ...] = field(repr=False)
    _frames: dict[str, tuple[int, np.ndarray]] = field(repr=False)
    _handedness: float = field(repr=False)
    # Per revolute grid link, rotation @ Rod(x) = P + cos(x) Q + sin(x) S: (P, Q, S) as (3, 3, 1),
    # always derived from the links (a value passed in, as ``replace`` does, is recomputed).
    _rodrigues: tuple = field(repr=False, compare=False, default=())

    def __post_init__(self) -> None:
        terms: list[tuple[np.ndarray, np.ndarray, np.ndarray] | None] = []
        for link in self._links:
            if link.grid_axis is None or link.prismatic:
                terms.append(None)
                continue
            u = link.axis
            skew = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
            along = link.rotation @ np.outer(u, u)
            terms.append((along[:, :, None], (link.rotation - along)[:, :, None],
                          (link.rotation @ skew)[:, :, None]))
        object.__setattr__(self, "_rodrigues", tuple(terms))

    @property
    def dof(self) -> int:
        """Number of joints."""
        return len(self.joints)

    def _q(self, q: np.ndarray) -> np.ndarray:
        a = np.atleast_2d(np.asarray(q, dtype=float))
        if a.ndim != 2 or a.shape[1] != self.dof:
            raise OptionError("angles", f"digit {self.digit} has {self.dof} joints, got angles of shape {a.shape}")
        return a

    def positions(self, q: np.ndarray, frames: Sequence[str]) -> dict[str, np.ndarray]:
        """Frame positions (hand frame), ``q`` of shape (n, k) -> ``frame -> (n, 3)``."""
        return self._walk(self._q(q), frames, jacobians=False)[0]

    def jacobians(self, q: np.ndarray, frames: Sequence[str]) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """Frame positions ``(n, 3)`` and their Jacobians ``d p / d q`` of shape (n, 3, k)."""
        return self._walk(self._q(q), frames, jacobians=True)

    def direction(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        """The distal direction ``v = unit(tip - distal)`` (n, 3), its Jacobian (n, 3, k), and the
        distal and tip positions it was computed from."""
        pos, jac = self.jacobians(q, (self.distal, self.tip))
        v, jv = unit_direction(pos[self.distal], pos[self.tip], jac[self.distal], jac[self.tip])
        return v, jv, pos

    def rigid_distal_length(self) -> float | None:
        """The length of the distal segment (distal joint to tip) when the two frames hang from
        one joint, so that it is the same at every configuration; None when it may stretch."""
        (kd, pd), (kt, pt) = self._frames[self.distal], self._frames[self.tip]
        if kd != kt:
            return None
        return float(np.linalg.norm(pt[:3, 0] - pd[:3, 0]))

    def same_link(self, a: str, b: str) -> bool:
        """Do frames ``a`` and ``b`` hang from the same joint (so that the segment between them
        is rigid: its length is the same at every configuration)?"""
        return self._frame(a)[0] == self._frame(b)[0]

    def direction_lipschitz(self) -> np.ndarray:
        """(k,) bounds on ``|d v / d q_j|`` anywhere in the box.

        The distal segment is rigid when the distal and tip frames hang from one joint, and a
        rigid direction turns at most ``|scaling|`` per radian of each revolute joint above it.
        A segment that stretches has no such bound here: ``inf`` (nothing can be excluded).
        """
        (kd, _), (kt, _) = self._frames[self.distal], self._frames[self.tip]
        if kd != kt:
            return np.full(self.dof, np.inf)
        out = np.zeros(self.dof)
        for link in self._links[: kt + 1]:
            if link.grid_axis is not None and not link.prismatic:
                out[link.grid_axis] += abs(link.scaling)
        return out

    def point_lipschitz(self, frame: str) -> np.ndarray:
        """(k,) bounds on ``|d p / d q_j|`` anywhere in the box for the point of ``frame``.

        Each revolute joint contributes ``|scaling|`` times the longest its lever to the point can
        be: the norms of the placements after it, the prismatic travel after it and the point's
        own offset (triangle inequality); a prismatic joint contributes ``|scaling|``.
        """
        k, point = self._frame(frame)
        travel = [self._travel(link) for link in self._links]
        out = np.zeros(self.dof)
        for i, link in enumerate(self._links[: k + 1]):
            if link.grid_axis is None or link.scaling == 0.0:
                continue
            if link.prismatic:
                out[link.grid_axis] += abs(link.scaling)
                continue
            lever = float(np.linalg.norm(point[:3, 0]))
            for j in range(i + 1, k + 1):
                lever += float(np.linalg.norm(self._links[j].translation)) + travel[j]
            out[link.grid_axis] += abs(link.scaling) * lever
        return out

    def _travel(self, link: Link) -> float:
        """Largest joint displacement of a prismatic link over the box (0 for a revolute one)."""
        if not link.prismatic:
            return 0.0
        if link.grid_axis is None:
            return abs(link.offset)
        lo, hi = self.lower[link.grid_axis], self.upper[link.grid_axis]
        return max(abs(link.scaling * lo + link.offset), abs(link.scaling * hi + link.offset))

    def _frame(self, name: str) -> tuple[int, np.ndarray]:
        try:
            return self._frames[name]
        except KeyError:
            raise OptionError("frames", f"digit {self.digit} has no frame '{name}' on its chain; "
                                        f"known: {', '.join(self._frames)}") from None

    def _walk(self, q: np.ndarray, frames: Sequence[str], jacobians: bool
              ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
        """Compose the chain once; positions of ``frames`` and, if asked, their Jacobians.

        Rows are composed in blocks of ``_ROWS``, coordinates first (a rotation is (3, 3, n), a
        point (3, n)), so that every step is a few elementwise passes over contiguous vectors
        that stay in cache. Elementwise products and sums round each row on its own, so a row's
        result does not depend on the other rows of the call.
        """
        wanted = {name: self._frame(name) for name in dict.fromkeys(frames)}
        n = q.shape[0]
        pos = {name: np.empty((n, 3)) for name in wanted}
        jac = {name: np.empty((n, 3, self.dof)) for name in wanted} if jacobians else {}
        for r0 in range(0, n, _ROWS):
            block = slice(r0, min(r0 + _ROWS, n))
            p, j = self._walk_block(np.ascontiguousarray(q[block].T), wanted, jacobians)
            for name in wanted:
                pos[name][block] = p[name].T
                if jacobians:
                    jac[name][block] = j[name].transpose(2, 0, 1)
        return pos, jac

    def _walk_block(self, qt: np.ndarray, wanted: dict, jacobians: bool) -> tuple[dict, dict]:
        n = qt.shape[1]
        last = max((k for k, _ in wanted.values()), default=-1)
        rot = np.broadcast_to(self._base[:, :3, None], (3, 3, n))
        trans = np.broadcast_to(self._base[:, 3, None], (3, n))
        motions: list[tuple[int, float, bool, np.ndarray, np.ndarray]] = []  # axis, scaling, prismatic, a, o
        pos: dict[str, np.ndarray] = {}
        jac: dict[str, np.ndarray] = {}
        for k, link in enumerate(self._links[: last + 1]):
            if link.grid_axis is None:
                fixed = placements(link, np.array([link.offset]))[0]
                trans = trans + _apply(rot, fixed[:3, 3])
                rot = _compose(rot, fixed[:3, :3])
            else:
                x = link.scaling * qt[link.grid_axis] + link.offset
                trans = trans + _apply(rot, link.translation)
                if link.prismatic:
                    rot = _compose(rot, link.rotation)
                    trans = trans + x * _apply(rot, link.axis)
                else:
                    # rotation @ Rod(x) = P + c Q + s S, constant P, Q, S (Rodrigues' formula).
                    p_, q_, s_ = self._rodrigues[k]
                    motion = p_ + np.cos(x) * q_ + np.sin(x) * s_
                    rot = _compose_rows(rot, motion)
            if jacobians and link.grid_axis is not None and link.scaling != 0.0:
                motions.append((link.grid_axis, link.scaling, link.prismatic, _apply(rot, link.axis), trans))
            for name, (kk, point) in wanted.items():
                if kk != k:
                    continue
                p = trans + _apply(rot, point[:3, 0])
                pos[name] = p
                if jacobians:
                    jac[name] = self._point_jacobian(p, motions)
        return pos, jac

    def _point_jacobian(self, p: np.ndarray, motions: list) -> np.ndarray:
        """(3, k, n) ``d p / d q`` of a point (3, n)."""
        j = np.zeros((3, self.dof, p.shape[1]))
        for axis, scaling, prismatic, a, o in motions:
            j[:, axis] += scaling * (a if prismatic else self._handedness * _cross(a, p - o))
        return j


#: Rows composed at once: the work arrays of a block stay in cache.
_ROWS = 2048


def _compose(rot: np.ndarray, m: np.ndarray) -> np.ndarray:
    """``rot @ m`` per row, rotations (3, 3, n) by one (3, 3)."""
    return (rot[:, 0, None] * m[0][None, :, None] + rot[:, 1, None] * m[1][None, :, None]
            + rot[:, 2, None] * m[2][None, :, None])


def _compose_rows(rot: np.ndarray, m: np.ndarray) -> np.ndarray:
    """``rot @ m`` per row, both (3, 3, n)."""
    return rot[:, 0, None] * m[None, 0] + rot[:, 1, None] * m[None, 1] + rot[:, 2, None] * m[None, 2]


def _apply(rot: np.ndarray, v: np.ndarray) -> np.ndarray:
    """``rot @ v`` per row, rotations (3, 3, n) and one (3,) vector: (3, n)."""
    return rot[:, 0] * v[0] + rot[:, 1] * v[1] + rot[:, 2] * v[2]


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross products of (3, n) columns."""
    return np.stack([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def unit_direction(start: np.ndarray, end: np.ndarray, j_start: np.ndarray, j_end: np.ndarray
                   ) -> tuple[np.ndarray, np.ndarray]:
    """``v = unit(end - start)`` (n, 3) and its Jacobian (n, 3, k) from the points' Jacobians.

    A zero-length segment gives NaN, which no search accepts.
    """
    d = end - start
    length = np.linalg.norm(d, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        v = d / length[:, None]
        proj = (np.eye(3) - v[:, :, None] * v[:, None, :]) / length[:, None, None]
    return v, proj @ (j_end - j_start)


def chain_model(hand: Hand, digit: str) -> ChainModel:
    """The digit ``digit`` of ``hand`` as a :class:`ChainModel`."""
    d = hand.digit(digit)
    base, links = chain(hand, d, d.joints)
    names = list(dict.fromkeys((d.distal, d.tip, *d.points)))
    frames = {name: attach(hand, links, name) for name in names}
    handedness = float(np.sign(np.linalg.det(base[:, :3])))
    return ChainModel(d.name, tuple(d.joints), np.asarray(d.lower, dtype=float).copy(),
                      np.asarray(d.upper, dtype=float).copy(), d.distal, d.tip, tuple(d.points),
                      base, tuple(links), frames, handedness)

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
    # The chain packed as arrays for the compiled walk, derived from the links.
    _packed: _Packed = field(init=False, repr=False, compare=False)
    _target_cache: dict = field(init=False, repr=False, compare=False, default_factory=dict)

    def __post_init__(self) -> None:
        object.__setattr__(self, "_packed", _pack(self._base, self._links))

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
        """Compose the chain once per row (compiled); positions of ``frames`` and, if asked,
        their Jacobians. A row's result does not depend on the other rows of the call."""
        from ._chain_kernel import walk

        names, links, points = self._targets(tuple(frames))
        c = self._packed
        n, m = q.shape[0], len(names)
        # Each link's joint value, cosine and sine, computed by numpy as its walk did (the
        # compiled cosine need not round as numpy's does); a fixed link's are never read.
        x = np.ascontiguousarray(q[:, c.grid_axis] * c.scaling + c.offset)  # one compiled layout
        pos = np.empty((m, n, 3))
        jac = np.empty((m, n if jacobians else 0, 3, self.dof))
        walk(x, np.cos(x), np.sin(x), c.revolute, c.prismatic, c.grid_axis, c.scaling, c.shift, c.turn, c.p,
             c.q, c.s, c.axis, c.moves, c.base, links, points, self._handedness, jacobians, pos, jac)
        return ({name: pos[f] for f, name in enumerate(names)},
                {name: jac[f] for f, name in enumerate(names)} if jacobians else {})

    def _targets(self, frames: tuple[str, ...]) -> tuple[tuple[str, ...], np.ndarray, np.ndarray]:
        """The distinct frames of ``frames``, the links they hang from and their points there,
        made once per tuple of frames (the searches ask for the same few tuples many times)."""
        hit = self._target_cache.get(frames)
        if hit is None:
            names = tuple(dict.fromkeys(frames))
            found = [self._frame(name) for name in names]
            hit = (names, np.array([k for k, _ in found], dtype=np.int64),
                   np.array([p[:3, 0] for _, p in found], dtype=float).reshape(len(names), 3))
            self._target_cache[frames] = hit
        return hit


@dataclass(frozen=True)
class _Packed:
    """A chain's links as arrays (L links): what the compiled walk reads."""

    revolute: np.ndarray  # (L,) bool, driven by the grid (neither this nor prismatic: fixed)
    prismatic: np.ndarray  # (L,) bool, driven by the grid
    grid_axis: np.ndarray  # (L,) the grid joint driving the link (0 for a fixed one)
    scaling: np.ndarray  # (L,) joint value = scaling * q[grid_axis] + offset
    offset: np.ndarray
    shift: np.ndarray  # (L, 3) the placement's translation (a fixed link's whole placement)
    turn: np.ndarray  # (L, 3, 3) the placement's rotation
    p: np.ndarray  # (L, 3, 3) per revolute link, rotation @ Rod(x) = p + cos(x) q + sin(x) s
    q: np.ndarray
    s: np.ndarray
    axis: np.ndarray  # (L, 3) unit motion axis in the joint frame
    moves: np.ndarray  # (L,) bool: driven by the grid with a non-zero scaling
    base: np.ndarray  # (3, 4) the chain's placement in the hand frame


def _pack(base: np.ndarray, links: Sequence[Link]) -> _Packed:
    n = len(links)
    revolute, prismatic = np.zeros(n, dtype=bool), np.zeros(n, dtype=bool)
    grid_axis = np.zeros(n, dtype=np.int64)
    scaling, offset = np.zeros(n), np.zeros(n)
    shift, turn, axis = np.zeros((n, 3)), np.zeros((n, 3, 3)), np.zeros((n, 3))
    p, q, s = np.zeros((n, 3, 3)), np.zeros((n, 3, 3)), np.zeros((n, 3, 3))
    moves = np.zeros(n, dtype=bool)
    for i, link in enumerate(links):
        axis[i] = link.axis
        if link.grid_axis is None:
            fixed = placements(link, np.array([link.offset]))[0]
            shift[i], turn[i] = fixed[:3, 3], fixed[:3, :3]
            continue
        grid_axis[i], scaling[i], offset[i] = link.grid_axis, link.scaling, link.offset
        shift[i], turn[i] = link.translation, link.rotation
        moves[i] = link.scaling != 0.0
        if link.prismatic:
            prismatic[i] = True
            continue
        revolute[i] = True
        u = link.axis
        skew = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
        along = link.rotation @ np.outer(u, u)
        p[i], q[i], s[i] = along, link.rotation - along, link.rotation @ skew
    return _Packed(revolute, prismatic, grid_axis, scaling, offset, shift, turn, p, q, s, axis, moves,
                   np.ascontiguousarray(base, dtype=float))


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

"""The numpy chain walk of ``ChainModel``: the definition the compiled walk
(``handpinch.measure._chain_kernel``) must match bit for bit.

Rows are composed coordinates first (a rotation is (3, 3, n), a point (3, n)), so every step is
an elementwise pass over the rows, and each entry of a product of 3x3 matrices is summed left
to right; the compiled walk does the same sums one row at a time.
"""

from __future__ import annotations

from collections.abc import Sequence

import numpy as np

from handpinch._composition import placements
from handpinch.measure.chain import ChainModel


def walk(model: ChainModel, q: np.ndarray, frames: Sequence[str], jacobians: bool
         ) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Positions ``frame -> (n, 3)`` of ``frames`` at ``q`` (n, k) and, if asked, Jacobians (n, 3, k)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    wanted = {name: model._frames[name] for name in dict.fromkeys(frames)}
    qt = np.ascontiguousarray(q.T)
    n = qt.shape[1]
    last = max((k for k, _ in wanted.values()), default=-1)
    rot = np.broadcast_to(model._base[:, :3, None], (3, 3, n))
    trans = np.broadcast_to(model._base[:, 3, None], (3, n))
    motions: list[tuple[int, float, bool, np.ndarray, np.ndarray]] = []  # axis, scaling, prismatic, a, o
    pos: dict[str, np.ndarray] = {}
    jac: dict[str, np.ndarray] = {}
    for k, link in enumerate(model._links[: last + 1]):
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
                p_, q_, s_ = _rodrigues(link)
                motion = p_ + np.cos(x) * q_ + np.sin(x) * s_
                rot = _compose_rows(rot, motion)
        if jacobians and link.grid_axis is not None and link.scaling != 0.0:
            motions.append((link.grid_axis, link.scaling, link.prismatic, _apply(rot, link.axis), trans))
        for name, (kk, point) in wanted.items():
            if kk != k:
                continue
            p = trans + _apply(rot, point[:3, 0])
            pos[name] = p.T
            if jacobians:
                j = np.zeros((3, model.dof, n))
                for axis, scaling, prismatic, a, o in motions:
                    j[:, axis] += scaling * (a if prismatic else model._handedness * _cross(a, p - o))
                jac[name] = j.transpose(2, 0, 1)
    return pos, jac


def _rodrigues(link) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    u = link.axis
    skew = np.array([[0.0, -u[2], u[1]], [u[2], 0.0, -u[0]], [-u[1], u[0], 0.0]])
    along = link.rotation @ np.outer(u, u)
    return along[:, :, None], (link.rotation - along)[:, :, None], (link.rotation @ skew)[:, :, None]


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

"""The least-squares residual of the converged lateral search over numpy arrays: the
definition the compiled residual (``handpinch.measure._lateral_residual``) must match bit for
bit. A test swaps it in for ``lateral._residual``."""

from __future__ import annotations

import numpy as np

from handpinch.measure._lateral_polygon import Segs
from handpinch.measure._lateral_search import Problem


def residual(p: Problem, partner, fixed: Segs, d: np.ndarray, margin: float):
    """``[distance - d, y hinge, two x hinges, (p_lat - p_lai at span 0)]`` over ``(q_B, s1, s2)``
    and its Jacobian."""
    kb = partner.chain.dof

    def fun(x: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = x.shape[0]
        pos, jac = partner.chain.jacobians(x[:, :kb], partner.frames)
        a, b = partner.frames
        moving = Segs(pos[a], pos[b] - pos[a])
        j0 = np.zeros((n, 3, kb + 2))
        j0[:, :, :kb] = jac[a]
        ju = np.zeros((n, 3, kb + 2))
        ju[:, :, :kb] = jac[b] - jac[a]
        zero = np.zeros((n, 3, kb + 2))
        still = fixed.take(idx)
        t, i = (still, moving) if p.rows_thumb else (moving, still)
        jt0, jtu, ji0, jiu = (zero, zero, j0, ju) if p.rows_thumb else (j0, ju, zero, zero)
        s1, s2 = x[:, kb], x[:, kb + 1]
        pl, pi = t.p0 + s1[:, None] * t.u, i.p0 + s2[:, None] * i.u
        jpl = jt0 + s1[:, None, None] * jtu
        jpl[:, :, kb] += t.u
        jpi = ji0 + s2[:, None, None] * jiu
        jpi[:, :, kb + 1] += i.u
        diff = pl - pi
        dist = np.maximum(np.linalg.norm(diff, axis=1), 1e-300)
        r = np.zeros((n, 7))
        jr = np.zeros((n, 7, kb + 2))
        # At span 0 the difference itself is the residual: smooth where the distance is not.
        touch = d[idx] == 0.0
        r[:, 4:] = np.where(touch[:, None], diff, 0.0)
        jr[:, 4:] = np.where(touch[:, None, None], jpl - jpi, 0.0)
        r[:, 0] = np.where(touch, 0.0, dist - d[idx])
        u, dl = diff / dist[:, None], jpl - jpi
        along = (u[:, 0, None] * dl[:, 0] + u[:, 1, None] * dl[:, 1]) + u[:, 2, None] * dl[:, 2]
        jr[:, 0] = np.where(touch[:, None], 0.0, along)
        hy = pi[:, 1] - pl[:, 1] + margin
        r[:, 1] = np.maximum(hy, 0.0)
        jr[:, 1] = (hy > 0)[:, None] * (jpi[:, 1] - jpl[:, 1])
        i1x = i.p0[:, 0] + i.u[:, 0]
        first_low = i.p0[:, 0] <= i1x
        jx0, jx1 = ji0[:, 0], ji0[:, 0] + jiu[:, 0]
        jlo = np.where(first_low[:, None], jx0, jx1)
        jhi = np.where(first_low[:, None], jx1, jx0)
        lo_h = np.minimum(i.p0[:, 0], i1x) - pl[:, 0] + margin
        hi_h = pl[:, 0] - np.maximum(i.p0[:, 0], i1x) + margin
        r[:, 2], r[:, 3] = np.maximum(lo_h, 0.0), np.maximum(hi_h, 0.0)
        jr[:, 2] = (lo_h > 0)[:, None] * (jlo - jpl[:, 0])
        jr[:, 3] = (hi_h > 0)[:, None] * (jpl[:, 0] - jhi)
        return r, jr

    return fun

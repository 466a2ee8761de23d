"""``solve.box_least_squares`` over numpy arrays, every problem of the batch side by side: the
definition its compiled iteration (``handpinch.measure._solve_kernel``) must match bit for bit.

Sums over residuals and joints are written out in order, and the damped normal matrix is
factored by Cholesky one column at a time, so each problem's arithmetic is what the compiled
code does for it alone.
"""

from __future__ import annotations

import numpy as np

from handpinch.measure.solve import Residual, Solution


def _norms(r: np.ndarray) -> np.ndarray:
    s = np.zeros(r.shape[0])
    for j in range(r.shape[1]):
        s = s + r[:, j] * r[:, j]
    c = np.sqrt(s)
    c[~np.isfinite(c)] = np.inf
    return c


def _cholesky_solve(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Solve ``a x = b`` for a batch (n, k, k) of symmetric positive definite matrices."""
    k = a.shape[1]
    low = np.zeros_like(a)
    with np.errstate(invalid="ignore", divide="ignore"):
        for i in range(k):
            for j in range(i + 1):
                s = a[:, i, j]
                for p in range(j):
                    s = s - low[:, i, p] * low[:, j, p]
                low[:, i, j] = np.sqrt(s) if i == j else s / low[:, j, j]
        y = np.zeros_like(b)
        for i in range(k):
            s = b[:, i]
            for p in range(i):
                s = s - low[:, i, p] * y[:, p]
            y[:, i] = s / low[:, i, i]
        for i in range(k - 1, -1, -1):
            s = y[:, i]
            for p in range(i + 1, k):
                s = s - low[:, p, i] * y[:, p]
            y[:, i] = s / low[:, i, i]
    return y


def box_least_squares(fun: Residual, q0: np.ndarray, lower: np.ndarray, upper: np.ndarray, *,
                      tol: float, max_iter: int = 40, damping: float = 1e-3) -> Solution:
    """Minimise ``|r(q)|`` over the box for every row of ``q0`` (see ``solve.box_least_squares``)."""
    q = np.array(q0, dtype=float, copy=True)
    n, k = q.shape
    lo = np.broadcast_to(np.asarray(lower, dtype=float), (n, k))
    hi = np.broadcast_to(np.asarray(upper, dtype=float), (n, k))
    np.clip(q, lo, hi, out=q)
    r, jac = fun(q, np.arange(n))
    r, jac = np.array(r, dtype=float), np.array(jac, dtype=float)
    m = r.shape[1]
    cost = _norms(r)
    start = cost.copy()
    lam = np.full(n, damping)
    iterations = np.zeros(n, dtype=np.int32)
    live = np.flatnonzero(cost >= tol)
    for _ in range(max_iter):
        if live.size == 0:
            break
        rl, jl, ql = r[live], jac[live], q[live]
        g = np.zeros((live.size, k))
        for i in range(m):
            g = g + jl[:, i, :] * rl[:, i, None]
        # Joints on a bound whose descent direction (-g) leaves the box do not move this step.
        frozen = ((ql <= lo[live]) & (g > 0)) | ((ql >= hi[live]) & (g < 0))
        free = (~frozen).astype(float)
        a = np.zeros((live.size, k, k))
        for i in range(m):
            a = a + jl[:, i, :, None] * jl[:, i, None, :]
        a = a * free[:, :, None] * free[:, None, :]
        scale = np.maximum(np.max(np.einsum("nkk->nk", a), axis=1), 1e-30)
        diag = np.arange(k)
        a[:, diag, diag] = (a[:, diag, diag] + (lam[live] * scale)[:, None]) + (1.0 - free)
        trial = np.clip(ql - _cholesky_solve(a, g * free), lo[live], hi[live])
        r_new, j_new = fun(trial, live)
        c_new = _norms(np.asarray(r_new, dtype=float))
        better = c_new < cost[live]
        idx = live[better]
        q[idx], r[idx], jac[idx], cost[idx] = trial[better], r_new[better], j_new[better], c_new[better]
        lam[idx] = np.maximum(lam[idx] / 3.0, 1e-12)
        lam[live[~better]] *= 4.0
        iterations[live] += 1
        moved = np.abs(trial - ql).max(axis=1)
        # A row is done when solved, or when even a tiny damped step no longer improves it.
        stuck = ~better & ((lam[live] > 1e8) | (moved < 1e-15))
        live = live[(cost[live] >= tol) & ~stuck]
    return Solution(q, cost, iterations, start)

"""Batched box-constrained Levenberg-Marquardt: many small least-squares problems at once.

The converged measure asks, for thousands of samples at a time, whether a partner configuration
``q`` in the partner's joint box zeroes a residual (parallel distal phalanges, touching tips).
Each problem has a handful of unknowns, so they are solved side by side with numpy: one batched
``(k, k)`` solve per iteration. Bounds are kept by projection, and a joint that sits on a bound
with the descent direction pointing out of the box is frozen for the step, so the step uses the
remaining joints (a projected Gauss-Newton step with Levenberg-Marquardt damping). Rows leave
the batch as soon as they are solved or stop improving.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

#: ``fun(q, rows) -> (r, J)``: residuals (n, m) and Jacobians (n, m, k) at ``q`` (n, k) for the
#: problems ``rows`` (indices into the batch), so per-problem data can be looked up.
Residual = Callable[[np.ndarray, np.ndarray], tuple[np.ndarray, np.ndarray]]


@dataclass(frozen=True)
class Solution:
    """Result of :func:`box_least_squares`.

    Attributes
    ----------
    q : (n, k) the best point found per problem (inside its box).
    cost : (n,) the residual norm there.
    iterations : (n,) iterations used.
    start : (n,) the residual norm at the starting point (after projection onto the box).
    """

    q: np.ndarray
    cost: np.ndarray
    iterations: np.ndarray
    start: np.ndarray | None = None


def box_least_squares(fun: Residual, q0: np.ndarray, lower: np.ndarray, upper: np.ndarray, *,
                      tol: float, max_iter: int = 40, damping: float = 1e-3) -> Solution:
    """Minimise ``|r(q)|`` over the box for every row of ``q0``, stopping a row once ``|r| < tol``.

    Parameters
    ----------
    fun : the residual and its Jacobian (see ``Residual``).
    q0 : (n, k) starting points (projected onto the box first).
    lower, upper : (k,) or (n, k) bounds.
    tol : a row is solved when its residual norm is below this.
    max_iter : iterations at most per row.
    damping : initial Levenberg-Marquardt damping, relative to the largest diagonal of ``J^T J``.
    """
    q = np.array(q0, dtype=float, copy=True)
    n, k = q.shape
    lo = np.broadcast_to(np.asarray(lower, dtype=float), (n, k))
    hi = np.broadcast_to(np.asarray(upper, dtype=float), (n, k))
    np.clip(q, lo, hi, out=q)
    rows = np.arange(n)
    r, jac = fun(q, rows)
    cost = np.linalg.norm(r, axis=1)
    cost[~np.isfinite(cost)] = np.inf
    start = cost.copy()
    lam = np.full(n, damping)
    iterations = np.zeros(n, dtype=np.int32)
    live = np.flatnonzero(cost >= tol)
    eye = np.eye(k)
    for _ in range(max_iter):
        if live.size == 0:
            break
        rl, jl, ql = r[live], jac[live], q[live]
        g = np.einsum("nmk,nm->nk", jl, rl)
        # Joints on a bound whose descent direction (-g) leaves the box do not move this step.
        frozen = ((ql <= lo[live]) & (g > 0)) | ((ql >= hi[live]) & (g < 0))
        free = (~frozen).astype(float)
        jtj = np.einsum("nmk,nml->nkl", jl, jl) * free[:, :, None] * free[:, None, :]
        scale = np.maximum(np.einsum("nkk->nk", jtj).max(axis=1), 1e-30)
        a = jtj + (lam[live] * scale)[:, None, None] * eye + (1.0 - free)[:, :, None] * eye
        step = -np.linalg.solve(a, (g * free)[..., None])[..., 0]
        trial = np.clip(ql + step, lo[live], hi[live])
        r_new, j_new = fun(trial, live)
        c_new = np.linalg.norm(r_new, axis=1)
        c_new[~np.isfinite(c_new)] = np.inf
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

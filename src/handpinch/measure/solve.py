"""Batched box-constrained Levenberg-Marquardt: many small least-squares problems at once.

The converged measure asks, for thousands of samples at a time, whether a partner configuration
``q`` in the partner's joint box zeroes a residual (parallel distal phalanges, touching tips).
Each problem has a handful of unknowns, so they are solved side by side: the caller's residual
is evaluated for every live problem at once, and the rest of each iteration (normal equations,
a ``(k, k)`` Cholesky solve, accepting the step) is compiled, one problem at a time
(``_solve_kernel``). Bounds are kept by projection, and a joint that sits on a bound with the
descent direction pointing out of the box is frozen for the step, so the step uses the
remaining joints (a projected Gauss-Newton step with Levenberg-Marquardt damping). Rows leave
the batch as soon as they are solved or stop improving. Every problem's iterates depend on its
own data only, never on the other problems of the batch.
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
    from ._solve_kernel import accept, norms, propose

    q = np.array(q0, dtype=float, copy=True)
    n, k = q.shape
    # Fresh writable copies: one compiled signature whatever the bounds' shape.
    lo = np.broadcast_to(np.asarray(lower, dtype=float), (n, k)).copy()
    hi = np.broadcast_to(np.asarray(upper, dtype=float), (n, k)).copy()
    np.clip(q, lo, hi, out=q)
    rows = np.arange(n)
    r, jac = (np.ascontiguousarray(a, dtype=float) for a in fun(q, rows))
    cost = np.empty(n)
    norms(r, cost)
    start = cost.copy()
    lam = np.full(n, damping)
    iterations = np.zeros(n, dtype=np.int32)
    live = np.flatnonzero(cost >= tol)
    trial = np.empty((n, k))
    for _ in range(max_iter):
        if live.size == 0:
            break
        step = trial[: live.size]
        propose(live, r, jac, q, lo, hi, lam, step)
        r_new, j_new = (np.ascontiguousarray(a, dtype=float) for a in fun(step, live))
        live = accept(live, step, r_new, j_new, q, r, jac, cost, lam, iterations, tol)
    return Solution(q, cost, iterations, start)

"""The two halves of a Levenberg-Marquardt iteration of ``solve.box_least_squares``, compiled.

Between them the caller evaluates the residual at the proposed points. Each row is solved on
its own, in registers: the gradient and the normal matrix summed over the residuals in order,
the damped matrix factored by Cholesky (it is symmetric positive definite: a Gram matrix plus a
positive diagonal), and the step accepted or the damping raised. ``tests/reference`` holds the
same iteration over numpy arrays, which must give the same iterates to the last bit.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import jit, maximum, minimum


@jit
def norms(r, out):
    """``out[i] = |r[i]|``, squares summed in order; a non-finite norm is inf."""
    for i in range(r.shape[0]):
        s = 0.0
        for j in range(r.shape[1]):
            s = s + r[i, j] * r[i, j]
        c = math.sqrt(s)
        out[i] = c if math.isfinite(c) else np.inf


@jit
def propose(live, r, jac, q, lower, upper, lam, trial):
    """``trial[t]``: the damped, projected Gauss-Newton step from ``q[live[t]]``.

    A joint on a bound whose descent direction leaves the box is frozen: its row and column of
    the normal matrix are zero, its diagonal one, its right-hand side zero, so it does not move.
    """
    m, k = jac.shape[1], jac.shape[2]
    g, free, chol, y = np.empty(k), np.empty(k), np.empty((k, k)), np.empty(k)
    for t in range(live.shape[0]):
        row = live[t]
        for a in range(k):
            s = 0.0
            for i in range(m):
                s = s + jac[row, i, a] * r[row, i]
            g[a] = s
            out = (q[row, a] <= lower[row, a] and s > 0) or (q[row, a] >= upper[row, a] and s < 0)
            free[a] = 0.0 if out else 1.0
        # The normal matrix's lower triangle, then its largest diagonal (nan if any is).
        scale = -np.inf
        for a in range(k):
            for b in range(a + 1):
                s = 0.0
                for i in range(m):
                    s = s + jac[row, i, a] * jac[row, i, b]
                chol[a, b] = s * free[a] * free[b]
            scale = maximum(scale, chol[a, a])
        scale = maximum(scale, 1e-30)
        damp = lam[row] * scale
        for a in range(k):
            chol[a, a] = (chol[a, a] + damp) + (1.0 - free[a])
        # Cholesky in place (lower triangle), then the two triangular solves.
        for a in range(k):
            for b in range(a + 1):
                s = chol[a, b]
                for p in range(b):
                    s = s - chol[a, p] * chol[b, p]
                chol[a, b] = math.sqrt(s) if a == b else s / chol[b, b]
        for a in range(k):
            s = g[a] * free[a]
            for p in range(a):
                s = s - chol[a, p] * y[p]
            y[a] = s / chol[a, a]
        for a in range(k - 1, -1, -1):
            s = y[a]
            for p in range(a + 1, k):
                s = s - chol[p, a] * y[p]
            y[a] = s / chol[a, a]
        for a in range(k):
            trial[t, a] = minimum(maximum(q[row, a] - y[a], lower[row, a]), upper[row, a])


@jit
def accept(live, trial, r_new, j_new, q, r, jac, cost, lam, iterations, tol):
    """Keep each trial point that lowers its row's cost; adapt the damping; the rows still live.

    A row leaves when solved, or when a rejected step was tiny or the damping has grown past
    1e8: even a short damped step no longer improves it.
    """
    keep = np.empty(live.shape[0], dtype=np.int64)
    c_new = np.empty(live.shape[0])
    norms(r_new, c_new)
    n_keep = 0
    for t in range(live.shape[0]):
        row = live[t]
        moved = 0.0
        for a in range(q.shape[1]):
            moved = maximum(moved, abs(trial[t, a] - q[row, a]))
        better = c_new[t] < cost[row]
        if better:
            q[row] = trial[t]
            r[row] = r_new[t]
            jac[row] = j_new[t]
            cost[row] = c_new[t]
            lam[row] = max(lam[row] / 3.0, 1e-12)
        else:
            lam[row] = lam[row] * 4.0
        iterations[row] += 1
        stuck = not better and (lam[row] > 1e8 or moved < 1e-15)
        if cost[row] >= tol and not stuck:
            keep[n_keep] = row
            n_keep += 1
    return keep[:n_keep].copy()

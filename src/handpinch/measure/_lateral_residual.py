"""The least-squares residual of the converged lateral search, compiled, one problem at a time.

Unknowns per problem: the moving digit's joints (kB) then ``s1`` (the thumb segment's parameter)
and ``s2`` (the index segment's). Residuals: ``[distance - d, the y hinge, the two x hinges,
the difference vector (span 0 only)]``; see ``lateral._residual``. The arithmetic is the numpy
residual's (``tests/reference/lateral_residual.py``) in its order, so the two agree to the
last bit.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import jit, maximum, minimum


@jit
def residual(pa, pb, ja, jb, still_p0, still_u, idx, x, d, margin, rows_thumb, r, jr):
    """Fill ``r`` (n, 7) and ``jr`` (n, 7, kB + 2).

    ``pa``, ``pb`` (n, 3) and ``ja``, ``jb`` (n, 3, kB): the moving segment's end points and
    their Jacobians. ``still_p0``, ``still_u`` (N, 3): the fixed segments, row ``idx[t]`` for
    problem ``t``. ``x`` (n, kB + 2): the unknowns. ``d`` (N,): spans, per fixed row.
    ``rows_thumb``: the fixed segments are the thumb's (the moving one is the index's).
    """
    n, kb = ja.shape[0], ja.shape[2]
    w = kb + 2
    # Per row: the thumb segment (tp0, tu), the index segment (ip0, iu), the thumb point pl and
    # the index point pi; per unknown: their derivatives jl and ji.
    tp0, tu, ip0, iu = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    pl, pi, jl, ji = np.empty(3), np.empty(3), np.empty(3), np.empty(3)
    for t in range(n):
        row = idx[t]
        s1, s2 = x[t, kb], x[t, kb + 1]
        span = d[row]
        touch = span == 0.0
        for c in range(3):
            mp0, mu = pa[t, c], pb[t, c] - pa[t, c]
            if rows_thumb:
                tp0[c], tu[c], ip0[c], iu[c] = still_p0[row, c], still_u[row, c], mp0, mu
            else:
                tp0[c], tu[c], ip0[c], iu[c] = mp0, mu, still_p0[row, c], still_u[row, c]
            pl[c] = tp0[c] + s1 * tu[c]
            pi[c] = ip0[c] + s2 * iu[c]
        diff0, diff1, diff2 = pl[0] - pi[0], pl[1] - pi[1], pl[2] - pi[2]
        dist = maximum(math.sqrt((diff0 * diff0 + diff1 * diff1) + diff2 * diff2), 1e-300)
        u0, u1, u2 = diff0 / dist, diff1 / dist, diff2 / dist
        hy = pi[1] - pl[1] + margin
        i1x = ip0[0] + iu[0]
        first_low = ip0[0] <= i1x
        lo_h = minimum(ip0[0], i1x) - pl[0] + margin
        hi_h = pl[0] - maximum(ip0[0], i1x) + margin
        r[t] = 0.0
        jr[t] = 0.0
        if touch:
            r[t, 4], r[t, 5], r[t, 6] = diff0, diff1, diff2
        else:
            r[t, 0] = dist - span
        r[t, 1] = maximum(hy, 0.0)
        r[t, 2] = maximum(lo_h, 0.0)
        r[t, 3] = maximum(hi_h, 0.0)
        fy, flo, fhi = (1.0 if hy > 0 else 0.0), (1.0 if lo_h > 0 else 0.0), (1.0 if hi_h > 0 else 0.0)
        for k in range(w):
            jx0 = jx1 = 0.0  # d/dx_k of the index segment's end x coordinates
            for c in range(3):
                j0 = ja[t, c, k] if k < kb else 0.0
                ju = (jb[t, c, k] - ja[t, c, k]) if k < kb else 0.0
                jt0, jtu, ji0, jiu = (0.0, 0.0, j0, ju) if rows_thumb else (j0, ju, 0.0, 0.0)
                jl[c] = jt0 + s1 * jtu
                ji[c] = ji0 + s2 * jiu
                if k == kb:
                    jl[c] = jl[c] + tu[c]
                if k == kb + 1:
                    ji[c] = ji[c] + iu[c]
                if c == 0:
                    jx0, jx1 = ji0, ji0 + jiu
            dl0, dl1, dl2 = jl[0] - ji[0], jl[1] - ji[1], jl[2] - ji[2]
            if touch:
                jr[t, 4, k], jr[t, 5, k], jr[t, 6, k] = dl0, dl1, dl2
            else:
                jr[t, 0, k] = (u0 * dl0 + u1 * dl1) + u2 * dl2
            jr[t, 1, k] = fy * (ji[1] - jl[1])
            jlo, jhi = (jx0, jx1) if first_low else (jx1, jx0)
            jr[t, 2, k] = flo * (jlo - jl[0])
            jr[t, 3, k] = fhi * (jl[0] - jhi)

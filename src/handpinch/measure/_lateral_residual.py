"""The least-squares residual of the converged lateral search, compiled, one problem at a time.

Unknowns per problem: the moving digit's joints (kB) then ``s1`` (the thumb segment's parameter)
and ``s2`` (the index segment's). Residuals: ``[distance - d, the y hinge, the two x hinges,
the difference vector (span 0 only)]``; see ``lateral._residual``. The arithmetic is the numpy
residual's (``tests/reference/lateral_residual.py``) in its order, so the two agree to the
last bit.
"""

from __future__ import annotations

import math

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
    for t in range(n):
        row = idx[t]
        s1, s2 = x[t, kb], x[t, kb + 1]
        span = d[row]
        touch = span == 0.0
        r[t] = 0.0
        jr[t] = 0.0
        # Thumb point pl, index point pi and their Jacobians (3, w): the moving segment's carry
        # its joints' columns, the fixed segment's only its own parameter's.
        pl0 = pl1 = pl2 = pi0 = pi1 = pi2 = 0.0
        ix0 = iu0 = 0.0
        for c in range(3):
            mp0 = pa[t, c]
            mu = pb[t, c] - pa[t, c]
            sp0, su = still_p0[row, c], still_u[row, c]
            tp0, tu, ip0, iu = (sp0, su, mp0, mu) if rows_thumb else (mp0, mu, sp0, su)
            pl = tp0 + s1 * tu
            pi = ip0 + s2 * iu
            if c == 0:
                pl0, pi0, ix0, iu0 = pl, pi, ip0, iu
            elif c == 1:
                pl1, pi1 = pl, pi
            else:
                pl2, pi2 = pl, pi
        diff0, diff1, diff2 = pl0 - pi0, pl1 - pi1, pl2 - pi2
        dist = maximum(math.sqrt((diff0 * diff0 + diff1 * diff1) + diff2 * diff2), 1e-300)
        u0, u1, u2 = diff0 / dist, diff1 / dist, diff2 / dist
        hy = pi1 - pl1 + margin
        i1x = ix0 + iu0
        first_low = ix0 <= i1x
        lo_h = minimum(ix0, i1x) - pl0 + margin
        hi_h = pl0 - maximum(ix0, i1x) + margin
        if touch:
            r[t, 4], r[t, 5], r[t, 6] = diff0, diff1, diff2
        else:
            r[t, 0] = dist - span
        r[t, 1] = maximum(hy, 0.0)
        r[t, 2] = maximum(lo_h, 0.0)
        r[t, 3] = maximum(hi_h, 0.0)
        fy, flo, fhi = (1.0 if hy > 0 else 0.0), (1.0 if lo_h > 0 else 0.0), (1.0 if hi_h > 0 else 0.0)
        for k in range(w):
            # d pl / d x_k and d pi / d x_k, coordinate by coordinate
            jl0 = jl1 = jl2 = ji0 = ji1 = ji2 = 0.0
            jx0 = jx1 = 0.0
            for c in range(3):
                j0 = ja[t, c, k] if k < kb else 0.0
                ju = (jb[t, c, k] - ja[t, c, k]) if k < kb else 0.0
                jt0, jtu, ji0_, jiu = (0.0, 0.0, j0, ju) if rows_thumb else (j0, ju, 0.0, 0.0)
                jl = jt0 + s1 * jtu
                ji = ji0_ + s2 * jiu
                if k == kb:
                    tu = still_u[row, c] if rows_thumb else pb[t, c] - pa[t, c]
                    jl = jl + tu
                if k == kb + 1:
                    iu = (pb[t, c] - pa[t, c]) if rows_thumb else still_u[row, c]
                    ji = ji + iu
                if c == 0:
                    jl0, ji0, jx0, jx1 = jl, ji, ji0_, ji0_ + jiu
                elif c == 1:
                    jl1, ji1 = jl, ji
                else:
                    jl2, ji2 = jl, ji
            dl0, dl1, dl2 = jl0 - ji0, jl1 - ji1, jl2 - ji2
            if touch:
                jr[t, 4, k], jr[t, 5, k], jr[t, 6, k] = dl0, dl1, dl2
            else:
                jr[t, 0, k] = (u0 * dl0 + u1 * dl1) + u2 * dl2
            jr[t, 1, k] = fy * (ji1 - jl1)
            jlo, jhi = (jx0, jx1) if first_low else (jx1, jx0)
            jr[t, 2, k] = flo * (jlo - jl0)
            jr[t, 3, k] = fhi * (jl0 - jhi)

"""Compiled twins of ``_lateral_polygon.polygon`` and ``bounds``: the same arithmetic, one pair at
a time, with no work arrays.

The converged lateral search evaluates the lateral polygon of millions of (thumb segment, index
segment) pairs; in numpy every step of ``polygon`` is a pass over an array of pairs, some sixty
in all, and the time goes to memory traffic and dispatch rather than arithmetic. Compiled, each
pair stays in registers. Every operation is the numpy code's own, in the same order (sums of
three terms left to right, numpy's ``minimum``/``maximum``/``where`` semantics, division by zero
giving inf or nan), so the results are the same to the last bit; ``tests/measure`` checks this on
random and degenerate pairs.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import jit
from ._jit import maximum as _mx
from ._jit import minimum as _mn


@jit
def _x_range(tp0x, tux, ip0x, iux, rho):
    q1x = ip0x + iux
    x_lo = _mn(ip0x, q1x) - rho
    x_hi = _mx(ip0x, q1x) + rho
    t1 = (x_lo - tp0x) / tux
    t2 = (x_hi - tp0x) / tux
    inside = (x_lo <= tp0x) and (tp0x <= x_hi)
    if tux > 0:
        a1, b1 = t1, t2
    elif tux < 0:
        a1, b1 = t2, t1
    else:
        a1, b1 = (0.0, 1.0) if inside else (1.0, 0.0)
    return _mx(a1, 0.0), _mn(b1, 1.0)


@jit
def _norm3(x0, x1, x2):
    """``np.linalg.norm`` of a 3-vector: squares summed in order."""
    return math.sqrt((x0 * x0 + x1 * x1) + x2 * x2)


@jit
def _dot3(a0, a1, a2, b0, b1, b2):
    """``np.einsum("ij,ij->i")`` of 3-vectors, which adds the outer terms first."""
    return (a0 * b0 + a2 * b2) + a1 * b1


@jit
def _enorm3(x0, x1, x2):
    """``_lateral_polygon.norm``: the square root of ``_dot3``."""
    return math.sqrt(_dot3(x0, x1, x2, x0, x1, x2))


@jit
def _clip_range(t0, t1, a, b):
    """One side ``a t >= b`` applied to ``[t0, t1]``, as ``polygon`` does it."""
    r = b / a
    if a > 0:
        t0 = _mx(t0, r)
    if a < 0:
        t1 = _mn(t1, r)
    return t0, t1, (a != 0) or (b <= 0)


@jit
def _piece(c, u, w, o1, o2, e1, e2, t0, t1, ok, k, best):
    """Fold one piece into ``best = [lo, hi, lo_t, hi_t, lo_k, hi_k]`` (``polygon``'s ``_piece``)."""
    m0 = c[0] + o1 * u[0] - o2 * w[0]
    m1 = c[1] + o1 * u[1] - o2 * w[1]
    m2 = c[2] + o1 * u[2] - o2 * w[2]
    n0 = e1 * u[0] - e2 * w[0]
    n1 = e1 * u[1] - e2 * w[1]
    n2 = e1 * u[2] - e2 * w[2]
    nn = _dot3(n0, n1, n2, n0, n1, n2)
    mn = _dot3(m0, m1, m2, n0, n1, n2)
    tm = -mn / nn if nn > 0 else t0
    for which in range(3):
        if which == 0:
            tt = t0
        elif which == 1:
            tt = t1
        else:
            tt = _mn(_mx(tm, t0), t1)
        if not ok:
            tt = 0.0
        f = _norm3(m0 + tt * n0, m1 + tt * n1, m2 + tt * n2)
        if ok and f < best[0]:
            best[0], best[2], best[4] = f, tt, k
        if which < 2 and ok and f > best[1]:
            best[1], best[3], best[5] = f, tt, k


@jit
def polygon_pair(tp0, tu, a, ip0, iu, b, rho, c, u, w, best, origins, s_lo, s_hi, o):
    """``polygon`` of thumb row ``a`` and index row ``b``: returns ``(feasible, lo, hi)`` and
    writes the two points into row ``o`` of ``s_lo``, ``s_hi``; ``c, u, w, best, origins`` are
    scratch. (Rows are indexed here rather than sliced: a slice per call costs as much as the
    arithmetic.)"""
    for j in range(3):
        c[j] = tp0[a, j] - ip0[b, j]
        u[j] = tu[a, j]
        w[j] = iu[b, j]
    a1, b1 = _x_range(tp0[a, 0], u[0], ip0[b, 0], w[0], rho)
    alpha, beta, gamma = u[1], -w[1], -rho - c[1]
    nrm = math.hypot(alpha, beta)
    if nrm > 0:
        hx, hy, hc = alpha / nrm, beta / nrm, gamma / nrm
    else:
        hx, hy, hc = 0.0, 0.0, 0.0
    near = (nrm > 0) and (abs(hc) <= 2.0)
    if not near:
        hc = 0.0
    wide = a1 <= b1
    o1, o2 = hc * hx, hc * hy
    best[0], best[1], best[2], best[3], best[4], best[5] = np.inf, -np.inf, 0.0, 0.0, -1.0, -1.0
    feas = False
    for k in range(4):
        if k == 0:
            p1, p2, q1, q2, t0, t1, sa, sb = a1, 0.0, 0.0, 1.0, 0.0, 1.0, beta, gamma - alpha * a1
        elif k == 1:
            p1, p2, q1, q2, t0, t1, sa, sb = b1, 0.0, 0.0, 1.0, 0.0, 1.0, beta, gamma - alpha * b1
        elif k == 2:
            p1, p2, q1, q2, t0, t1, sa, sb = 0.0, 0.0, 1.0, 0.0, a1, b1, alpha, gamma
        else:
            p1, p2, q1, q2, t0, t1, sa, sb = 0.0, 1.0, 1.0, 0.0, a1, b1, alpha, gamma - beta
        t0, t1, good = _clip_range(t0, t1, sa, sb)
        ok = good and (t0 <= t1)
        if k < 2:
            ok = ok and wide
        origins[k, 0], origins[k, 1], origins[k, 2], origins[k, 3] = p1, p2, q1, q2
        _piece(c, u, w, p1, p2, q1, q2, t0, t1, ok, k, best)
        feas = feas or ok
    e1, e2 = -hy, hx
    t0, t1 = -np.inf, np.inf
    ok = near and wide
    t0, t1, good = _clip_range(t0, t1, e1, a1 - o1)
    ok = ok and good
    t0, t1, good = _clip_range(t0, t1, -e1, o1 - b1)
    ok = ok and good
    t0, t1, good = _clip_range(t0, t1, e2, -o2)
    ok = ok and good
    t0, t1, good = _clip_range(t0, t1, -e2, o2 - 1.0)
    ok = ok and good and (t0 <= t1)
    feas = feas or ok
    origins[4, 0], origins[4, 1], origins[4, 2], origins[4, 3] = o1, o2, e1, e2
    _piece(c, u, w, o1, o2, e1, e2, t0, t1, ok, 4, best)
    lo_v, hi_v = best[0], best[1]
    s_lo[o, 0] = s_lo[o, 1] = s_hi[o, 0] = s_hi[o, 1] = 0.0
    kl, kh = int(best[4]), int(best[5])
    if kl >= 0:
        s_lo[o, 0] = origins[kl, 0] + best[2] * origins[kl, 2]
        s_lo[o, 1] = origins[kl, 1] + best[2] * origins[kl, 3]
    if kh >= 0:
        s_hi[o, 0] = origins[kh, 0] + best[3] * origins[kh, 2]
        s_hi[o, 1] = origins[kh, 1] + best[3] * origins[kh, 3]
    # The unconstrained minimiser, when it lies inside the polygon.
    uu = _dot3(u[0], u[1], u[2], u[0], u[1], u[2])
    ww = _dot3(w[0], w[1], w[2], w[0], w[1], w[2])
    uw = _dot3(u[0], u[1], u[2], w[0], w[1], w[2])
    det = uu * ww - uw * uw
    cu = _dot3(c[0], c[1], c[2], u[0], u[1], u[2])
    cw = _dot3(c[0], c[1], c[2], w[0], w[1], w[2])
    s1 = (-cu * ww + cw * uw) / det
    s2 = (cw * uu - cu * uw) / det
    inner = ((det > 1e-12 * uu * ww) and (s1 >= a1) and (s1 <= b1) and (s2 >= 0) and (s2 <= 1)
             and (alpha * s1 + beta * s2 >= gamma))
    z1 = s1 if inner else 0.0
    z2 = s2 if inner else 0.0
    f = _norm3(c[0] + z1 * u[0] - z2 * w[0], c[1] + z1 * u[1] - z2 * w[1], c[2] + z1 * u[2] - z2 * w[2])
    if inner and f < lo_v:
        lo_v = f
        s_lo[o, 0], s_lo[o, 1] = s1, s2
    return feas, lo_v, hi_v


@jit
def scratch():
    """Work arrays of ``polygon_pair``: c, u, w, best, origins."""
    return np.empty(3), np.empty(3), np.empty(3), np.empty(6), np.empty((5, 4))


@jit
def polygon_kernel(tp0, tu, ip0, iu, rho, feasible, lo, hi, s_lo, s_hi):
    """``polygon`` for every row, written into the output arrays."""
    c, u, w, best, origins = scratch()
    for r in range(tp0.shape[0]):
        feasible[r], lo[r], hi[r] = polygon_pair(tp0, tu, r, ip0, iu, r, rho, c, u, w, best, origins,
                                                 s_lo, s_hi, r)


@jit
def bounds_pair(tp0, tu, a, ip0, iu, b, rho):
    """``enclosure`` of thumb row ``a`` and index row ``b``: ``(feasible, lo, hi)``."""
    a1, b1 = _x_range(tp0[a, 0], tu[a, 0], ip0[b, 0], iu[b, 0], rho)
    alpha, beta = tu[a, 1], -iu[b, 1]
    y_best = _mx(alpha * a1, alpha * b1) + _mx(beta, 0.0) + rho + (tp0[a, 1] - ip0[b, 1])
    feasible = (a1 <= b1) and (y_best >= 0)
    pa0, pa1, pa2 = tp0[a, 0] + a1 * tu[a, 0], tp0[a, 1] + a1 * tu[a, 1], tp0[a, 2] + a1 * tu[a, 2]
    pb0, pb1, pb2 = tp0[a, 0] + b1 * tu[a, 0], tp0[a, 1] + b1 * tu[a, 1], tp0[a, 2] + b1 * tu[a, 2]
    i0, i1, i2 = ip0[b, 0], ip0[b, 1], ip0[b, 2]
    w0, w1, w2 = iu[b, 0], iu[b, 1], iu[b, 2]
    q0, q1, q2 = i0 + w0, i1 + w1, i2 + w2
    h = _mx(_mx(_enorm3(pa0 - i0, pa1 - i1, pa2 - i2), _enorm3(pa0 - q0, pa1 - q1, pa2 - q2)),
            _mx(_enorm3(pb0 - i0, pb1 - i1, pb2 - i2), _enorm3(pb0 - q0, pb1 - q1, pb2 - q2)))
    low = (_enorm3((pa0 + pb0 - i0 - q0) / 2, (pa1 + pb1 - i1 - q1) / 2, (pa2 + pb2 - i2 - q2) / 2)
           - _enorm3(pb0 - pa0, pb1 - pa1, pb2 - pa2) / 2 - _enorm3(w0, w1, w2) / 2)
    g0 = _mx(_mx(_mn(pa0, pb0) - _mx(i0, q0), _mn(i0, q0) - _mx(pa0, pb0)), 0.0)
    g1 = _mx(_mx(_mn(pa1, pb1) - _mx(i1, q1), _mn(i1, q1) - _mx(pa1, pb1)), 0.0)
    g2 = _mx(_mx(_mn(pa2, pb2) - _mx(i2, q2), _mn(i2, q2) - _mx(pa2, pb2)), 0.0)
    return feasible, _mx(low, _enorm3(g0, g1, g2)), h


@jit
def bounds_kernel(tp0, tu, ip0, iu, rho, feasible, lo, hi):
    """``bounds`` for every row, written into the output arrays."""
    for r in range(tp0.shape[0]):
        feasible[r], lo[r], hi[r] = bounds_pair(tp0, tu, r, ip0, iu, r, rho)

"""The node pass of the converged lateral search, compiled: one batch of (sample, partner node)
pairs proves spans at the nodes, makes spans possible under the relaxed polygon, records the
cells the subdivision halves and keeps the best least-squares starts.

It is ``_lateral_search``'s numpy pass (``exact_pass`` then ``relaxed_pass``, the definitions,
kept as the twin the tests run against) written one pair at a time, with the same arithmetic in
the same order (``_lateral_kernel``) and the same batch semantics: per row and span, only the
first pair of the batch that covers the span tries a proof; the filters read the state as it was
when each pass began; starts are kept with ties broken in offer order. The search's results are
therefore the same to the last bit whichever pass runs. (A pair whose enclosure shows that its
polygon can change nothing is skipped before it: ``_may_prove_or_seed``, ``_may_mark_or_seed``.)
The screen that picks the pairs is ``_lateral_screen``.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import inline, jit
from ._jit import maximum as _mx
from ._jit import minimum as _mn
from ._lateral_kernel import (
    _dot3,
    _norm3,
    bounds_pair,
    polygon_pair,
    scratch,
)
from ._lateral_screen import _any_open


@jit
def _bisect(tp0, tu, a, ip0, iu, b, lo_s, hi_s, d, out):
    """``_lateral_polygon.bisect`` of one pair (``lo_s``, ``hi_s`` (2,)): the point into ``out`` (2,)."""
    base = np.empty(3)
    slope = np.empty(3)
    for k in range(3):
        p0 = tp0[a, k] + lo_s[0] * tu[a, k]
        q0 = ip0[b, k] + lo_s[1] * iu[b, k]
        p1 = tp0[a, k] + hi_s[0] * tu[a, k]
        q1 = ip0[b, k] + hi_s[1] * iu[b, k]
        base[k] = p0 - q0
        slope[k] = (p1 - q1) - (p0 - q0)
    aa = _dot3(slope[0], slope[1], slope[2], slope[0], slope[1], slope[2])
    bb = _dot3(base[0], base[1], base[2], slope[0], slope[1], slope[2])
    cc = _dot3(base[0], base[1], base[2], base[0], base[1], base[2]) - d * d
    root = (-bb + math.sqrt(_mx(bb * bb - aa * cc, 0.0))) / aa
    if not np.isfinite(root):
        root = 0.0
    root = _mn(_mx(root, 0.0), 1.0)
    for k in range(2):
        out[k] = _mn(_mx(lo_s[k] + root * (hi_s[k] - lo_s[k]), 0.0), 1.0)
    e = np.empty(3)
    for k in range(3):
        e[k] = (tp0[a, k] + out[0] * tu[a, k]) - (ip0[b, k] + out[1] * iu[b, k])
    if abs(math.sqrt(_dot3(e[0], e[1], e[2], e[0], e[1], e[2])) - d) > 1e-12 * (1.0 + d):
        lo_t, hi_t = 0.0, 1.0
        for _ in range(64):
            mid = (lo_t + hi_t) / 2
            s1 = lo_s[0] + mid * (hi_s[0] - lo_s[0])
            s2 = lo_s[1] + mid * (hi_s[1] - lo_s[1])
            for k in range(3):
                e[k] = (tp0[a, k] + s1 * tu[a, k]) - (ip0[b, k] + s2 * iu[b, k])
            if _norm3(e[0], e[1], e[2]) < d:
                lo_t = mid
            else:
                hi_t = mid
        mid = (lo_t + hi_t) / 2
        for k in range(2):
            out[k] = _mn(_mx(lo_s[k] + mid * (hi_s[k] - lo_s[k]), 0.0), 1.0)


@jit
def _holds(tp0, tu, a, ip0, iu, b, s1, s2, d, tol):
    """``_lateral_polygon.lateral_holds`` at the points ``s1, s2`` of one pair."""
    e = np.empty(3)
    lat = np.empty(3)
    lai = np.empty(3)
    for k in range(3):
        lat[k] = tp0[a, k] + s1 * ((tp0[a, k] + tu[a, k]) - tp0[a, k])
        lai[k] = ip0[b, k] + s2 * ((ip0[b, k] + iu[b, k]) - ip0[b, k])
        e[k] = lat[k] - lai[k]
    dist = _norm3(e[0], e[1], e[2])
    b0, b1 = ip0[b, 0], ip0[b, 0] + iu[b, 0]
    x = lat[0]
    return (abs(dist - d) <= tol) and (lat[1] >= lai[1]) and (_mn(b0, b1) <= x) and (x <= _mx(b0, b1))


@jit
def _violation(tp0, tu, a, ip0, iu, b, s1, s2):
    """``_lateral_polygon.violation`` of one pair at ``s1, s2``."""
    p0, p1 = tp0[a, 0] + s1 * tu[a, 0], tp0[a, 1] + s1 * tu[a, 1]
    q1 = ip0[b, 1] + s2 * iu[b, 1]
    x0 = ip0[b, 0]
    x1 = x0 + iu[b, 0]
    return (_mx(q1 - p1, 0.0) + _mx(_mn(x0, x1) - p0, 0.0)) + _mx(p0 - _mx(x0, x1), 0.0)


@jit
def _offer(seed_score, seed_q, seed_s, r, k, score, qrow, s1, s2):
    """``Open.offer`` of one start: kept if among the lowest, after the kept ones it ties with."""
    n = seed_score.shape[2]
    if not (score < seed_score[r, k, n - 1]):
        return
    pos = n - 1
    while pos > 0 and score < seed_score[r, k, pos - 1]:
        pos -= 1
    for m in range(n - 1, pos, -1):
        seed_score[r, k, m] = seed_score[r, k, m - 1]
        seed_q[r, k, m, :] = seed_q[r, k, m - 1, :]
        seed_s[r, k, m, :] = seed_s[r, k, m - 1, :]
    seed_score[r, k, pos] = score
    seed_q[r, k, pos, :] = qrow
    seed_s[r, k, pos, 0] = s1
    seed_s[r, k, pos, 1] = s2


@inline
def _gap_bound(lb, hb, d):
    """A lower bound, a little under, on the gap between span ``d`` and the interval of any
    polygon within the enclosure ``[lb, hb]`` (``bounds_pair``): the margin is far above the
    rounding of either."""
    return _mx(_mx(lb - d, d - hb), 0.0) - 1e-12 * ((1.0 + abs(d)) + (abs(lb) + abs(hb)))


@inline
def _may_prove_or_seed(r, lb, hb, spans, proven, seed_score, tol, rho, exclude):
    """Can the exact polygon of a pair with enclosure ``[lb, hb]`` change the state: prove an
    open span, or offer it a start better than its worst kept one? If not, the pass skips it,
    and the state is what it would have been: a start no better than the worst kept is not
    kept (``_offer``), and kept starts only get better."""
    last = seed_score.shape[2] - 1
    for k in range(spans.size):
        if proven[r, k]:
            continue
        g = _gap_bound(lb, hb, spans[k])
        if g <= tol:
            return True
        if exclude and g > rho + tol:
            continue
        if g < seed_score[r, k, last]:
            return True
    return False


@inline
def _may_mark_or_seed(r, snap_row, before_row, lb, hb, spans, proven, possible, provable, count, cap, seed_score,
                      relax):
    """Can the relaxed polygon of a pair with enclosure ``[lb, hb]`` change the state: make a
    span possible, record a cell that may be halved (cells recorded past ``cap`` are never
    halved: ``Open.recorded``), or offer a start better than the worst kept one?"""
    last = seed_score.shape[2] - 1
    for k in range(spans.size):
        if not snap_row[k]:
            continue
        g = _gap_bound(lb, hb, spans[k])
        if g > relax:
            continue
        if not possible[r, k]:
            return True
        if proven[r, k] or not provable[r]:
            continue
        if cap > 0 and count[r, k] <= cap:
            return True
        if not before_row[k] and g < seed_score[r, k, last]:
            return True
    return False


@jit
def node_pass(r_p0, r_u, n_p0, n_u, rows_thumb, ii, uu, spans, even, step, tol, shrink, rho, exclude,
              node_q, proven, possible, q, s, seed_score, seed_q, seed_s, provable, count, cap, rec):
    """Pairs (row ``ii``, node ``uu``; ``ii`` sorted) against the state arrays of ``Open``, in
    place; ``rec`` (S, pairs) gets the cells the relaxed test records (span-major, as the numpy
    pass appends them)."""
    n_pairs, n_spans = ii.size, spans.size
    if n_pairs == 0:
        return
    tp0, tu = (r_p0, r_u) if rows_thumb else (n_p0, n_u)
    ip0, iu = (n_p0, n_u) if rows_thumb else (r_p0, r_u)
    c, u, w, best, origins = scratch()
    sl = np.empty((1, 2))
    sh = np.empty((1, 2))
    sj = np.empty(2)
    r0 = ii[0]
    width = ii[n_pairs - 1] - r0 + 1
    snap = np.empty((width, n_spans), dtype=np.bool_)
    tried = np.zeros((width, n_spans), dtype=np.bool_)
    for r in range(width):
        for k in range(n_spans):
            snap[r, k] = (not proven[r0 + r, k]) and provable[r0 + r]
    for j in range(n_pairs):
        r, g = ii[j], uu[j]
        a, b = (r, g) if rows_thumb else (g, r)
        fb, lb, hb = bounds_pair(tp0, tu, a, ip0, iu, b, 0.0)
        if not (fb and _any_open(snap[r - r0], lb - tol, hb + tol, spans, even, step)):
            continue
        if not _may_prove_or_seed(r, lb, hb, spans, proven, seed_score, tol, rho, exclude):
            continue
        fe, le, he = polygon_pair(tp0, tu, a, ip0, iu, b, -shrink, c, u, w, best, origins, sl, sh, 0)
        if not fe:
            continue
        for k in range(n_spans):
            if proven[r, k]:
                continue
            d = spans[k]
            if (le - tol <= d) and (d <= he + tol) and not tried[r - r0, k]:
                tried[r - r0, k] = True
                _bisect(tp0, tu, a, ip0, iu, b, sl[0], sh[0], d, sj)
                if _holds(tp0, tu, a, ip0, iu, b, sj[0], sj[1], d, tol):
                    proven[r, k] = True
                    if exclude:
                        possible[r, k] = True
                    q[r, k, :] = node_q[g]
                    s[r, k, 0], s[r, k, 1] = sj[0], sj[1]
                    continue
            gap = _mx(_mx(le - d, d - he), 0.0)
            if exclude and not (gap <= rho + tol):
                continue
            st = sl[0] if le >= d else sh[0]
            _offer(seed_score, seed_q, seed_s, r, k, gap, node_q[g], st[0], st[1])
    if not exclude:
        return
    relax = rho + tol
    before = np.empty((width, n_spans), dtype=np.bool_)  # possible when the relaxed pass began
    for r in range(width):
        for k in range(n_spans):
            rr = r0 + r
            before[r, k] = possible[rr, k]
            unproven = (not proven[rr, k]) and provable[rr]
            snap[r, k] = (not possible[rr, k]) or (cap > 0 and unproven and count[rr, k] <= cap)
    for j in range(n_pairs):
        r, g = ii[j], uu[j]
        a, b = (r, g) if rows_thumb else (g, r)
        fb, lb, hb = bounds_pair(tp0, tu, a, ip0, iu, b, relax)
        if not (fb and _any_open(snap[r - r0], lb - relax, hb + relax, spans, even, step)):
            continue
        if not _may_mark_or_seed(r, snap[r - r0], before[r - r0], lb, hb, spans, proven, possible, provable,
                                 count, cap, seed_score, relax):
            continue
        fr, lr, hr = polygon_pair(tp0, tu, a, ip0, iu, b, relax, c, u, w, best, origins, sl, sh, 0)
        if not fr:
            continue
        for k in range(n_spans):
            d = spans[k]
            if not (snap[r - r0, k] and (lr - relax <= d) and (d <= hr + relax)):
                continue
            if cap > 0 and not proven[r, k] and provable[r]:
                rec[k, j] = True
                count[r, k] += 1
            if before[r - r0, k]:
                continue
            possible[r, k] = True
            if proven[r, k] or not provable[r]:
                continue
            st = sl[0] if lr >= d else sh[0]
            gap = _mx(_mx(lr - d, d - hr), 0.0)
            score = gap + _violation(tp0, tu, a, ip0, iu, b, st[0], st[1])
            _offer(seed_score, seed_q, seed_s, r, k, score, node_q[g], st[0], st[1])

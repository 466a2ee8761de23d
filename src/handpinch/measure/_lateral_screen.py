"""The screen of the converged lateral search's node pass, compiled: which (sample, partner node)
pairs the pass must see, by their segments' x and y ranges and midpoint distances against the
spans open at the sample, pruned by a tree of the partner's segments (``_lateral_tree``).

It is ``tests/reference/lateral_node_pass.candidates`` one sample at a time: the pairs, and
their order, are the same to the last bit.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import inline, jit
from ._jit import maximum as _mx
from ._jit import minimum as _mn
from ._lateral_kernel import _dot3


@jit
def _any_open(open_row, lo, hi, spans, even, step):
    """May a span open in ``open_row`` lie in ``[lo, hi]``? Evenly spaced spans are located by
    arithmetic (with 1e-7 of a step to spare, so never fewer), others by a search."""
    n = spans.size
    if lo != lo or hi != hi:
        return False
    if even:
        a = int(min(max(np.ceil((lo - spans[0]) / step - 1e-7), 0.0), n))
        b = int(min(max(np.floor((hi - spans[0]) / step + 1e-7) + 1.0, 0.0), n))
    else:
        a = int(np.searchsorted(spans, lo, side="left"))
        b = int(np.searchsorted(spans, hi, side="right"))
    for k in range(a, b):
        if open_row[k]:
            return True
    return False


@inline
def _passes(rows_thumb, need_e, need_r, rx0, rx1, ry0, ry1, gxlo, gxhi, gylo, gyhi, m0, m1, m2, c0, c1, c2,
            reach, open_e_row, open_r_row, spans, even, step, tol, relax):
    """The screen's test of one row (midpoint ``m``) against a node (midpoint ``c``), or against
    a group of nodes given the group's x and y extremes, centre and radius (``_lateral_tree``)."""
    if rows_thumb:
        txlo, txhi, tyhi, ixlo, ixhi, iylo = rx0, rx1, ry1, gxlo, gxhi, gylo
    else:
        txlo, txhi, tyhi, ixlo, ixhi, iylo = gxlo, gxhi, gyhi, rx0, rx1, ry0
    ok = need_e and (txhi >= ixlo - 0.0) and (txlo <= ixhi + 0.0) and (tyhi >= iylo - 0.0)
    ok_r = need_r and (txhi >= ixlo - relax) and (txlo <= ixhi + relax) and (tyhi >= iylo - relax)
    if not (ok or ok_r):
        return False
    e0, e1, e2 = m0 - c0, m1 - c1, m2 - c2
    dist = math.sqrt(_dot3(e0, e1, e2, e0, e1, e2))
    hit = ok and _any_open(open_e_row, dist - reach - tol, dist + reach + tol, spans, even, step)
    if not hit and ok_r:
        hit = _any_open(open_r_row, dist - reach - relax, dist + reach + relax, spans, even, step)
    return hit


@jit
def _band(open_e_row, open_r_row, need_e, need_r, spans, step, hr, relax):
    """``(lo, hi)``: the screen passes a node (or group) of reach ``R`` only at a midpoint
    distance within ``[lo - R, hi + R]``. It spans the open spans widened by the row's half
    length, the larger tolerance and a margin well above ``_any_open``'s slack and the rounding
    of a distance, so testing a squared distance against it first drops only pairs the full
    test drops, without its square root and span lookup."""
    lo, hi = np.inf, -np.inf
    for k in range(spans.size):
        if (need_e and open_e_row[k]) or (need_r and open_r_row[k]):
            lo = _mn(lo, spans[k])
            hi = _mx(hi, spans[k])
    margin = 1e-6 * ((1.0 + abs(step)) + (abs(lo) + abs(hi)))
    return lo - hr - relax - margin, hi + hr + relax + margin


@jit
def _mark(rows_thumb, need_e, need_r, rx0, rx1, ry0, ry1, m0, m1, m2, hr, open_e_row, open_r_row, spans,
          even, step, tol, relax, child, bound, leaf, slack, band_lo, band_hi, marked, stack):
    """The leaves some node of which may pass the screen against this row, into ``marked``;
    returns how many. ``band_lo``, ``band_hi``: the row's ``_band`` without the nodes' reach."""
    n = 0
    stack[0] = 0
    top = 1
    while top > 0:
        top -= 1
        t = stack[top]
        e0, e1, e2 = m0 - bound[t, 4], m1 - bound[t, 5], m2 - bound[t, 6]
        lo, hi = band_lo - bound[t, 7], band_hi + bound[t, 7]
        d2 = _dot3(e0, e1, e2, e0, e1, e2)
        if (lo > 0 and d2 < lo * lo) or d2 > hi * hi:
            continue
        if not _passes(rows_thumb, need_e, need_r, rx0, rx1, ry0, ry1, bound[t, 0], bound[t, 1], bound[t, 2],
                       bound[t, 3], m0, m1, m2, bound[t, 4], bound[t, 5], bound[t, 6], (hr + bound[t, 7]) + slack,
                       open_e_row, open_r_row, spans, even, step, tol, relax):
            continue
        if leaf[t] >= 0:
            marked[n] = leaf[t]
            n += 1
        else:
            stack[top] = child[t, 1]
            stack[top + 1] = child[t, 0]
            top += 2
    return n


@jit
def screen_pairs(live, nid, gx, runs, at, mid_r, half_r, box_r, rows_thumb, open_e, open_r, loose, spans, even,
                 step, tol, relax, child, bound, leaf, slack, walked_e, walked_r, marks, n_marks, out_i, out_u):
    """The pairs (row of ``live``, node of ``nid``) the node pass must see, row by row, nodes in
    ``nid``'s order, into ``out_i``, ``out_u``; returns how many.

    A pair is seen when its x ranges overlap and its y extremes allow the y condition, and the
    distance of the segments' midpoints, widened by their half lengths and the tolerance, may
    reach a span open at its row (``open_e``: to prove); or, with ``loose``, the same relaxed by
    ``relax`` for a span open to the relaxed test (``open_r``). ``box_r`` (4, n): x low, x high,
    y low, y high of each row's segment; ``mid_r``, ``half_r``: midpoints and half lengths.

    The nodes come in runs: ``gx`` (m, 8) is what the screen reads of each node
    (``_lateral_tree.gather``), run ``l`` its rows ``runs[l]:runs[l + 1]``, and ``at`` each
    row's position in ``nid``. Without a tree (``child`` empty) there is one run, in ``nid``'s
    order. With one (``_lateral_tree.Tree``'s arrays), run ``l`` holds the nodes of leaf ``l``:
    a row marks the leaves whose groups pass the same test on their bounds and meets only their
    nodes. The pairs are the same, as that test passes wherever a member's does, and are put
    back in ``nid``'s order. ``walked_e``, ``walked_r``, ``marks``, ``n_marks``: each row's last
    walk (``_lateral_search._walks``; no rows: every call walks).
    """
    use_tree = child.shape[0] > 0
    marked = np.zeros(max(leaf.size, 1), dtype=np.int64)  # leaves number fewer than the groups
    stack = np.empty(2 * child.shape[0] + 2, dtype=np.int64)
    hits = np.empty(nid.size, dtype=np.int64)
    longest = 0.0  # the nodes' largest half length
    for jj in range(nid.size):
        longest = _mx(longest, gx[jj, 7])
    n = 0
    n_spans = spans.size
    for li in range(live.size):
        i = live[li]
        need_e = False
        need_r = False
        for k in range(n_spans):
            need_e = need_e or open_e[i, k]
            need_r = need_r or open_r[i, k]
        need_r = need_r and loose
        if not (need_e or need_r):
            continue
        rx0, rx1, ry0, ry1 = box_r[0, i], box_r[1, i], box_r[2, i], box_r[3, i]
        m0, m1, m2, hr = mid_r[i, 0], mid_r[i, 1], mid_r[i, 2], half_r[i]
        row_e, row_r = open_e[i], open_r[i]
        band_lo, band_hi = _band(row_e, row_r, need_e, need_r, spans, step, hr, _mx(relax, tol))
        n_runs = 1
        if use_tree:
            kept = n_marks.size > 0 and n_marks[i] >= 0
            if kept:
                for k in range(n_spans):
                    kept = kept and (walked_e[i, k] == (need_e and row_e[k]))
                    kept = kept and (walked_r[i, k] == (need_r and row_r[k]))
            if kept:
                n_runs = n_marks[i]
                for rr in range(n_runs):
                    marked[rr] = marks[i, rr]
            else:
                row_slack = slack + 1e-12 * (((abs(m0) + abs(m1)) + abs(m2)) + hr)
                n_runs = _mark(rows_thumb, need_e, need_r, rx0, rx1, ry0, ry1, m0, m1, m2, hr, row_e, row_r,
                               spans, even, step, tol, relax, child, bound, leaf, row_slack, band_lo - row_slack,
                               band_hi + row_slack, marked, stack)
                if n_marks.size > 0:
                    n_marks[i] = n_runs
                    for rr in range(n_runs):
                        marks[i, rr] = marked[rr]
                    for k in range(n_spans):
                        walked_e[i, k] = need_e and row_e[k]
                        walked_r[i, k] = need_r and row_r[k]
        lo, hi = band_lo - longest, band_hi + longest
        lo2 = lo * lo if lo > 0 else -1.0
        hi2 = hi * hi
        n_hits = 0
        for rr in range(n_runs):
            run = marked[rr]
            for jj in range(runs[run], runs[run + 1]):
                e0, e1, e2 = m0 - gx[jj, 4], m1 - gx[jj, 5], m2 - gx[jj, 6]
                d2 = _dot3(e0, e1, e2, e0, e1, e2)
                if d2 < lo2 or d2 > hi2:
                    continue
                # ``_passes`` spelled out: called here, even inlined, it made the screen a third slower.
                if rows_thumb:
                    txlo, txhi, tyhi, ixlo, ixhi, iylo = rx0, rx1, ry1, gx[jj, 0], gx[jj, 1], gx[jj, 2]
                else:
                    txlo, txhi, tyhi, ixlo, ixhi, iylo = gx[jj, 0], gx[jj, 1], gx[jj, 3], rx0, rx1, ry0
                ok = need_e and (txhi >= ixlo - 0.0) and (txlo <= ixhi + 0.0) and (tyhi >= iylo - 0.0)
                ok_r = need_r and (txhi >= ixlo - relax) and (txlo <= ixhi + relax) and (tyhi >= iylo - relax)
                if not (ok or ok_r):
                    continue
                dist = math.sqrt(d2)
                reach = hr + gx[jj, 7]
                hit = ok and _any_open(row_e, dist - reach - tol, dist + reach + tol, spans, even, step)
                if not hit and ok_r:
                    hit = _any_open(row_r, dist - reach - relax, dist + reach + relax, spans, even, step)
                if hit:
                    hits[n_hits] = at[jj]
                    n_hits += 1
        if n_runs > 1:
            hits[:n_hits].sort()
        for h in range(n_hits):
            out_i[n] = i
            out_u[n] = nid[hits[h]]
            n += 1
    return n

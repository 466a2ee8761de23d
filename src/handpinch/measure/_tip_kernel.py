"""The converged tip screen compiled: tip distances and posture violations in one pass per pair
(``_tip_screen.gaps``), the spans each screened node covers, counted per sample
(``_tip_screen.span_counts``), and the blocks of the tiled upper bound screened node by node
(``_tip_screen.possible_tiled``).

The converged tip search screens hundreds of millions of (sample, node) pairs; numpy took a dozen
passes over arrays of pairs for each block. The arithmetic is the numpy code's in its order
(``tests/reference/tip_screen.py``), so both give the same values to the last bit.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import inline, jit, maximum


@jit
def gaps(a, tips, own, sign, d, viol):
    """``d[i, j] = |tips[r, j] - a[i]|`` and ``viol[i, j] = max(sign dy, -sign dz)``, with
    ``r = i`` when ``own`` (each sample its own row of tips) and ``r = 0`` otherwise."""
    n, m = d.shape
    for i in range(n):
        r = i if own else 0
        a0, a1, a2 = a[i, 0], a[i, 1], a[i, 2]
        for j in range(m):
            dx = tips[r, j, 0] - a0
            dy = tips[r, j, 1] - a1
            dz = tips[r, j, 2] - a2
            viol[i, j] = maximum(sign * dy, -sign * dz)
            d[i, j] = math.sqrt((dx * dx + dy * dy) + dz * dz)


@inline
def cover(x, r, values, start, inv, step):
    """The spans ``[first, last)`` within ``r`` of a distance ``x`` (``r`` includes the spans'
    slack), or a superset. Evenly spaced spans (``step`` > 0, ``inv = 1 / step``) are located
    by arithmetic, others by a search."""
    n_spans = values.size
    if step == 0:
        first = np.searchsorted(values, x - r, side="left")
        last = np.searchsorted(values, x + r, side="right")
    else:
        first = int(min(max(np.ceil((x - (start - (-r))) * inv), 0.0), n_spans))
        last = int(min(max(np.floor((x - (start - r)) * inv) + 1.0, 0.0), n_spans))
    return first, last


@jit
def span_counts(d, reach, mask, row, values, start, step, slack, out):
    """``out[row[e], k]`` += how many entries ``(e, x)`` with ``mask`` have span ``k`` within
    ``reach[e]`` (plus the spans' ``slack``) of their distance ``d[e, x]``, or a superset:
    ``cover``'s indices ``[first, last)`` counted per row (``out`` is (rows, S), zeroed)."""
    n_spans = values.size
    diff = np.zeros((out.shape[0], n_spans + 1), dtype=np.int64)
    inv = 1.0 / step if step != 0 else 0.0
    for e in range(d.shape[0]):
        rr = row[e]
        r = reach[e] + slack
        for x in range(d.shape[1]):
            if not mask[e, x]:
                continue
            first, last = cover(d[e, x], r, values, start, inv, step)
            diff[rr, first] += 1
            diff[rr, last] -= 1
    for rr in range(out.shape[0]):
        run = 0
        for k in range(n_spans):
            run += diff[rr, k]
            out[rr, k] += run


@jit
def tiled_blocks(a, d_rep, v_rep, reach, eps, sign, tips, members, radius, values, start, step, slack, poss):
    """The blocks of the tiled upper bound screened node by node, in place on ``poss`` (n, S),
    which holds on entry the spans some block's first node covers.

    A block (members ``members[b]``, within ``radius[b]`` of its first node, whose distance and
    violation are ``d_rep[i, b]``, ``v_rep[i, b]``) is screened for sample ``i`` when its first
    node, widened by the radius and ``eps[i]``, may be in posture and may cover a span not yet
    possible; each member in posture (violation within ``reach[i]``) then makes possible the
    spans within ``reach[i]`` of its distance to ``a[i]`` (as ``gaps`` computes it)."""
    n, nb = d_rep.shape
    n_spans = values.size
    inv = 1.0 / step if step != 0 else 0.0
    count = np.zeros(n_spans + 1, dtype=np.int64)
    more = np.zeros(n_spans, dtype=np.bool_)
    for i in range(n):
        # count[k]: spans below k not yet possible, so a block may add one in [first, last)
        # only if count[last] > count[first]; it is read before any block adds.
        for k in range(n_spans):
            count[k + 1] = count[k] + (0 if poss[i, k] else 1)
        if count[n_spans] == 0:
            continue
        more[:] = False
        ri, ei = reach[i], eps[i]
        r_member = ri + slack
        a0, a1, a2 = a[i, 0], a[i, 1], a[i, 2]
        for b in range(nb):
            if not ((v_rep[i, b] - radius[b]) - ei <= ri):
                continue
            first, last = cover(d_rep[i, b], ((ri + radius[b]) + ei) + slack, values, start, inv, step)
            if not (count[last] > count[first]):
                continue
            for x in range(members.shape[1]):
                g = members[b, x]
                dx = tips[g, 0] - a0
                dy = tips[g, 1] - a1
                dz = tips[g, 2] - a2
                if not (maximum(sign * dy, -sign * dz) <= ri):
                    continue
                f, last_m = cover(math.sqrt((dx * dx + dy * dy) + dz * dz), r_member, values, start, inv, step)
                for k in range(f, last_m):
                    more[k] = True
        for k in range(n_spans):
            if more[k]:
                poss[i, k] = True


@jit
def bracket(d, ok, poss, values, values2, start, step, shape, cand_a, cand_b):
    """The grid edges bracketing each possible (sample, span > 0) pair, into ``cand_a`` and
    ``cand_b`` (n * S, filled with -1): ``code = axis * M + node`` of the edge's low end, or -1.

    ``d`` (n, M) are the samples' distances to the grid's nodes (C order, ``shape``), ``ok`` (n, M)
    the nodes in posture. A node lies below ``c`` spans (``Spans.below``, by arithmetic on evenly
    spaced spans, else by a search of the squared spans ``values2``); an edge whose ends are both
    in posture brackets the spans ``[min c, max c)`` of its ends. Axes are searched last first,
    each only while the sample has a wanted span (possible, ``low c <= span < high c`` over its
    posture nodes) no earlier axis bracketed. Per axis, ``cand_a`` gets the edge of lowest
    ``min c`` (the last such in node order), ``cand_b`` (where still -1) that of highest ``min c``
    (the first such): the order in which numpy's assignments of the twin resolve repeats.
    """
    n, m = d.shape
    n_spans = values.size
    k = shape.size
    inv = 1.0 / step if step != 0 else 0.0
    c = np.empty(m, dtype=np.int64)
    wanted = np.zeros(n_spans, dtype=np.bool_)
    a_low = np.empty(n_spans, dtype=np.int64)
    a_code = np.empty(n_spans, dtype=np.int64)
    b_low = np.empty(n_spans, dtype=np.int64)
    b_code = np.empty(n_spans, dtype=np.int64)
    for i in range(n):
        low_c, high_c = n_spans + 1, -1
        for x in range(m):
            if step == 0:
                c[x] = np.searchsorted(values2, d[i, x] * d[i, x], side="left")
            else:
                c[x] = int(min(max(np.ceil((d[i, x] - start) * inv), 0.0), n_spans))
            if ok[i, x]:
                low_c = min(low_c, c[x])
                high_c = max(high_c, c[x])
        for t in range(n_spans):
            wanted[t] = low_c <= t and t < high_c and poss[i, t] and values[t] > 0
        base = i * n_spans
        inner = 1
        for j in range(k - 1, -1, -1):
            need = False
            for t in range(n_spans):
                need = need or (wanted[t] and cand_a[base + t] < 0)
            if not need:
                break
            size = shape[j]
            if size > 1:
                a_code[:] = -1
                b_code[:] = -1
                # The edges' low ends in node order: every node but the last along axis j.
                for outer in range(m // (size * inner)):
                    for node in range(outer * size * inner, (outer * size + size - 1) * inner):
                        other = node + inner
                        c0, c1 = c[node], c[other]
                        if c0 == c1 or not (ok[i, node] and ok[i, other]):
                            continue
                        low, high = min(c0, c1), max(c0, c1)
                        code = j * m + node
                        for t in range(low, high):
                            if a_code[t] < 0 or low <= a_low[t]:
                                a_low[t], a_code[t] = low, code
                            if b_code[t] < 0 or low > b_low[t]:
                                b_low[t], b_code[t] = low, code
                for t in range(n_spans):
                    if a_code[t] >= 0:
                        cand_a[base + t] = a_code[t]
                    if b_code[t] >= 0 and cand_b[base + t] < 0:
                        cand_b[base + t] = b_code[t]
            inner *= size


@jit
def starts(d, viol, poss, bracketed, values, shape, seeds, weight, limit2, out_row, out_span, out_node):
    """The solver starts of the possible (sample, span > 0) pairs no edge brackets, into the
    ``out_*`` arrays (span by span, then sample by sample, best first); returns how many.

    Ranking residual ``(d - s)^2 + weight * max(0, violation)^2``, in float32 (it only ranks). Over
    each slab of the grid joint with the most values its least residual (first in node order);
    the ``seeds`` slabs of least residual, ties to the lower slab, give a start each at that
    node, the best always and the others only if their residual is at most ``limit2``."""
    n, m = d.shape
    k = shape.size
    j, slabs = 0, 1
    for a in range(k):
        if shape[a] > slabs:
            j, slabs = a, shape[a]
    after = 1
    for a in range(j + 1, k):
        after *= shape[a]
    before = m // (slabs * after)
    kk = min(seeds, slabs)
    value = np.empty(slabs, dtype=np.float32)
    inside = np.empty(slabs, dtype=np.int64)
    taken = np.zeros(slabs, dtype=np.bool_)
    w32 = np.float32(weight)
    out = 0
    for t in range(values.size):
        if values[t] == 0:
            continue
        s32 = np.float32(values[t])
        for i in range(n):
            if not poss[i, t] or bracketed[i, t]:
                continue
            for sl in range(slabs):
                best = np.float32(np.inf)
                at = -1
                for b in range(before):
                    for a in range(after):
                        node = (b * slabs + sl) * after + a
                        g = np.float32(d[i, node]) - s32
                        h = np.float32(max(viol[i, node], 0.0))
                        r = g * g + (h * h) * w32
                        if at < 0 or r < best:
                            best, at = r, b * after + a
                value[sl], inside[sl] = best, at
                taken[sl] = False
            for rank in range(kk):
                pick = -1
                for sl in range(slabs):
                    if not taken[sl] and (pick < 0 or value[sl] < value[pick]):
                        pick = sl
                taken[pick] = True
                if rank > 0 and not (value[pick] <= limit2):
                    continue
                w = inside[pick]
                out_row[out], out_span[out] = i, t
                out_node[out] = (w // after) * (slabs * after) + pick * after + w % after
                out += 1
    return out

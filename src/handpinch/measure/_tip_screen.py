"""The screen of the converged tip-pinch search on large partner grids (``handpinch.measure.tip``
drives it): tip distances and posture violations, the upper bound over blocks of the fine grid,
and the fine edges and starts of small shells."""

from __future__ import annotations

import numpy as np

from ..detect.geometry import norm3

_PAIRS = 2**15  # sample-node pairs per chunk of fine nodes
# Shells holding at most this many fine nodes are searched for fine edges from their nodes, and
# get a start from the nearest ``_NEAREST`` fine nodes.
_BALL = 256
_NEAREST = 16
# Refinement starts are ranked by (d - s)^2 + W * (posture violation)^2: with W large, a node in
# posture near the shell ranks first (the solver then only has to move along the shell), and a
# violating node only where none is in posture. W = 1 loses samples whose shell barely reaches
# the posture region.
HINGE_WEIGHT = 100.0


def ball_edges(pb, grid, tree, rows, ss, li, si):
    """Fine-grid edges ``(local, span, code)`` bracketing the (sample ``li``, span ``si``) pairs
    whose shell holds at most ``_BALL`` nodes: an edge from a node inside the shell (in posture)
    to an axis neighbour outside it (in posture), one per pair; and for those pairs a solver
    start ``(local, span, q0)``: the fine node of least ranking residual among the ``_NEAREST``
    nodes nearest the sample's tip (a shell that small may hold no node, or no edge, and the
    coarse grid's nodes are far from it)."""
    empty = np.zeros((0, 3), dtype=np.int64)
    k = grid.q.shape[1]
    none = (np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros((0, k)))
    if li.size == 0:
        return empty, none
    centre, radius = pb.tip[rows[li]], ss[si]
    count = tree.query_ball_point(centre, radius, return_length=True)
    few = np.flatnonzero(count <= _BALL)
    starts = none
    if few.size:
        kk = min(_NEAREST, grid.q.shape[0])
        gap, idx = tree.query(centre[few], k=kk)
        idx = np.asarray(idx).reshape(few.size, kk)
        b = grid.tip[idx]
        off = np.maximum(pb.sign * (b[..., 1] - centre[few, None, 1]),
                         -pb.sign * (centre[few, None, 2] - b[..., 2]))
        res = (np.asarray(gap).reshape(few.size, kk) - radius[few, None]) ** 2
        res += HINGE_WEIGHT * np.maximum(off, 0.0) ** 2
        best = idx[np.arange(few.size), np.argmin(res, axis=1)]
        starts = (li[few], si[few], grid.q[best])
    small = np.flatnonzero((count > 0) & (count <= _BALL))
    if small.size == 0:
        return empty, starts
    inside = tree.query_ball_point(centre[small], radius[small])
    pair = np.repeat(small, count[small])
    node = np.concatenate([np.asarray(x, dtype=np.int64) for x in inside])
    m, shape = grid.q.shape[0], grid.shape
    stride = np.cumprod((1, *shape[::-1]))[:-1][::-1]
    a = pb.tip[rows[li[pair]]]
    sign = pb.sign

    def in_posture(nodes):
        b = grid.tip[nodes]
        return np.maximum(sign * (b[:, 1] - a[:, 1]), -sign * (a[:, 2] - b[:, 2])) <= 0

    ok = in_posture(node)
    found = []
    for j in range(len(shape)):
        at = (node // stride[j]) % shape[j]
        for step in (-1, 1):
            other = node + step * stride[j]
            valid = ok & (at + step >= 0) & (at + step < shape[j])
            other = np.where(valid, other, node)
            far = norm3(grid.tip[other] - a) > radius[pair]
            sel = np.flatnonzero(valid & far & in_posture(other))
            found.append(np.column_stack([pair[sel], j * m + np.minimum(node[sel], other[sel])]))
    cand = np.concatenate(found)
    _, first = np.unique(cand[:, 0], return_index=True)
    cand = cand[first]
    return np.column_stack([li[cand[:, 0]], si[cand[:, 0]], cand[:, 1]]), starts


def gaps(a, tips, sign):
    """Tip distances ``(n, M)`` of samples ``a`` to ``tips`` (M, 3), or to their own row of
    ``tips`` (n, M, 3), and the posture violation ``max(sign * dy, -sign * dz)``; every caller
    evaluates them by these same expressions, so a node's values do not depend on which screen
    computed them."""
    t = tips if tips.ndim == 3 else tips[None]
    dy = t[:, :, 1] - a[:, 1, None]
    dz = t[:, :, 2] - a[:, 2, None]
    viol = np.maximum(sign * dy, -sign * dz)
    d = t[:, :, 0] - a[:, 0, None]
    d *= d
    dy *= dy
    dz *= dz
    d += dy
    d += dz
    del dy, dz
    np.sqrt(d, out=d)
    return d, viol


def covered(first, last, mask, row, n, s_count):
    """(n, S) whether some entry with ``mask`` covers each span: entry ``(r, x)`` covers spans
    ``[first, last)`` of row ``row[r]`` (``row`` None: row ``r``)."""
    width = s_count + 2
    base = (np.arange(first.shape[0]) if row is None else row) * width
    dump = n * width  # the bin of entries outside every possible cell
    first = np.where(mask, first + base[:, None], dump)
    last = np.where(mask, last + base[:, None], dump)
    cover = (np.bincount(first.reshape(-1), minlength=dump + 1)
             - np.bincount(last.reshape(-1), minlength=dump + 1))[:dump]
    return np.cumsum(cover.reshape(n, width), axis=1)[:, :s_count] > 0


def possible_tiled(a, d, viol, reach, eps, sign, grid, tl, ss):
    """The upper bound of ``tip._screen`` over the fine grid, visiting few fine nodes: the same
    answer as screening every node.

    A block's first node is a fine node and is screened as such. The other nodes of a block lie
    within ``radius`` of it, so their distance and posture violation differ from its by at most
    that: a block whose first node misses a span's shell, or the posture half-spaces, by more than
    ``reach + radius`` holds no node that covers the span. Only the blocks that may still cover a
    span no first node covers are screened node by node.
    """
    n, s_count = d.shape[0], ss.size
    poss = covered(*ss.cover(d, reach), viol <= reach, None, n, s_count)
    wide = reach + tl.radius[None, :] + eps
    maybe = viol - tl.radius[None, :] - eps <= reach
    first, last = ss.cover(d, wide)
    # A block that may cover a span no first node covers is screened node by node.
    count = np.zeros((n, s_count + 1), dtype=np.int32)
    np.cumsum(~poss, axis=1, out=count[:, 1:])
    hit = maybe & (np.take_along_axis(count, last, axis=1) > np.take_along_axis(count, first, axis=1))
    row, block = np.nonzero(hit)
    step = _PAIRS // tl.members.shape[1] + 1
    for r0 in range(0, row.size, step):
        r, b = row[r0:r0 + step], block[r0:r0 + step]
        tips = grid.tip[tl.members[b]]  # (P, T, 3)
        dd, vv = gaps(a[r], tips, sign)
        poss |= covered(*ss.cover(dd, reach[r]), vv <= reach[r], r, n, s_count)
    return poss

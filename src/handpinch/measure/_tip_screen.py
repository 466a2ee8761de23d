"""The screen of the converged tip-pinch search on large partner grids (``handpinch.measure.tip``
drives it): tip distances and posture violations, the upper bound over blocks of the fine grid,
the fine edges and starts of small shells, and the exclusion of pairs by halving their kept
cells."""

from __future__ import annotations

import numpy as np

from ..detect.geometry import norm3
from .cells import children, refine_cells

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
    samples, which = np.unique(li, return_inverse=True)
    count = _ball_counts(tree, pb.tip[rows[samples]], radius, _BALL, which.reshape(-1))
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


def _ball_counts(tree, centre, radius, most, at):
    """``tree.query_ball_point(centre[at], radius, return_length=True)`` where it is at most
    ``most``, and some number above ``most`` elsewhere.

    A ball as wide as the hand holds most of the grid, and counting all of it is what the search
    needed least. A ball holds more than ``most`` nodes when its radius exceeds the distance of
    the centre's ``most + 1``-th nearest node, found once per centre for all its radii; only the
    balls that are not clearly so are counted.
    """
    count = np.full(at.size, most + 1, dtype=np.int64)
    surely = np.zeros(at.size, dtype=bool)
    if tree.n > most and at.size:
        gap, _ = tree.query(centre, k=[most + 1])
        surely = np.asarray(gap).reshape(-1)[at] < radius * (1 - 1e-9)
    exact = np.flatnonzero(~surely)
    count[exact] = tree.query_ball_point(centre[at[exact]], radius[exact], return_length=True)
    return count


def gaps(a, tips, sign):
    """Tip distances ``(n, M)`` of samples ``a`` to ``tips`` (M, 3), or to their own row of
    ``tips`` (n, M, 3), and the posture violation ``max(sign * dy, -sign * dz)``; every caller
    evaluates them here (compiled: ``_tip_kernel.gaps``), so a node's values do not depend on
    which screen computed them."""
    from ._tip_kernel import gaps as kernel

    t = np.ascontiguousarray(tips if tips.ndim == 3 else tips[None], dtype=float)
    a = np.ascontiguousarray(a, dtype=float)
    d = np.empty((a.shape[0], t.shape[1]))
    viol = np.empty_like(d)
    kernel(a, t, t.shape[0] > 1, float(sign), d, viol)
    return d, viol


def span_counts(ss, d, reach, mask, row, n, counts=False):
    """(n, S) whether some entry ``(e, x)`` with ``mask`` covers each span: entry ``(e, x)``
    covers the spans ``_tip_kernel.cover`` gives within ``reach[e]`` of ``d[e, x]``, at row ``row[e]``
    (``row`` None: row ``e``); with ``counts``, how many do. Compiled: ``_tip_kernel``."""
    from ._tip_kernel import span_counts as kernel

    d = np.ascontiguousarray(d, dtype=float)
    rows = np.arange(d.shape[0]) if row is None else np.ascontiguousarray(row, dtype=np.int64)
    r = np.ascontiguousarray(np.broadcast_to(reach, (d.shape[0], 1))[:, 0], dtype=float)
    out = np.zeros((n, ss.size), dtype=np.int64)
    kernel(d, r, np.ascontiguousarray(mask), rows, ss.values, ss.start, ss.step, ss.slack, out)
    return out if counts else out > 0


def possible_tiled(a, d, viol, reach, eps, sign, grid, tl, ss):
    """The upper bound of ``tip._screen`` over the fine grid, visiting few fine nodes: the same
    answer as screening every node; and per (sample, span) how many blocks' first nodes cover it.

    A block's first node is a fine node and is screened as such. The other nodes of a block lie
    within ``radius`` of it, so their distance and posture violation differ from its by at most
    that: a block whose first node misses a span's shell, or the posture half-spaces, by more than
    ``reach + radius`` holds no node that covers the span. Only the blocks that may still cover a
    span no first node covers are screened node by node (compiled: ``_tip_kernel.tiled_blocks``).
    """
    from ._tip_kernel import tiled_blocks

    n = d.shape[0]
    reps = span_counts(ss, d, reach, viol <= reach, None, n, counts=True)
    poss = reps > 0
    c = np.ascontiguousarray
    tiled_blocks(c(a, dtype=float), c(d), c(viol), c(np.broadcast_to(reach, (n, 1))[:, 0], dtype=float),
                 c(np.broadcast_to(eps, (n, 1))[:, 0], dtype=float), float(sign), grid.tip, tl.members, tl.radius,
                 ss.values, ss.start, ss.step, ss.slack, poss)
    return poss, reps


def bracket(d, ok, poss, grid, ss):
    """The two grid edges ``(cand_a, cand_b)``, (n * S,) codes ``axis * M + node`` or -1, that
    bracket each possible (sample, span > 0) pair: an edge brackets span ``i`` when both its ends
    are in posture (``ok``) and ``i`` lies in ``[min c, max c)`` of its ends, ``c`` the number of
    spans below the node's distance ``d`` (compiled: ``_tip_kernel.bracket``). A bracketing edge
    needs posture nodes on both sides of the shell, so only pairs with ``min c <= i < max c`` over
    the sample's posture nodes are wanted; axes are searched in turn, last first, each only for
    the samples that still have such a pair unbracketed."""
    from ._tip_kernel import bracket as kernel

    n = d.shape[0]
    cand_a = np.full(n * ss.size, -1, dtype=np.int64)
    cand_b = np.full(n * ss.size, -1, dtype=np.int64)
    c = np.ascontiguousarray
    kernel(c(d), c(ok), c(poss), ss.values, ss.values * ss.values, ss.start, ss.step,
           np.asarray(grid.shape, dtype=np.int64), cand_a, cand_b)
    return cand_a, cand_b


def solver_starts(d, viol, grid, values, poss, bracketed, seeds, limit):
    """Solver starts ``(local, span, q0)`` for the possible (sample, span > 0) pairs that no edge
    brackets (compiled: ``_tip_kernel.starts``).

    The residual ``(d - s)^2 + W max(0, posture violation)^2`` (``HINGE_WEIGHT``; float32: it
    only ranks) is minimised over each slab of the grid joint with the most values, and the
    ``seeds`` best slabs (ties to the lower slab) give the starts: good nodes spread over that
    joint rather than crowded in one place. After the best, a start whose residual is above
    ``limit^2`` is not tried.
    """
    from ._tip_kernel import starts as kernel

    n = d.shape[0]
    kk = min(seeds, max(grid.shape or (1,)))
    size = int(np.count_nonzero(values > 0)) * n * kk
    row, span, node = (np.empty(size, dtype=np.int64) for _ in range(3))
    c = np.ascontiguousarray
    count = kernel(c(d), c(viol), c(poss), c(bracketed), values, np.asarray(grid.shape, dtype=np.int64), int(seeds),
                   np.float32(HINGE_WEIGHT), np.float32(limit) ** 2, row, span, node)
    return row[:count], span[:count], grid.q[node[:count]]


def _eps(a, scale):
    """The rounding margin of a distance from samples ``a``, per row, as ``tip._screen``'s."""
    return 1e-12 * (1.0 + np.max(np.abs(a), axis=1) + scale)


def kept_nodes(pb, grid, tl, rows, ss, li, si, bounded, most):
    """The fine-grid nodes whose cells the upper bound keeps for the (sample ``li``, span ``si``)
    pairs: ``(pair, node)`` (each node once per pair), and which pairs were gathered.

    A node is kept when its posture violation and its distance's gap to the span are both within
    ``reach = rho + tol + eps`` (with per-row bounds, also when its cell meets them): the test of
    ``tip._screen``, node by node. With tiles ``tl`` only the blocks whose first node passes the
    test widened by the block's radius are visited, and a pair with more than ``most`` such
    blocks is not gathered (its cells are too many to refine for less than the solver costs).
    """
    r, s = rows[li], ss.values[si]
    a = pb.tip[r]
    scale = grid.scale
    reach = grid.rho + pb.tol + _eps(a, scale)
    m = grid.q.shape[0]
    gathered = np.ones(li.size, dtype=bool)
    if tl is None:
        groups = [(np.arange(li.size), np.broadcast_to(np.arange(m), (li.size, m)), None)]
    else:
        groups = []
        rep_tip = tl.coarse.tip[tl.rep]
        t = tl.members.shape[1]
        # A block at an odd end of a joint repeats nodes; each is visited once.
        same = tl.members[:, :, None] == tl.members[:, None, :]
        repeat = (same & np.tri(t, t, -1, dtype=bool)[None]).any(axis=2)
        step = max(1, _PAIRS // tl.rep.size)
        for p0 in range(0, li.size, step):
            sel = np.arange(p0, min(p0 + step, li.size))
            d, viol = gaps(a[sel], rep_tip, pb.sign)
            # A member is within the block's radius of its first node; eps covers the rounding.
            wide = (reach[sel] + _eps(a[sel], scale))[:, None] + tl.radius[None, :]
            hit = (viol <= wide) & (np.abs(d - s[sel, None]) <= wide)
            many = hit.sum(axis=1) > most
            gathered[sel[many]] = False
            hit[many] = False
            pr, blk = np.nonzero(hit)
            groups.append((sel[pr], tl.members[blk], repeat[blk]))
    pairs, nodes = [], []
    for sel, node, rep in groups:
        step = max(1, _PAIRS // node.shape[1])
        for c0 in range(0, sel.size, step):
            ps, nd = sel[c0:c0 + step], node[c0:c0 + step]
            d, viol = gaps(a[ps], grid.tip[nd], pb.sign)
            ok = (viol <= reach[ps, None]) & (np.abs(d - s[ps, None]) <= reach[ps, None])
            if rep is not None:
                ok &= ~rep[c0:c0 + step]
            if bounded:
                q = grid.q[nd]
                ok &= np.all((q >= pb.lower[r[ps], None] - grid.half)
                             & (q <= pb.upper[r[ps], None] + grid.half), axis=2)
            pi, ni = np.nonzero(ok)
            pairs.append(ps[pi])
            nodes.append(nd[pi, ni])
    none = [np.zeros(0, dtype=np.int64)]
    return np.concatenate(pairs + none), np.concatenate(nodes + none), gathered


def cell_test(pb, rows, spans, scale, lipschitz, first=None):
    """The upper bound's test of one cell, at any size: ``keep(pair, centres, half)`` for the
    (sample ``rows[pair]``, span ``spans[pair]``) pairs.

    Every box point of a cell within the row's bounds is within ``half`` of the cell's centre
    clipped to those bounds (clipping moves the centre towards every such point), and the segment
    between them lies in the box, so the partner's tip there is within ``rho = lipschitz @ half``
    of the tip at the clipped centre. A cell is dropped when it misses the row's bounds, or when
    that tip is farther than ``rho`` (plus ``tol`` and rounding) from the span's shell or from a
    posture half-space: no point of it is within ``tol`` of the span in posture.

    ``first``, optional: ``(half, tips)`` where ``tips(pair, centres)`` gives the tips at the
    clipped centres of cells of that half-width from a table (the first level's cells are the
    same for every pair that keeps a node, so their tips are composed once).
    """
    part = pb.partner

    def keep(pair, centres, half):
        r = rows[pair]
        lo, hi = pb.lower[r], pb.upper[r]
        meets = np.all((centres + half >= lo) & (centres - half <= hi), axis=1)
        if first is not None and np.array_equal(half, first[0]):
            tip = first[1](pair, centres)
        else:
            tip = part.positions(np.clip(centres, lo, hi), (part.tip,))[part.tip]
        a = pb.tip[r]
        d, viol = gaps(a, tip[:, None, :], pb.sign)
        reach = float(np.sum(np.where(half > 0, lipschitz * half, 0.0))) + pb.tol + _eps(a, scale)
        return meets & (viol[:, 0] <= reach) & (np.abs(d[:, 0] - spans[pair]) <= reach)

    return keep


def _first_level(part, grid, node):
    """``(half, tips)`` for ``cell_test``: the tips at the box-clipped centres of the children of
    the cells of ``node`` (grid nodes), composed once per node. A child is told from its centre's
    side of its node along each split joint."""
    split = np.flatnonzero(grid.half > 0)
    nodes, index = np.unique(node, return_inverse=True)
    kids, half = children(grid.q[nodes], grid.half)
    table = part.positions(np.clip(kids, part.lower, part.upper), (part.tip,))[part.tip]
    table = table.reshape(nodes.size, 2 ** split.size, 3)
    weight = 2 ** np.arange(split.size)[::-1]  # a child's index from its sides (``children``)

    def tips(cell, centres):
        up = centres[:, split] > grid.q[node[cell]][:, split]
        return table[index[cell], up @ weight]

    return half, tips


def exclude(pb, grid, tl, rows, ss, li, si, bounded, *, depth, cap, most, cells):
    """Which (sample ``li``, span ``si``) pairs may still hold a partner once the cells the upper
    bound keeps are halved ``depth`` times (``handpinch.measure.cells.refine_cells``, each cell a
    row of its own): False is a proof that none does; True where a cell survived, or where the
    pair has more cells than are worth refining (more than ``most`` blocks of tiles or ``cells``
    cells: the solver decides such a pair for less)."""
    if not np.any(grid.half > 0):
        return np.ones(li.size, dtype=bool)  # one cell covers the box: nothing to halve
    pair, node, gathered = kept_nodes(pb, grid, tl, rows, ss, li, si, bounded, most)
    count = np.bincount(pair, minlength=li.size)
    small = gathered & (count <= cells)
    sel = small[pair]
    pair, node = pair[sel], node[sel]
    scale = grid.scale
    first = None if bounded or node.size == 0 else _first_level(pb.partner, grid, node)
    keep = cell_test(pb, rows[li[pair]], ss.values[si[pair]], scale,
                     pb.partner.point_lipschitz(pb.partner.tip), first)
    alive = refine_cells(pair.size, np.arange(pair.size), grid.q[node], grid.half, keep, depth=depth, cap=cap)
    out = ~small
    out[pair[alive]] = True
    return out

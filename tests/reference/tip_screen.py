"""The tip distances and posture violations of the converged tip screen, the spans its nodes
cover, and the tiled upper bound, over numpy arrays: the definitions the compiled
``handpinch.measure._tip_kernel.gaps``, ``span_counts`` and ``tiled_blocks`` (through
``_tip_screen.possible_tiled``) must match bit for bit."""

from __future__ import annotations

import numpy as np

from handpinch.measure._tip_screen import HINGE_WEIGHT


def gaps(a, tips, sign):
    """Tip distances ``(n, M)`` of samples ``a`` to ``tips`` (M, 3), or to their own row of
    ``tips`` (n, M, 3), and the posture violation ``max(sign * dy, -sign * dz)``; as
    ``_tip_screen.gaps``."""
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


def covered(first, last, mask, row, n, s_count, counts=False):
    """(n, S) whether some entry with ``mask`` covers each span: entry ``(r, x)`` covers spans
    ``[first, last)`` of row ``row[r]`` (``row`` None: row ``r``); with ``counts``, how many do."""
    width = s_count + 2
    base = (np.arange(first.shape[0]) if row is None else row) * width
    dump = n * width  # the bin of entries outside every possible cell
    first = np.where(mask, first + base[:, None], dump)
    last = np.where(mask, last + base[:, None], dump)
    cover = (np.bincount(first.reshape(-1), minlength=dump + 1)
             - np.bincount(last.reshape(-1), minlength=dump + 1))[:dump]
    count = np.cumsum(cover.reshape(n, width), axis=1)[:, :s_count]
    return count if counts else count > 0


def cover(ss, d, reach):
    """Indices ``[first, last)`` of the spans ``ss`` (``_tip_parts.Spans``) within ``reach`` of
    each distance, or a superset: ``_tip_kernel.cover``, over arrays."""
    r = reach + ss.slack
    if ss.step == 0:
        return (np.searchsorted(ss.values, d - r, "left").astype(np.int64),
                np.searchsorted(ss.values, d + r, "right").astype(np.int64))
    out = []
    for shift, rnd, add in ((-r, np.ceil, 0), (r, np.floor, 1)):
        t = np.subtract(d, ss.start - shift)
        t *= 1.0 / ss.step
        rnd(t, out=t)
        t += add
        np.clip(t, 0, ss.size, out=t)
        out.append(t.astype(np.int64))
    return out[0], out[1]


def span_counts(ss, d, reach, mask, row, n, counts=False):
    """``_tip_screen.span_counts``: ``covered`` of the spans ``cover`` gives."""
    return covered(*cover(ss, d, reach), mask, row, n, ss.size, counts)


_PAIRS = 2**15  # sample-node pairs per chunk of fine nodes


def possible_tiled(a, d, viol, reach, eps, sign, grid, tl, ss):
    """``_tip_screen.possible_tiled``: the blocks whose first node may cover a span no first
    node covers, widened by the block's radius, screened node by node."""
    n, s_count = d.shape[0], ss.size
    reps = span_counts(ss, d, reach, viol <= reach, None, n, counts=True)
    poss = reps > 0
    wide = reach + tl.radius[None, :] + eps
    maybe = viol - tl.radius[None, :] - eps <= reach
    first, last = cover(ss, d, wide)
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
        poss |= span_counts(ss, dd, reach[r], vv <= reach[r], r, n)
    return poss, reps


def below(ss, d):
    """The number of spans ``ss`` below each distance (off by one right at a span: it only picks
    edges to bisect, which are checked)."""
    if ss.step == 0:
        return np.searchsorted(ss.values * ss.values, d * d, "left").astype(np.int16)
    t = np.subtract(d, ss.start)
    t *= 1.0 / ss.step
    np.ceil(t, out=t)
    np.clip(t, 0, ss.size, out=t)
    return t.astype(np.int16)


def bracket(d, ok, poss, grid, ss):
    """``_tip_screen.bracket``: the edges are found per axis over the whole chunk, and repeated
    keys resolved by the order of numpy's fancy assignment."""
    n, s_count = d.shape[0], ss.size
    c = below(ss, d)
    cand_a = np.full(n * s_count, -1, dtype=np.int64)
    cand_b = np.full(n * s_count, -1, dtype=np.int64)
    low_c = np.where(ok, c, s_count + 1).min(axis=1)
    high_c = np.where(ok, c, -1).max(axis=1)
    span_i = np.arange(s_count)
    wanted = ((low_c[:, None] <= span_i) & (span_i < high_c[:, None]) & poss
              & (ss.values > 0)[None, :])
    inner = 1
    for j in reversed(range(len(grid.shape))):
        sub = np.flatnonzero((wanted & (cand_a.reshape(n, s_count) < 0)).any(axis=1))
        if sub.size == 0:
            break
        if grid.shape[j] > 1:
            _edges(c[sub], ok[sub], sub, grid.shape, j, inner, s_count, cand_a, cand_b)
        inner *= grid.shape[j]
    return cand_a, cand_b


def _edges(c, ok, sub, shape, j, inner, s_count, cand_a, cand_b) -> None:
    """Record the bracketing edges along axis ``j`` (stride ``inner`` in the flat grid) of the
    chunk's samples ``sub`` (whose rows ``c`` and ``ok`` hold)."""
    n, m = c.shape
    cc, oo = c.reshape((n, *shape)), ok.reshape((n, *shape))
    lo = [slice(None)] * cc.ndim
    hi = list(lo)
    lo[j + 1], hi[j + 1] = slice(0, -1), slice(1, None)
    valid = cc[tuple(lo)] != cc[tuple(hi)]
    valid &= oo[tuple(lo)]
    valid &= oo[tuple(hi)]
    flat = np.flatnonzero(valid)
    if flat.size == 0:
        return
    per = valid[0].size
    r, e = np.divmod(flat, per)
    node = e + (e // (inner * (shape[j] - 1))) * inner  # the edge's low end in the full grid
    at = r * m + node
    r = sub[r]
    c_lo, c_hi = c.reshape(-1)[at], c.reshape(-1)[at + inner]
    low = np.minimum(c_lo, c_hi).astype(np.int64)
    span_w = np.abs(c_hi.astype(np.int64) - c_lo)
    code = j * m + node
    for w in range(int(span_w.max())):
        sel = span_w > w
        key = r[sel] * s_count + low[sel] + w
        cand_a[key] = code[sel]
        fresh = cand_b[key] < 0
        cand_b[key[fresh][::-1]] = code[sel][fresh][::-1]


def solver_starts(d, viol, grid, ss, poss, bracketed, seeds, limit):
    """``_tip_screen.solver_starts``: each slab's residual by array reshaping, the best slabs by
    a stable sort."""
    d32 = d.astype(np.float32)
    hinge2 = np.square(np.maximum(viol, 0.0), dtype=np.float32) * np.float32(HINGE_WEIGHT)
    shape = grid.shape or (1,)
    j = int(np.argmax(shape))
    before, slabs, after = int(np.prod(shape[:j])), shape[j], int(np.prod(shape[j + 1:]))
    kk = min(seeds, slabs)
    ls, ss_, qs = [], [], []
    for i, s in enumerate(ss):
        if s == 0:
            continue
        li = np.flatnonzero(poss[:, i] & ~bracketed[:, i])
        if li.size == 0:
            continue
        res = np.square(d32[li] - np.float32(s))
        res += hinge2[li]
        res = res.reshape(li.size, before, slabs, after).transpose(0, 2, 1, 3).reshape(li.size, slabs, -1)
        inside = np.argmin(res, axis=2)
        value = np.take_along_axis(res, inside[:, :, None], axis=2)[:, :, 0]
        pick = np.argsort(value, axis=1, kind="stable")[:, :kk]
        w = np.take_along_axis(inside, pick, axis=1)
        best = (w // after) * (slabs * after) + pick * after + w % after
        good = np.take_along_axis(value, pick, axis=1) <= np.float32(limit) ** 2
        good[:, 0] = True  # the best start is always tried
        good = good.reshape(-1)
        ls.append(np.repeat(li, kk)[good])
        ss_.append(np.full(li.size * kk, i)[good])
        qs.append(grid.q[best.reshape(-1)[good]])
    if not ls:
        return np.zeros(0, dtype=np.int64), np.zeros(0, dtype=np.int64), np.zeros((0, grid.q.shape[1]))
    return np.concatenate(ls), np.concatenate(ss_), np.concatenate(qs)

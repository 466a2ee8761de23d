"""The tip distances and posture violations of the converged tip screen, the spans its nodes
cover, and the tiled upper bound, over numpy arrays: the definitions the compiled
``handpinch.measure._tip_kernel.gaps``, ``span_counts`` and ``tiled_blocks`` (through
``_tip_screen.possible_tiled``) must match bit for bit."""

from __future__ import annotations

import numpy as np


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

"""The tip distances and posture violations of the converged tip screen, and the spans its nodes
cover, over numpy arrays: the definitions the compiled ``handpinch.measure._tip_kernel.gaps`` and
``span_counts`` must match bit for bit."""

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


def span_counts(ss, d, reach, mask, row, n, counts=False):
    """``_tip_screen.span_counts``: ``covered`` of the spans ``Spans.cover`` gives."""
    return covered(*ss.cover(d, reach), mask, row, n, ss.size, counts)

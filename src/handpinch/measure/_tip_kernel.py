"""The converged tip screen compiled: tip distances and posture violations in one pass per pair
(``_tip_screen.gaps``), and the spans each screened node covers, counted per sample
(``_tip_screen.span_counts``).

The converged tip search screens hundreds of millions of (sample, node) pairs; numpy took a dozen
passes over arrays of pairs for each block. The arithmetic is the numpy code's in its order
(``tests/reference/tip_screen.py``), so both give the same values to the last bit.
"""

from __future__ import annotations

import math

import numpy as np

from ._jit import jit, maximum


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


@jit
def span_counts(d, reach, mask, row, values, start, step, slack, out):
    """``out[row[e], k]`` += how many entries ``(e, x)`` with ``mask`` have span ``k`` within
    ``reach[e]`` (plus the spans' ``slack``) of their distance ``d[e, x]``, or a superset:
    ``Spans.cover``'s indices ``[first, last)`` counted per row (``out`` is (rows, S), zeroed).

    Evenly spaced spans (``step`` > 0) are located by arithmetic, others by a search.
    """
    n_spans = values.size
    diff = np.zeros((out.shape[0], n_spans + 1), dtype=np.int64)
    inv = 1.0 / step if step != 0 else 0.0
    for e in range(d.shape[0]):
        rr = row[e]
        r = reach[e] + slack
        lo_base, hi_base = start - (-r), start - r
        for x in range(d.shape[1]):
            if not mask[e, x]:
                continue
            if step == 0:
                first = np.searchsorted(values, d[e, x] - r, side="left")
                last = np.searchsorted(values, d[e, x] + r, side="right")
            else:
                first = int(min(max(np.ceil((d[e, x] - lo_base) * inv), 0.0), n_spans))
                last = int(min(max(np.floor((d[e, x] - hi_base) * inv) + 1.0, 0.0), n_spans))
            diff[rr, first] += 1
            diff[rr, last] -= 1
    for rr in range(out.shape[0]):
        run = 0
        for k in range(n_spans):
            run += diff[rr, k]
            out[rr, k] += run

"""``_tip_screen.gaps`` compiled: tip distances and posture violations in one pass per pair.

The converged tip search screens hundreds of millions of (sample, node) pairs; numpy took a dozen
passes over arrays of pairs for each block. The arithmetic is the numpy code's in its order
(``tests/reference/tip_gaps.py``), so both give the same values to the last bit.
"""

from __future__ import annotations

import math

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

"""The tip distances and posture violations of the converged tip screen over numpy arrays: the
definition the compiled ``handpinch.measure._tip_kernel.gaps`` must match bit for bit."""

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

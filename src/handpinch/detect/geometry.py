"""Elementary geometry shared by every detector and by its brute-force twin.

The detectors compare floating-point quantities against tolerances as small as 1e-5, so a fast
detector and the paper's plain loops only give the same masks bit for bit if they evaluate the
same expressions in the same order. These functions fix that order; both sides call them.
"""

from __future__ import annotations

import numpy as np

#: Overlap rules of alignment: ``open`` (L > 0, Algorithm 1) or ``closed`` (L >= 0, Sec. 4.1 text).
OVERLAPS = ("open", "closed")


def dot3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Dot product over the last axis (length 3), evaluated as ``a0*b0 + a1*b1 + a2*b2``.

    Parameters
    ----------
    a, b : ndarray, shape (..., 3)
        Broadcastable arrays of 3-vectors.

    Returns
    -------
    ndarray, shape (...)
        The dot products, summed left to right (not by BLAS, whose order varies).
    """
    return a[..., 0] * b[..., 0] + a[..., 1] * b[..., 1] + a[..., 2] * b[..., 2]


def norm3(a: np.ndarray) -> np.ndarray:
    """Euclidean norm over the last axis, ``sqrt(a0*a0 + a1*a1 + a2*a2)``."""
    return np.sqrt(dot3(a, a))


def unit_directions(start: np.ndarray, end: np.ndarray) -> np.ndarray:
    """Unit vectors from ``start`` to ``end`` (the paper's distal direction ``v``).

    Parameters
    ----------
    start, end : ndarray, shape (N, 3)
        Distal-joint and fingertip positions.

    Returns
    -------
    ndarray, shape (N, 3)
        ``(end - start) / |end - start|``. A zero-length segment gives NaN, which fails every
        comparison and so is never detected.
    """
    d = end - start
    with np.errstate(invalid="ignore", divide="ignore"):
        return d / norm3(d)[..., None]


def sample_parameters(n: int) -> np.ndarray:
    """The ``n`` segment parameters ``s = 0, 1/(n-1), ..., 1`` of Algorithm 2 (endpoints included)."""
    if n < 2:
        raise ValueError(f"a segment needs at least 2 sample points, got {n}")
    return np.linspace(0.0, 1.0, n)


def spans(maximum: float, step: float) -> np.ndarray:
    """Pinch spans ``0, step, 2 step, ..., maximum`` (Algorithms 2 and 3), as ``k * step``."""
    if step <= 0 or maximum < 0:
        raise ValueError(f"spans need step > 0 and maximum >= 0, got step={step}, maximum={maximum}")
    count = int(np.floor(maximum / step + 1e-9)) + 1
    return np.arange(count) * float(step)

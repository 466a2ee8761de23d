"""Algorithm 2 (lateral pinch) as the paper writes it: one thumb configuration at a time.

Only the loops over index configurations, phalanx segments and sample points are vectorised;
every comparison is the contract's expression, via ``handpinch.detect.geometry``, so the fast
detector must agree with this mask for mask, bit for bit.
"""

from __future__ import annotations

import numpy as np

from handpinch import paper
from handpinch.detect.geometry import norm3, sample_parameters
from handpinch.detect.geometry import spans as make_spans
from handpinch.detect.lateral import LateralResult


def detect_lateral_reference(
    thumb_distal: np.ndarray,
    thumb_tip: np.ndarray,
    index_points: np.ndarray,
    spans: np.ndarray | None = None,
    eps: float = paper.LATERAL.eps_hl,
    samples: int = paper.LATERAL_SAMPLES,
) -> LateralResult:
    """The masks ``thumb (S, K, N)`` and ``index (S, K, M)`` of Algorithm 2."""
    d_span = make_spans(paper.LATERAL.span_max_hl, paper.LATERAL.span_step_hl) if spans is None else np.asarray(spans, dtype=float)
    s = sample_parameters(samples)
    a = index_points[:, :-1]  # (M, K, 3) segment starts
    b = index_points[:, 1:]
    p_lai = a[:, :, None, :] + s[None, None, :, None] * (b - a)[:, :, None, :]  # (M, K, s_i, 3)
    x_lo = np.minimum(a[..., 0], b[..., 0])  # (M, K)
    x_hi = np.maximum(a[..., 0], b[..., 0])
    n, (m, k) = thumb_tip.shape[0], x_lo.shape
    thumb = np.zeros((d_span.size, k, n), dtype=bool)
    index = np.zeros((d_span.size, k, m), dtype=bool)
    for t in range(n):
        p_jt, p_et = thumb_distal[t], thumb_tip[t]
        p_lat = p_jt + s[:, None] * (p_et - p_jt)  # (s_t, 3)
        for j in range(s.size):
            q = p_lat[j]
            dist = norm3(q - p_lai)  # (M, K, s_i)
            posture = (q[1] >= p_lai[..., 1]) & ((x_lo <= q[0]) & (q[0] <= x_hi))[..., None]
            for si, d in enumerate(d_span):
                hit = (np.abs(dist - d) < eps) & posture  # (M, K, s_i)
                per_seg = hit.any(axis=2)  # (M, K)
                thumb[si, :, t] |= per_seg.any(axis=0)
                index[si] |= per_seg.T
    return LateralResult(spans=d_span, thumb=thumb, index=index)

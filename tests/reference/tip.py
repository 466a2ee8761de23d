"""Algorithm 3 (tip pinch) as the paper writes it: one thumb configuration at a time.

Only the loop over the finger configurations and the spans is vectorised; every comparison
is the contract's expression, via ``handpinch.detect.geometry``, so the fast detector must
agree with this mask for mask, bit for bit.
"""

from __future__ import annotations

import numpy as np

from handpinch import paper
from handpinch.detect.geometry import dot3, norm3, unit_directions
from handpinch.detect.geometry import spans as make_spans
from handpinch.detect.tip import TipResult


def detect_tip_reference(
    thumb_distal: np.ndarray,
    thumb_tip: np.ndarray,
    fingers: dict[str, tuple[np.ndarray, np.ndarray]],
    spans: np.ndarray | None = None,
    eps: float = paper.TIP.eps_hl,
) -> TipResult:
    """Per finger, the per-span masks ``thumb (S, N)`` and ``finger (S, M)`` of Algorithm 3."""
    d_span = make_spans(paper.TIP.span_max_hl, paper.TIP.span_step_hl) if spans is None else np.asarray(spans, dtype=float)
    v_t = unit_directions(thumb_distal, thumb_tip)
    thumbs, fingers_out = {}, {}
    for name, (f_distal, f_tip) in fingers.items():
        v_f = unit_directions(f_distal, f_tip)
        thumb = np.zeros((d_span.size, thumb_tip.shape[0]), dtype=bool)
        finger = np.zeros((d_span.size, f_tip.shape[0]), dtype=bool)
        for t in range(thumb_tip.shape[0]):
            p_et = thumb_tip[t]
            d_f = norm3(p_et - f_tip)
            posture = (
                (1.0 - np.abs(dot3(v_t[t], v_f)) > 0)
                & (p_et[1] >= f_tip[:, 1])
                & (f_tip[:, 2] >= p_et[2])
            )
            for s, d in enumerate(d_span):
                hit = posture & (np.abs(d_f - d) < eps)
                thumb[s, t] = hit.any()
                finger[s] |= hit
        thumbs[name], fingers_out[name] = thumb, finger
    return TipResult(spans=d_span, thumb=thumbs, finger=fingers_out)

"""Algorithm 1 (distal phalanx alignment) as the paper writes it: one reference configuration at a time.

Only the innermost loop, over one partner's configurations, is vectorised; every quantity is the
paper's expression, via ``handpinch.detect.geometry``, so the fast detector must agree with this
mask for mask, bit for bit.
"""

from __future__ import annotations

import numpy as np

from handpinch import paper
from handpinch.detect.alignment import AlignmentResult
from handpinch.detect.geometry import dot3, unit_directions


def detect_alignment_reference(
    ref_distal: np.ndarray,
    ref_tip: np.ndarray,
    partners: dict[str, tuple[np.ndarray, np.ndarray]],
    *,
    eps: float = paper.ALIGNMENT_EPS,
    overlap: str = paper.ALIGNMENT_OVERLAP,
    reference: str = "thumb",
) -> AlignmentResult:
    """Every (reference, partner) pair tested as in Algorithm 1."""
    p_jt_all = np.asarray(ref_distal, dtype=np.float64)
    p_et_all = np.asarray(ref_tip, dtype=np.float64)
    v_t_all = unit_directions(p_jt_all, p_et_all)
    ref_masks, part_masks = {}, {}
    for name, (p_jf, p_ef) in partners.items():
        p_jf = np.asarray(p_jf, dtype=np.float64)
        p_ef = np.asarray(p_ef, dtype=np.float64)
        v_f = unit_directions(p_jf, p_ef)
        w_t = np.zeros(p_jt_all.shape[0], dtype=bool)
        w_f = np.zeros(p_jf.shape[0], dtype=bool)
        for t in range(p_jt_all.shape[0]):
            v_t, p_jt, p_et = v_t_all[t], p_jt_all[t], p_et_all[t]
            parallel = np.abs(1.0 - dot3(v_t, v_f)) < eps
            alpha1, alpha2 = dot3(v_t, p_jt), dot3(v_t, p_et)
            beta1, beta2 = dot3(v_t, p_jf), dot3(v_t, p_ef)
            l_ovr = np.minimum(np.maximum(alpha1, alpha2), np.maximum(beta1, beta2)) - np.maximum(
                np.minimum(alpha1, alpha2), np.minimum(beta1, beta2)
            )
            hit = parallel & ((l_ovr > 0) if overlap == "open" else (l_ovr >= 0))
            w_t[t] = hit.any()
            w_f |= hit
        ref_masks[name], part_masks[name] = w_t, w_f
    return AlignmentResult(reference, float(eps), overlap, ref_masks, part_masks)


def aligned_pairs_reference(ref_distal, ref_tip, partner_distal, partner_tip, *, eps, overlap="open", limit=10):
    """The first ``limit`` aligned pairs in (reference, partner) index order, as (K, 2) int64."""
    v_t_all = unit_directions(ref_distal, ref_tip)
    v_f = unit_directions(partner_distal, partner_tip)
    out = []
    for t in range(v_t_all.shape[0]):
        v_t = v_t_all[t]
        alpha1, alpha2 = dot3(v_t, ref_distal[t]), dot3(v_t, ref_tip[t])
        beta1, beta2 = dot3(v_t, partner_distal), dot3(v_t, partner_tip)
        l_ovr = np.minimum(np.maximum(alpha1, alpha2), np.maximum(beta1, beta2)) - np.maximum(
            np.minimum(alpha1, alpha2), np.minimum(beta1, beta2)
        )
        hit = (np.abs(1.0 - dot3(v_t, v_f)) < eps) & ((l_ovr > 0) if overlap == "open" else (l_ovr >= 0))
        out.extend((t, int(f)) for f in np.flatnonzero(hit))
        if len(out) >= limit:
            break
    return np.array(out[:limit], dtype=np.int64).reshape(-1, 2)

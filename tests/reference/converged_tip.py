"""The converged tip pinch by brute force: a dense partner grid, one sample and one span at a time.

For each sample and span, every edge of a dense partner grid (two nodes adjacent along one joint
axis) is examined with direct formulas. An edge *proves with margin* when ``|p_et - p_ef| - s``
changes sign across it and both of its ends meet the y/z conditions by more than ``margin_j``
and the non-parallel condition by more than ``turn_j``, where ``margin_j = L_j h_j`` and
``turn_j = 2 D_j h_j`` bound how far the partner's tip and distal direction move along an edge
of joint ``j`` (``L = point_lipschitz``, ``D = direction_lipschitz``, ``h_j`` its spacing). Then
every point of the edge meets the posture, and the intermediate value theorem gives a point of
the edge at exactly span ``s``: a true tip pinch, found without any solver. So the fast search
must prove every sample proven here, and must call each of them possible.
"""

from __future__ import annotations

import numpy as np

from handpinch.detect.geometry import dot3, norm3, unit_directions
from handpinch.grid import JointGrid
from handpinch.measure.chain import ChainModel
from handpinch.measure.samples import grid_samples


def dense_tip_reference(sample_q: np.ndarray, sample: ChainModel, partner: ChainModel,
                        grid: JointGrid, spans: np.ndarray, *, sample_is_thumb: bool) -> np.ndarray:
    """(S, N) bool: the samples that a dense grid edge proves with margin at each span (> 0)."""
    nodes = grid_samples(grid).angles
    shape = grid.shape
    pos_b = partner.positions(nodes, (partner.distal, partner.tip))
    tip_b = pos_b[partner.tip]
    v_b = unit_directions(pos_b[partner.distal], tip_b)
    pos_a = sample.positions(sample_q, (sample.distal, sample.tip))
    tip_a = pos_a[sample.tip]
    v_a = unit_directions(pos_a[sample.distal], tip_a)
    h = np.array([np.diff(v).max(initial=0.0) for v in grid.values])
    margin = partner.point_lipschitz(partner.tip) * h
    turn = 2 * partner.direction_lipschitz() * h
    out = np.zeros((len(spans), sample_q.shape[0]), dtype=bool)
    for n in range(sample_q.shape[0]):
        p_et, p_ef = (tip_a[n], tip_b) if sample_is_thumb else (tip_b, tip_a[n])
        y_gap = (p_et[..., 1] - p_ef[..., 1]).reshape(shape)  # >= 0 wanted
        z_gap = (p_ef[..., 2] - p_et[..., 2]).reshape(shape)  # >= 0 wanted
        par_gap = (1.0 - np.abs(dot3(v_a[n], v_b))).reshape(shape)  # > 0 wanted
        dist = norm3(tip_a[n] - tip_b).reshape(shape)
        for i, s in enumerate(spans):
            if s <= 0:
                continue
            for j in range(len(shape)):
                if shape[j] < 2:
                    continue
                good = (y_gap > margin[j]) & (z_gap > margin[j]) & (par_gap > turn[j])
                lo = [slice(None)] * len(shape)
                hi = list(lo)
                lo[j], hi[j] = slice(0, -1), slice(1, None)
                lo_t, hi_t = tuple(lo), tuple(hi)
                change = (dist[lo_t] - s) * (dist[hi_t] - s) <= 0
                if np.any(change & good[lo_t] & good[hi_t]):
                    out[i, n] = True
                    break
    return out

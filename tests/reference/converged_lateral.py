"""The converged lateral pinch by brute force: a fine partner grid and fine segment parameters.

Plain loops over samples, phalanges and the ``(s1, s2)`` lattice, with the partner's fine grid as
one vector; no screen, no polygon, no least squares. Two answers per sample, phalanx and span:

* ``found``: an edge of the lattice (adjacent along ``s1`` or ``s2``) at one partner node whose
  two ends meet the y and x conditions and across which ``|p_lat - p_lai| - d`` changes sign.
  Along such an edge x and y hold throughout (x depends on ``s1`` alone through an interval, y is
  linear), so a solution exists: the fast search must not exclude it.
* ``found_margin``: at one partner node, lattice points meeting y and x with ``margin`` to spare
  reach distances ``<= d - margin`` and ``>= d + margin``. The conditions with margin cut a convex
  polygon out of ``(s1, s2)``, so a solution with that much slack exists: the fast search should
  prove it (it searches the same continuous box from coarser seeds).
"""

from __future__ import annotations

import numpy as np

from handpinch.measure.chain import ChainModel


def converged_lateral_reference(sample_q: np.ndarray, sample: ChainModel, partner: ChainModel,
                                partner_q: np.ndarray, spans: np.ndarray, *, sample_is_thumb: bool,
                                steps: int = 11, margin: float = 0.02
                                ) -> tuple[np.ndarray, np.ndarray]:
    """``found`` and ``found_margin``, each (S, K, N) bool, against the partner configurations
    ``partner_q`` (M, kB) and ``steps`` values of ``s1`` and of ``s2`` from 0 to 1."""
    thumb, index = (sample, partner) if sample_is_thumb else (partner, sample)
    s = np.linspace(0.0, 1.0, steps)
    k_count = len(index.points) - 1
    n = sample_q.shape[0]
    found = np.zeros((spans.size, k_count, n), dtype=bool)
    found_margin = np.zeros_like(found)
    partner_pos = partner.positions(partner_q, (thumb.distal, thumb.tip) if not sample_is_thumb
                                    else index.points)
    for row in range(n):
        one = sample.positions(sample_q[row:row + 1], (thumb.distal, thumb.tip) if sample_is_thumb
                               else index.points)
        t_pos = one if sample_is_thumb else partner_pos
        i_pos = partner_pos if sample_is_thumb else one
        p_jt, p_et = t_pos[thumb.distal], t_pos[thumb.tip]  # (1 or M, 3)
        for k in range(k_count):
            a, b = i_pos[index.points[k]], i_pos[index.points[k + 1]]
            x_lo, x_hi = np.minimum(a[:, 0], b[:, 0]), np.maximum(a[:, 0], b[:, 0])
            dist = np.zeros((steps, steps, partner_q.shape[0]))
            y_gap = np.zeros_like(dist)
            x_gap = np.zeros((steps, partner_q.shape[0]))
            for i1 in range(steps):
                p_lat = p_jt + s[i1] * (p_et - p_jt)
                x_gap[i1] = np.minimum(p_lat[:, 0] - x_lo, x_hi - p_lat[:, 0])
                for i2 in range(steps):
                    p_lai = a + s[i2] * (b - a)
                    dist[i1, i2] = np.linalg.norm(p_lat - p_lai, axis=1)
                    y_gap[i1, i2] = p_lat[:, 1] - p_lai[:, 1]
            ok = (y_gap >= 0) & (x_gap[:, None, :] >= 0)
            roomy = (y_gap >= margin) & (x_gap[:, None, :] >= margin)
            for si, d in enumerate(spans):
                side = dist - d
                along_s2 = ok[:, :-1] & ok[:, 1:] & (side[:, :-1] * side[:, 1:] <= 0)
                along_s1 = ok[:-1] & ok[1:] & (side[:-1] * side[1:] <= 0)
                found[si, k, row] = bool(along_s2.any() or along_s1.any())
                near = (roomy & (side <= -margin)).any(axis=(0, 1))
                far = (roomy & (side >= margin)).any(axis=(0, 1))
                found_margin[si, k, row] = bool((near & far).any())
    return found, found_margin

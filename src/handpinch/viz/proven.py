"""Proven pairs of the converged measure: each detection with the configuration that proves it.

A converged result stores, per detected sample, the partner configuration its search found
(``DigitResult.partner_q``, NaN where none was). That pair is the proof of the detection, so the
viewer shows it as stored and runs no search of its own. Both directions are proofs: the
reference digit's samples with the partner configurations found for them, and each partner's
samples with the reference configurations found for them.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..results import DigitResult, PinchResult


@dataclass(frozen=True)
class ProvenPairs:
    """The proven pairs of one partner (and span), both digits' joint values per pair.

    Attributes
    ----------
    ref_q, part_q : (M, k_ref), (M, k_part) joint values of the reference and the partner.
    ref_index, part_index : (M,) int, the sample whose detection the pair proves, on the side
        that was sampled; -1 on the side whose configuration the search found.
    """

    ref_q: np.ndarray
    part_q: np.ndarray
    ref_index: np.ndarray
    part_index: np.ndarray

    @property
    def size(self) -> int:
        """Number of pairs."""
        return int(self.ref_index.shape[0])


def _solved(dr: DigitResult, other: str, span: int | None, mask: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows of ``mask`` with a stored configuration of ``other``, and those configurations."""
    q = dr.partner_q.get(other)
    if q is None:
        return np.zeros(0, dtype=np.int64), np.zeros((0, 0))
    q = np.asarray(q, dtype=float)
    if q.ndim == 3:  # per span (tip and lateral pinch)
        if span is None:
            return np.zeros(0, dtype=np.int64), np.zeros((0, q.shape[-1]))
        q = q[span]
    rows = np.flatnonzero(np.asarray(mask, dtype=bool) & np.isfinite(q).all(axis=-1))
    return rows, q[rows]


def proven_pairs(result: PinchResult, reference: str, partner: str, span: int | None,
                 ref_mask: np.ndarray, part_mask: np.ndarray) -> ProvenPairs:
    """The stored proofs of the detections in ``ref_mask`` and ``part_mask``.

    Parameters
    ----------
    result : a converged result (``result.measure == "converged"``).
    reference, partner : the two digits; span : span index (tip, lateral), else None.
    ref_mask, part_mask : (N,) detections of each digit to prove (with that partner and span).

    Returns
    -------
    The reference's detected samples with the partner found for each, then the partner's with
    the reference found for each; samples without a stored configuration are left out.
    """
    ref, part = result.digits[reference], result.digits[partner]
    i, found_part = _solved(ref, partner, span, ref_mask)
    j, found_ref = _solved(part, reference, span, part_mask)
    k_ref, k_part = len(ref.grid.joints), len(part.grid.joints)
    none_i, none_j = np.full(j.size, -1), np.full(i.size, -1)
    return ProvenPairs(
        ref_q=np.concatenate([np.asarray(ref.angles(i), dtype=float).reshape(i.size, k_ref),
                              found_ref.reshape(j.size, k_ref)]),
        part_q=np.concatenate([found_part.reshape(i.size, k_part),
                               np.asarray(part.angles(j), dtype=float).reshape(j.size, k_part)]),
        ref_index=np.concatenate([i, none_i]).astype(np.int64),
        part_index=np.concatenate([none_j, j]).astype(np.int64),
    )


def nearest_segment(tip: np.ndarray, points: np.ndarray, span: float) -> int:
    """The phalanx (segment ``k`` between ``points[k]`` and ``points[k + 1]``) whose distance
    from ``tip`` is closest to ``span``: the one a lateral pair touches at that span."""
    a, b = points[:-1], points[1:]
    ab = b - a
    u = np.clip(np.einsum("kj,kj->k", tip - a, ab) / np.maximum(np.einsum("kj,kj->k", ab, ab), 1e-30), 0.0, 1.0)
    dist = np.linalg.norm(a + u[:, None] * ab - tip, axis=1)
    return int(np.argmin(np.abs(dist - span)))

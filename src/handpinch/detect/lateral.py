"""Lateral pinch (Algorithm 2): the thumb's distal segment a span away from an index phalanx.

Sample points ``p_lat = p_jt + s (p_et - p_jt)`` on the thumb's distal segment and
``p_lai = a_k + s (b_k - a_k)`` on index segment ``k`` (knuckle -> PIP -> (DIP) -> tip) form a
hit at span ``d`` when

* ``| |p_lat - p_lai| - d | < eps``;
* ``p_lat[1] >= p_lai[1]`` (the thumb point is on the thumb side in y);
* ``min(a_k[0], b_k[0]) <= p_lat[0] <= max(a_k[0], b_k[0])`` (the thumb point lies within the
  segment's x range).

A thumb (index) configuration is detected at ``(d, k)`` when any of its points has a hit.

Four facts keep this fast while the masks stay those of the plain loops
(``tests/reference/lateral.py``), bit for bit:

* a phalanx depends only on the joints before it, so the index grid has few distinct proximal
  segments (66 and 594 of 5,346 at Res 1); identical segments, and identical thumb points, are
  evaluated once;
* thumb points are sorted by x and go by slabs, so the x-range condition leaves about a fifth
  of the segments as a slab's candidates, whose points are gathered once, sorted by y;
* within a slab the thumb points go by y, so a block's candidates are the prefix not above its
  highest point (``p_lat[1] >= p_lai[1]``): half of them on LEAP's distal phalanx;
* a single-precision matrix product and a table of squared distances screen every remaining
  pair for a distance near a span (see ``handpinch.detect._screen._SpanScreen``); the exact
  test, in double precision with the reference's expressions, runs on the few survivors only.

Every pruning step keeps a superset of the pairs that pass the exact test, ties included.
A spatial index does not help further: at Res 1 the sample points lie a millimetre or more
apart, against spans two centimetres apart, so cells small enough to separate the spans'
shells hold about one point each.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from handpinch import paper
from handpinch.detect._screen import _check_points, _check_spans, _max_norm, _SpanScreen
from handpinch.detect.geometry import norm3, sample_parameters
from handpinch.detect.geometry import spans as make_spans

__all__ = ["LateralResult", "detect_lateral", "lateral_pairs"]

_CHUNK = 4096  # thumb configurations per progress step
_SLAB = 2048  # thumb points sharing one gather of candidate index points
_ROWS = 32  # thumb points per screened block
_COLS = 8192  # candidate points per screened tile: 32 x 8192 pairs keep the work arrays in cache


@dataclass(frozen=True, eq=False)
class LateralResult:
    """Lateral-pinch masks per span and index segment.

    Attributes
    ----------
    spans : ndarray, shape (S,)
        The pinch spans, in the units of the positions (model units).
    thumb : ndarray, shape (S, K, N), bool
        Thumb configurations detected at each span against each index segment.
    index : ndarray, shape (S, K, M), bool
        Index configurations detected at each span on each of their K segments.
    """

    spans: np.ndarray
    thumb: NDArray[np.bool_]
    index: NDArray[np.bool_]

    @property
    def thumb_detected(self) -> NDArray[np.bool_]:
        """Thumb configurations detected at any span on any segment, shape (N,)."""
        return np.asarray(self.thumb.any(axis=(0, 1)))

    @property
    def index_detected(self) -> NDArray[np.bool_]:
        """Index configurations detected at any span on any segment, shape (M,)."""
        return np.asarray(self.index.any(axis=(0, 1)))

    @property
    def thumb_by_span(self) -> NDArray[np.bool_]:
        """Thumb configurations detected per span, any segment, shape (S, N)."""
        return np.asarray(self.thumb.any(axis=1))

    @property
    def index_by_span(self) -> NDArray[np.bool_]:
        """Index configurations detected per span, any segment, shape (S, M)."""
        return np.asarray(self.index.any(axis=1))


def _unique_rows(a: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Representatives and inverse of the rows of ``a`` that are identical bit for bit."""
    bits = np.ascontiguousarray(a).view(np.uint64)
    _, first, inverse = np.unique(bits, axis=0, return_index=True, return_inverse=True)
    return first, inverse.reshape(-1)


@dataclass(frozen=True)
class _Segments:
    """The distinct segments of one index phalanx, with their sample points."""

    points: np.ndarray  # (U, n_s, 3), the reference's expression for p_lai
    x_lo: np.ndarray  # (U,)
    x_hi: np.ndarray
    y_lo: np.ndarray  # lowest sample y, for a slab's cheap y test
    order: np.ndarray  # segments sorted by x_lo
    lo_sorted: np.ndarray  # x_lo[order]
    flat_y: np.ndarray  # (U * n_s,) sample y, NaN where a point is not finite
    lifted: np.ndarray  # (5, U * n_s), NaN where a point is not finite
    inverse: np.ndarray  # (M,) configuration -> distinct segment


def _segments(index_points: np.ndarray, k: int, s: np.ndarray, screen: _SpanScreen) -> _Segments:
    a_all, b_all = index_points[:, k], index_points[:, k + 1]
    first, inverse = _unique_rows(np.concatenate([a_all, b_all], axis=1))
    a, b = a_all[first], b_all[first]
    points = a[:, None, :] + s[None, :, None] * (b - a)[:, None, :]
    x_lo, x_hi = np.minimum(a[:, 0], b[:, 0]), np.maximum(a[:, 0], b[:, 0])
    order = np.argsort(x_lo, kind="stable")
    flat = points.reshape(-1, 3)
    finite = np.isfinite(flat).all(axis=1)
    lifted = screen.lift_q(np.where(finite[:, None], flat, 0.0))
    lifted[:, ~finite] = np.nan  # a NaN column is never a candidate
    return _Segments(points, x_lo, x_hi, np.nanmin(points[..., 1], axis=1, initial=np.inf),
                     order, x_lo[order], np.where(finite, flat[:, 1], np.nan), lifted, inverse)


def _slab_candidates(seg: _Segments, x0: float, x1: float, y1: float) -> tuple[np.ndarray, np.ndarray]:
    """Flat point ids ``u * n_s + j`` that may pair with thumb points in ``[x0, x1]`` of y at most
    ``y1``, sorted by their y, and those y.

    A superset of the exact conditions: the segment's x range meets the slab, and the point is not
    above the highest thumb point (``p_lat[1] >= p_lai[1]``). Points that are not finite are left
    out, since their distance fails every comparison.
    """
    n_s = seg.points.shape[1]
    head = seg.order[: np.searchsorted(seg.lo_sorted, x1, side="right")]
    cand = head[(seg.x_hi[head] >= x0) & (seg.y_lo[head] <= y1)]
    ids = (cand[:, None] * n_s + np.arange(n_s)).reshape(-1)
    y = seg.flat_y[ids]
    keep = y <= y1  # False for NaN
    ids, y = ids[keep], y[keep]
    order = np.argsort(y, kind="stable")
    return ids[order], y[order]


def _segment_hits(
    p: np.ndarray,
    lifted_p: np.ndarray,
    seg: _Segments,
    screen: _SpanScreen,
    spans: np.ndarray,
    eps: float,
) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Yield ``(point_ids, segment_ids, span_ids)`` of the hits; ``p`` is sorted by x.

    Thumb points go by slabs of ``_SLAB`` consecutive in x; a slab's candidate index points are
    gathered once, sorted by y. Within the slab the thumb points go by y, ``_ROWS`` at a time (more
    when the candidates are few), so
    a block's candidates are the prefix of those not above its highest point, screened in tiles
    of ``_COLS`` columns that stay in cache.
    """
    n_s = seg.points.shape[1]
    flat = seg.points.reshape(-1, 3)
    for start in range(0, p.shape[0], _SLAB):
        slab = np.arange(start, min(start + _SLAB, p.shape[0]))
        by_y = slab[np.argsort(p[slab, 1], kind="stable")]
        ids, cand_y = _slab_candidates(seg, p[slab[0], 0], p[slab[-1], 0], p[by_y[-1], 1])
        if ids.size == 0:
            continue
        lifted_q = seg.lifted[:, ids]
        # Few candidates: more thumb points per block, so each screen call has work enough.
        step = int(np.clip(_ROWS * _COLS // ids.size, _ROWS, _SLAB))
        for r0 in range(0, by_y.size, step):
            rows = by_y[r0 : r0 + step]
            width = int(np.searchsorted(cand_y, p[rows[-1], 1], side="right"))
            lp = lifted_p[rows]
            for c0 in range(0, width, _COLS):
                pi, qi = screen.pairs(lp, lifted_q[:, c0 : min(c0 + _COLS, width)])
                if pi.size == 0:
                    continue
                pid, fid = rows[pi], ids[c0 + qi]
                u = fid // n_s
                p_lat, p_lai = p[pid], flat[fid]
                # The contract's test, with the reference's expressions.
                dist = norm3(p_lat - p_lai)
                posture = (p_lat[:, 1] >= p_lai[:, 1]) & (
                    (seg.x_lo[u] <= p_lat[:, 0]) & (p_lat[:, 0] <= seg.x_hi[u])
                )
                hit, si = np.nonzero((np.abs(dist[:, None] - spans) < eps) & posture[:, None])
                if hit.size:
                    yield pid[hit], u[hit], si


def _prepare(thumb_distal, thumb_tip, index_points, spans, eps, samples):
    thumb_distal = _check_points("thumb distal", thumb_distal)
    thumb_tip = _check_points("thumb tip", thumb_tip)
    if thumb_distal.shape != thumb_tip.shape:
        raise ValueError(f"thumb distal {thumb_distal.shape} and tip {thumb_tip.shape} differ")
    index_points = np.asarray(index_points, dtype=float)
    if index_points.ndim != 3 or index_points.shape[1] < 2 or index_points.shape[2] != 3:
        raise ValueError(
            f"index points must have shape (M, P, 3) with P >= 2 phalanx points, got "
            f"{index_points.shape}"
        )
    values = _check_spans(spans, make_spans(paper.LATERAL.span_max_hl, paper.LATERAL.span_step_hl), eps)
    s = sample_parameters(samples)
    thumb_pts = thumb_distal[:, None, :] + s[None, :, None] * (thumb_tip - thumb_distal)[:, None, :]
    radius = _max_norm(thumb_pts.reshape(-1, 3)) + _max_norm(index_points.reshape(-1, 3))
    screen = _SpanScreen(values, eps, radius)
    segments = [_segments(index_points, k, s, screen) for k in range(index_points.shape[1] - 1)]
    return thumb_pts, segments, screen, values


def _chunk_points(thumb_pts: np.ndarray, start: int, stop: int, screen: _SpanScreen):
    """Distinct finite thumb points of configurations ``start:stop``, sorted by x."""
    pts = thumb_pts[start:stop].reshape(-1, 3)
    first, inverse = _unique_rows(pts)
    unique = pts[first]
    keep = np.flatnonzero(np.isfinite(unique).all(axis=1))
    keep = keep[np.argsort(unique[keep, 0], kind="stable")]
    return unique[keep], screen.lift_p(unique[keep]), keep, inverse, first.size


def detect_lateral(
    thumb_distal: np.ndarray,
    thumb_tip: np.ndarray,
    index_points: np.ndarray,
    spans: np.ndarray | None = None,
    eps: float = paper.LATERAL.eps_hl,
    samples: int = paper.LATERAL_SAMPLES,
    progress: Callable[[int], None] | None = None,
) -> LateralResult:
    """Detect lateral pinches between the thumb's distal segment and the index phalanges.

    Parameters
    ----------
    thumb_distal, thumb_tip : ndarray, shape (N, 3)
        Thumb distal-joint and tip positions per configuration, hand frame, model units.
    index_points : ndarray, shape (M, P, 3)
        Index knuckle, PIP, (DIP,) tip per configuration: ``K = P - 1`` segments.
    spans : ndarray, shape (S,), optional
        Pinch spans; default the paper's (``paper.LATERAL``: 0, 0.1, ..., 1.0).
    eps : float
        Tolerance on ``| |p_lat - p_lai| - span |``.
    samples : int
        Sample points per segment, endpoints included (``sample_parameters(samples)``).
    progress : callable, optional
        Called with the number of thumb configurations processed so far.

    Returns
    -------
    LateralResult
        Masks by span and index segment of the thumb and index configurations detected.
    """
    thumb_pts, segments, screen, values = _prepare(
        thumb_distal, thumb_tip, index_points, spans, eps, samples
    )
    n, n_s = thumb_pts.shape[:2]
    k_count = len(segments)
    thumb = np.zeros((values.size, k_count, n), dtype=bool)
    index_u = [np.zeros((values.size, g.points.shape[0]), dtype=bool) for g in segments]
    for start in range(0, n, _CHUNK):
        stop = min(start + _CHUNK, n)
        p, lifted_p, keep, inverse, n_unique = _chunk_points(thumb_pts, start, stop, screen)
        for k, seg in enumerate(segments):
            hit_p = np.zeros((values.size, n_unique), dtype=bool)
            for pid, u, si in _segment_hits(p, lifted_p, seg, screen, values, eps):
                hit_p[si, keep[pid]] = True
                index_u[k][si, u] = True
            thumb[:, k, start:stop] = hit_p[:, inverse].reshape(values.size, -1, n_s).any(axis=2)
        if progress is not None:
            progress(stop)
    index = np.stack([m[:, g.inverse] for m, g in zip(index_u, segments, strict=True)], axis=1)
    return LateralResult(spans=values, thumb=thumb, index=index.reshape(values.size, k_count, -1))


def lateral_pairs(
    thumb_distal: np.ndarray,
    thumb_tip: np.ndarray,
    index_points: np.ndarray,
    span: float,
    segment: int,
    eps: float = paper.LATERAL.eps_hl,
    samples: int = paper.LATERAL_SAMPLES,
    limit: int = 5,
) -> np.ndarray:
    """A few lateral-pinch pairs on one index segment at one span, to show a posture.

    Returns
    -------
    ndarray, shape (K, 2), int
        Rows ``(thumb_index, index_index)``, ``K <= limit``, in the order found.
    """
    if limit < 1:
        raise ValueError(f"limit must be at least 1, got {limit}")
    thumb_pts, segments, screen, values = _prepare(
        thumb_distal, thumb_tip, index_points, np.array([span], dtype=float), eps, samples
    )
    if not 0 <= segment < len(segments):
        raise ValueError(f"segment must be in 0..{len(segments) - 1}, got {segment}")
    seg = segments[segment]
    n, n_s = thumb_pts.shape[:2]
    found: list[np.ndarray] = []
    for start in range(0, n, _CHUNK):
        stop = min(start + _CHUNK, n)
        p, lifted_p, keep, inverse, _ = _chunk_points(thumb_pts, start, stop, screen)
        owner = np.repeat(np.arange(start, stop), n_s)  # chunk point -> thumb configuration
        for pid, u, _ in _segment_hits(p, lifted_p, seg, screen, values, eps):
            for point, segment_id in zip(keep[pid], u, strict=True):
                thumbs = owner[inverse == point]
                fingers = np.flatnonzero(seg.inverse == segment_id)
                found.append(np.stack(np.meshgrid(thumbs, fingers, indexing="ij"), -1).reshape(-1, 2))
                if sum(len(f) for f in found) >= limit:
                    return np.concatenate(found)[:limit]
    return np.concatenate(found)[:limit] if found else np.zeros((0, 2), dtype=np.intp)

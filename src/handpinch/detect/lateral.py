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
* a single-precision matrix product and a test of its squared distances screen every remaining
  pair for a distance near a span (see ``handpinch.detect._screen._SpanScreen``), in tiles of
  many thumb points by a few hundred candidates that stay in the core's cache; the exact test,
  in double precision with the reference's expressions, runs on the few survivors only, and
  against every span only for those near one (``_near_span``).

Every pruning step keeps a superset of the pairs that pass the exact test, ties included.
The index phalanges are indexed once (``LateralIndex``); the thumb's configurations then come in
blocks of any size and order (``handpinch.detect.blocks``), and ``detect_lateral`` is that index
run over the whole thumb, so the whole-array and the block paths are one code path.
A spatial index does not help further: at Res 1 the sample points lie a millimetre or more
apart, against spans two centimetres apart, so cells small enough to separate the spans'
shells hold about one point each.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass
from functools import partial

import numpy as np
from numpy.typing import NDArray

from handpinch import paper
from handpinch.detect._screen import (
    _check_pair,
    _check_spans,
    _max_norm,
    _near_span,
    _Screens,
    _SpanScreen,
)
from handpinch.detect.blocks import BlockHits, run_whole
from handpinch.detect.geometry import norm3, sample_parameters
from handpinch.detect.geometry import spans as make_spans

__all__ = ["LateralIndex", "LateralResult", "detect_lateral", "lateral_pairs"]

_CHUNK = 4096  # thumb configurations whose distinct points are screened together
_BLOCK = 4096  # thumb configurations per block of detect_lateral, and per progress step
_SLAB = 2048  # thumb points sharing one gather of candidate index points
# Thumb points per screened block, and candidate points per tile: 192 x 256 pairs keep the
# screen's work arrays in the core's cache, and the product on one BLAS thread. Many rows per
# tile make each product worth its call (a 32 x 8,192 tile took twice as long per pair); the
# block's columns are those not above its highest point, a few per cent more than each row's.
_ROWS = 192
_COLS = 256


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
    finite: np.ndarray  # (U * n_s,) whether a sample point is finite
    inverse: np.ndarray  # (M,) configuration -> distinct segment


def _segments(index_points: np.ndarray, k: int, s: np.ndarray) -> _Segments:
    a_all, b_all = index_points[:, k], index_points[:, k + 1]
    first, inverse = _unique_rows(np.concatenate([a_all, b_all], axis=1))
    a, b = a_all[first], b_all[first]
    points = a[:, None, :] + s[None, :, None] * (b - a)[:, None, :]
    x_lo, x_hi = np.minimum(a[:, 0], b[:, 0]), np.maximum(a[:, 0], b[:, 0])
    order = np.argsort(x_lo, kind="stable")
    flat = points.reshape(-1, 3)
    finite = np.isfinite(flat).all(axis=1)
    return _Segments(points, x_lo, x_hi, np.nanmin(points[..., 1], axis=1, initial=np.inf),
                     order, x_lo[order], np.where(finite, flat[:, 1], np.nan), finite, inverse)


def _lift(screen: _SpanScreen, seg: _Segments) -> np.ndarray:
    """The segment's sample points lifted for ``screen``, (5, U * n_s), NaN where not finite."""
    flat = seg.points.reshape(-1, 3)
    lifted = screen.lift_q(np.where(seg.finite[:, None], flat, 0.0))
    lifted[:, ~seg.finite] = np.nan  # a NaN column is never a candidate
    return lifted


def _lift_all(segments: list[_Segments], screen: _SpanScreen) -> list[np.ndarray]:
    """Every phalanx's sample points lifted for ``screen``."""
    return [_lift(screen, g) for g in segments]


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
    lifted: np.ndarray,
    screen: _SpanScreen,
    spans: np.ndarray,
    eps: float,
) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Yield ``(point_ids, segment_ids, span_ids)`` of the hits; ``p`` is sorted by x, ``lifted``
    is ``seg``'s points lifted for ``screen``.

    Thumb points go by slabs of ``_SLAB`` consecutive in x; a slab's candidate index points are
    gathered once, sorted by y. Within the slab the thumb points go by y, ``_ROWS`` at a time, so
    a block's candidates are the prefix of those not above its highest point, screened in tiles
    of ``_COLS`` columns that stay in cache (``_SpanScreen.prefix``).
    """
    n_s = seg.points.shape[1]
    flat = seg.points.reshape(-1, 3)
    values = np.unique(spans)
    for start in range(0, p.shape[0], _SLAB):
        slab = np.arange(start, min(start + _SLAB, p.shape[0]))
        by_y = slab[np.argsort(p[slab, 1], kind="stable")]
        ids, cand_y = _slab_candidates(seg, p[slab[0], 0], p[slab[-1], 0], p[by_y[-1], 1])
        if ids.size == 0:
            continue
        lifted_q = lifted[:, ids]
        for r0 in range(0, by_y.size, _ROWS):
            rows = by_y[r0 : r0 + _ROWS]
            width = int(np.searchsorted(cand_y, p[rows[-1], 1], side="right"))
            pi, qi = screen.prefix(lifted_p[rows], lifted_q, width, _COLS)
            if pi.size == 0:
                continue
            pid, fid = rows[pi], ids[qi]
            # The contract's test, with the reference's expressions, on the pairs near a span.
            dist = norm3(p[pid] - flat[fid])
            near = np.flatnonzero(_near_span(dist, values, eps))
            pid, fid, dist = pid[near], fid[near], dist[near]
            u = fid // n_s
            p_lat, p_lai = p[pid], flat[fid]
            posture = (p_lat[:, 1] >= p_lai[:, 1]) & (
                (seg.x_lo[u] <= p_lat[:, 0]) & (p_lat[:, 0] <= seg.x_hi[u])
            )
            hit, si = np.nonzero((np.abs(dist[:, None] - spans) < eps) & posture[:, None])
            if hit.size:
                yield pid[hit], u[hit], si


@dataclass(frozen=True)
class _Chunk:
    """The distinct finite thumb points of some configurations, sorted by x, lifted for the
    screen that bounds them."""

    points: np.ndarray  # (n, 3)
    lifted: np.ndarray  # (n, 5)
    keep: np.ndarray  # (n,) point -> distinct point
    inverse: np.ndarray  # (configurations * n_s,) sample point -> distinct point
    distinct: int
    screen: _SpanScreen
    segments: list[np.ndarray]  # per phalanx, its points lifted for ``screen``


def _check_index(index_points: np.ndarray) -> np.ndarray:
    index_points = np.asarray(index_points, dtype=float)
    if index_points.ndim != 3 or index_points.shape[1] < 2 or index_points.shape[2] != 3:
        raise ValueError(
            f"index points must have shape (M, P, 3) with P >= 2 phalanx points, got "
            f"{index_points.shape}"
        )
    return index_points


class LateralIndex:
    """The index phalanges of lateral pinch indexed once; blocks of thumb configurations tested
    against them.

    A block detector (``handpinch.detect.blocks.BlockDetector``): reference row ``s * K + k`` is
    span ``s`` on index segment ``k``; partner mask ``segment{k}`` is the (S, U_k) mask of that
    segment's distinct positions, mapped back to the index configurations by ``finish``.

    Parameters
    ----------
    index_points : ndarray, shape (M, P, 3)
        Index knuckle, PIP, (DIP,) tip per configuration: ``K = P - 1`` segments.
    spans : ndarray, shape (S,), optional
        Pinch spans; default the paper's (``paper.LATERAL``: 0, 0.1, ..., 1.0).
    eps : float
        Tolerance on ``| |p_lat - p_lai| - span |``.
    samples : int
        Sample points per segment, endpoints included (``sample_parameters(samples)``).
    reference_radius : float, optional
        A bound on the thumb sample points' norms, when known: the screen is built for it now.
        By default, and for thumb points reaching further, they are screened with a screen built
        for their own extent (``_Screens``): this changes the time they take, never what is found.
    """

    #: Fewest thumb configurations per streamed block (``handpinch.stream``): a block's set-up
    #: (its points gathered, sorted and lifted) is a small share of its screening from here on.
    min_block = 2048

    def __init__(self, index_points: np.ndarray, spans: np.ndarray | None = None,
                 eps: float = paper.LATERAL.eps_hl, samples: int = paper.LATERAL_SAMPLES,
                 reference_radius: float | None = None) -> None:
        index_points = _check_index(index_points)
        self.spans = _check_spans(spans, make_spans(paper.LATERAL.span_max_hl, paper.LATERAL.span_step_hl),
                                  eps)
        self.eps = float(eps)
        self._s = sample_parameters(samples)
        self._segments = segs = [_segments(index_points, k, self._s) for k in range(index_points.shape[1] - 1)]
        self.reference_rows = self.spans.size * len(segs)
        self.partner_shapes: dict[str, tuple[int, ...]] = {
            f"segment{k}": (self.spans.size, g.points.shape[0]) for k, g in enumerate(segs)}
        radius = _max_norm(index_points.reshape(-1, 3))
        if reference_radius is not None and not (np.isfinite(reference_radius) and reference_radius >= 0):
            raise ValueError(f"reference_radius must be a finite norm >= 0, got {reference_radius}")
        self._screens = _Screens(self.spans, self.eps, radius, reference_radius,
                                 partial(_lift_all, segs))  # not a lambda: the index pickles

    def _points(self, distal: np.ndarray, tip: np.ndarray) -> np.ndarray:
        """Thumb sample points ``p_lat`` per configuration, (n, n_s, 3), the reference's expression."""
        return distal[:, None, :] + self._s[None, :, None] * (tip - distal)[:, None, :]

    def _chunk(self, distal: np.ndarray, tip: np.ndarray) -> _Chunk:
        pts = self._points(distal, tip).reshape(-1, 3)
        first, inverse = _unique_rows(pts)
        unique = pts[first]
        keep = np.flatnonzero(np.isfinite(unique).all(axis=1))
        keep = keep[np.argsort(unique[keep, 0], kind="stable")]
        points = unique[keep]
        screen, lifted = self._screens.get(_max_norm(points))
        return _Chunk(points, screen.lift_p(points), keep, inverse, first.size, screen, lifted)

    def _hits(self, chunk: _Chunk, k: int) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """``(point_ids, segment_ids, span_ids)`` of the chunk's hits on segment ``k``."""
        return _segment_hits(chunk.points, chunk.lifted, self._segments[k], chunk.segments[k],
                             chunk.screen, self.spans, self.eps)

    def block(self, distal: np.ndarray, tip: np.ndarray) -> BlockHits:
        """Test thumb configurations given by their distal-joint and tip positions, (B, 3)."""
        distal, tip = _check_pair("thumb", distal, tip)
        n, s_count, n_s = tip.shape[0], self.spans.size, self._s.size
        thumb = np.zeros((s_count, len(self._segments), n), dtype=bool)
        index_u = [np.zeros(shape, dtype=bool) for shape in self.partner_shapes.values()]
        for start in range(0, n, _CHUNK):
            stop = min(start + _CHUNK, n)
            chunk = self._chunk(distal[start:stop], tip[start:stop])
            for k in range(len(self._segments)):
                hit_p = np.zeros((s_count, chunk.distinct), dtype=bool)
                for pid, u, si in self._hits(chunk, k):
                    hit_p[si, chunk.keep[pid]] = True
                    index_u[k][si, u] = True
                thumb[:, k, start:stop] = hit_p[:, chunk.inverse].reshape(s_count, -1, n_s).any(axis=2)
        return BlockHits(thumb.reshape(self.reference_rows, n),
                         {name: np.flatnonzero(m) for name, m in zip(self.partner_shapes, index_u, strict=True)})

    def finish(self, reference: np.ndarray, partner: dict[str, np.ndarray]) -> LateralResult:
        """The ``LateralResult`` of the reference masks (S * K, N) and the segments' (S, U_k) masks."""
        s_count, k_count = self.spans.size, len(self._segments)
        index = [partner[f"segment{k}"][:, g.inverse] for k, g in enumerate(self._segments)]
        m = self._segments[0].inverse.size
        return LateralResult(spans=self.spans, thumb=reference.reshape(s_count, k_count, -1),
                             index=np.stack(index, axis=1).reshape(s_count, k_count, m))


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

    The index phalanges are indexed (``LateralIndex``) and the thumb run through it in blocks
    (``handpinch.detect.blocks.run_whole``).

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
    thumb_distal, thumb_tip = _check_pair("thumb", thumb_distal, thumb_tip)
    index = LateralIndex(index_points, spans, eps, samples, reference_radius=_reach(thumb_distal, thumb_tip))
    result: LateralResult = run_whole(index, thumb_distal, thumb_tip, progress, block=_BLOCK)
    return result


def _reach(distal: np.ndarray, tip: np.ndarray) -> float:
    """A bound on the norm of the thumb's sample points, without computing them all first.

    A point of a segment lies no further out than the farther of its ends; the margin covers
    the rounding of ``p_jt + s (p_et - p_jt)`` and of the norms (a few units in the last place).
    """
    ends = np.isfinite(distal).all(axis=1) & np.isfinite(tip).all(axis=1)  # else no point is finite
    return max(_max_norm(distal[ends]), _max_norm(tip[ends])) * (1.0 + 2.0**-30)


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
    thumb_distal, thumb_tip = _check_pair("thumb", thumb_distal, thumb_tip)
    index = LateralIndex(index_points, np.array([span], dtype=float), eps, samples,
                         reference_radius=_reach(thumb_distal, thumb_tip))
    if not 0 <= segment < len(index._segments):
        raise ValueError(f"segment must be in 0..{len(index._segments) - 1}, got {segment}")
    seg = index._segments[segment]
    n, n_s = thumb_tip.shape[0], index._s.size
    found: list[np.ndarray] = []
    for start in range(0, n, _CHUNK):
        stop = min(start + _CHUNK, n)
        chunk = index._chunk(thumb_distal[start:stop], thumb_tip[start:stop])
        owner = np.repeat(np.arange(start, stop), n_s)  # chunk point -> thumb configuration
        for pid, u, _ in index._hits(chunk, segment):
            for point, segment_id in zip(chunk.keep[pid], u, strict=True):
                thumbs = owner[chunk.inverse == point]
                fingers = np.flatnonzero(seg.inverse == segment_id)
                found.append(np.stack(np.meshgrid(thumbs, fingers, indexing="ij"), -1).reshape(-1, 2))
                if sum(len(f) for f in found) >= limit:
                    return np.concatenate(found)[:limit]
    return np.concatenate(found)[:limit] if found else np.zeros((0, 2), dtype=np.intp)

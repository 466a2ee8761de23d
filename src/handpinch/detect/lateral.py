"""Lateral pinch (Algorithm 2): the thumb's distal segment a span away from an index phalanx.

Sample points ``p_lat = p_jt + s (p_et - p_jt)`` on the thumb's distal segment and
``p_lai = a_k + s (b_k - a_k)`` on index segment ``k`` (knuckle -> PIP -> (DIP) -> tip) form a
hit at span ``d`` when

* ``| |p_lat - p_lai| - d | < eps``;
* ``p_lat[1] >= p_lai[1]`` (the thumb point is on the thumb side in y);
* ``min(a_k[0], b_k[0]) <= p_lat[0] <= max(a_k[0], b_k[0])`` (the thumb point lies within the
  segment's x range).

A thumb (index) configuration is detected at ``(d, k)`` when any of its points has a hit.

These facts keep this fast while the masks stay those of the plain loops
(``tests/reference/lateral.py``), bit for bit:

* a phalanx depends only on the joints before it, so the index grid has few distinct proximal
  segments (66 and 594 of 5,346 at Res 1); identical segments are evaluated once;
* thumb points, and each phalanx's sample points, are bucketed into small spatial cells
  (``handpinch.detect._lateral_parts``; the index cells also by their segments' x range): a
  thumb cell and an index cell bound the distance of every pair between them, so only the one
  or two spans near that interval can be hit, and their x and y ranges rule out most pairs the
  posture test would refuse;
* only masks are needed: a pair is screened only while it could change one, i.e. its thumb
  configuration or its index segment is still undetected at a span its cells may hit. Index
  segments are detected within a few thumb cells, and a thumb configuration within a few of its
  points, so many pairs of a large block are skipped unseen; what remains are the pairs of
  configurations never detected at a span, within the cells' bounds of its shell. The gain
  grows with the block: on LEAP at Res 1 (blocks of 65,536 thumb configurations) lateral pinch
  takes about two thirds of the time of screening every posture-compatible pair, on a hand as
  small as Shadow's about as long;
* a single-precision matrix product and a table of squared distances screen the pairs left for
  a distance near a span (see ``handpinch.detect._screen._SpanScreen``); the exact test, in
  double precision with the reference's expressions, runs on the few survivors only.

Every pruning step keeps a superset of the pairs that pass the exact test, ties included, and a
pair is skipped only when both its sides are already detected at every span it may hit.
The index phalanges are indexed once (``LateralIndex``); the thumb's configurations then come in
blocks of any size and order (``handpinch.detect.blocks``), and ``detect_lateral`` is that index
run over the whole thumb, so the whole-array and the block paths are one code path. What a
block has detected is kept for that block only, so its answer is its own whatever ran before.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator
from dataclasses import dataclass, replace
from functools import partial

import numpy as np
from numpy.typing import NDArray

from handpinch import paper
from handpinch.detect._lateral_parts import (
    Cells,
    IndexCells,
    Side,
    SpanRange,
    WalkState,
    cells,
    index_cells,
    walk,
)
from handpinch.detect._screen import _check_pair, _check_spans, _max_norm, _Screens, _SpanScreen
from handpinch.detect.blocks import BlockHits, run_whole
from handpinch.detect.geometry import sample_parameters
from handpinch.detect.geometry import spans as make_spans

__all__ = ["LateralIndex", "LateralResult", "detect_lateral", "lateral_pairs"]

_BLOCK = 1 << 16  # thumb configurations per block of detect_lateral, and per progress step
_THUMB_CAP = 256  # thumb points per cell at most
_INDEX_CAP = 64  # index points per cell at most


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
    """The distinct segments of one index phalanx, with their sample points in cells."""

    flat: np.ndarray  # (U * n_s, 3), the reference's expression for p_lai
    finite: np.ndarray  # (U * n_s,) whether a sample point is finite
    cells: IndexCells
    inverse: np.ndarray  # (M,) configuration -> distinct segment
    count: int  # U


def _segments(index_points: np.ndarray, k: int, s: np.ndarray) -> _Segments:
    a_all, b_all = index_points[:, k], index_points[:, k + 1]
    first, inverse = _unique_rows(np.concatenate([a_all, b_all], axis=1))
    a, b = a_all[first], b_all[first]
    flat = (a[:, None, :] + s[None, :, None] * (b - a)[:, None, :]).reshape(-1, 3)
    x_lo, x_hi = np.minimum(a[:, 0], b[:, 0]), np.maximum(a[:, 0], b[:, 0])
    finite = np.isfinite(flat).all(axis=1)
    return _Segments(flat, finite, index_cells(flat, finite, x_lo, x_hi, s.size, _INDEX_CAP), inverse, first.size)


def _lift(screen: _SpanScreen, seg: _Segments) -> np.ndarray:
    """The segment's finite sample points lifted for ``screen``, in cell order, (m, 5)."""
    return np.ascontiguousarray(screen.lift_q(seg.cells.points).T)


def _lift_all(segments: list[_Segments], screen: _SpanScreen) -> list[np.ndarray]:
    """Every phalanx's sample points lifted for ``screen``."""
    return [_lift(screen, g) for g in segments]


@dataclass(frozen=True)
class _Rows:
    """A block's finite thumb sample points in cells, lifted for the screen that bounds them."""

    points: np.ndarray  # (n, 3)
    owner: np.ndarray  # (n,) the thumb configuration of each point
    cells: Cells
    lifted: np.ndarray  # (n, 5)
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

    def __init__(self, index_points: np.ndarray, spans: np.ndarray | None = None,
                 eps: float = paper.LATERAL.eps_hl, samples: int = paper.LATERAL_SAMPLES,
                 reference_radius: float | None = None) -> None:
        index_points = _check_index(index_points)
        self.spans = _check_spans(spans, make_spans(paper.LATERAL.span_max_hl, paper.LATERAL.span_step_hl),
                                  eps)
        self.eps = float(eps)
        self._s = sample_parameters(samples)
        self._segments = segs = [_segments(index_points, k, self._s) for k in range(index_points.shape[1] - 1)]
        # The walk works on the distinct spans in order; duplicates share their value's masks.
        self._values, self._position = np.unique(self.spans, return_inverse=True)
        self._span_range = SpanRange(self._values, self.eps)
        self.reference_rows = self.spans.size * len(segs)
        self.partner_shapes: dict[str, tuple[int, ...]] = {
            f"segment{k}": (self.spans.size, g.count) for k, g in enumerate(segs)}
        radius = _max_norm(index_points.reshape(-1, 3))
        if reference_radius is not None and not (np.isfinite(reference_radius) and reference_radius >= 0):
            raise ValueError(f"reference_radius must be a finite norm >= 0, got {reference_radius}")
        self._screens = _Screens(self.spans, self.eps, radius, reference_radius,
                                 partial(_lift_all, segs))  # not a lambda: the index pickles

    def _points(self, distal: np.ndarray, tip: np.ndarray) -> np.ndarray:
        """Thumb sample points ``p_lat`` per configuration, (n, n_s, 3), the reference's expression."""
        return distal[:, None, :] + self._s[None, :, None] * (tip - distal)[:, None, :]

    def _rows(self, distal: np.ndarray, tip: np.ndarray) -> _Rows:
        pts = self._points(distal, tip).reshape(-1, 3)
        ids = np.flatnonzero(np.isfinite(pts).all(axis=1))
        c = cells(pts[ids], _THUMB_CAP)
        ids = ids[c.order]  # rows cell by cell: a cell's rows are a range
        points = pts[ids]
        screen, lifted = self._screens.get(_max_norm(points))
        return _Rows(points, ids // self._s.size, replace(c, order=np.arange(ids.size)), screen.lift_p(points),
                     screen, lifted)

    def _hits(self, rows: _Rows, k: int, state: WalkState | None) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """``(row_ids, segment_ids, sorted_span_positions)`` of hits of ``rows`` on segment ``k``."""
        side = Side(rows.points, rows.lifted, rows.cells, rows.owner, self._segments[k].cells, rows.segments[k],
                    rows.screen)
        return walk(side, self._span_range, self.eps, state)

    def block(self, distal: np.ndarray, tip: np.ndarray) -> BlockHits:
        """Test thumb configurations given by their distal-joint and tip positions, (B, 3)."""
        distal, tip = _check_pair("thumb", distal, tip)
        n, k_count = tip.shape[0], len(self._segments)
        thumb = np.zeros((self.spans.size, k_count, n), dtype=bool)
        found = {}
        rows = self._rows(distal, tip)
        for k, seg in enumerate(self._segments):
            state = WalkState(n, seg.cells, self._values.size, self._s.size)
            for _ in self._hits(rows, k, state):
                pass  # the walk records its hits in ``state``
            thumb[:, k] = state.thumb[self._position]
            detected = np.zeros((self._values.size, seg.count), dtype=bool)
            detected[:, : state.index.shape[1]] = state.index
            found[f"segment{k}"] = np.flatnonzero(detected[self._position])
        return BlockHits(thumb.reshape(self.reference_rows, n), found)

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
    fingers = index._segments[segment].inverse
    rows = index._rows(thumb_distal, thumb_tip)
    found: list[np.ndarray] = []
    for pid, u, _ in index._hits(rows, segment, None):
        for thumb, segment_id in zip(rows.owner[pid], u, strict=True):
            found.append(np.stack(np.meshgrid([thumb], np.flatnonzero(fingers == segment_id),
                                              indexing="ij"), -1).reshape(-1, 2))
            if sum(len(f) for f in found) >= limit:
                return np.concatenate(found)[:limit]
    return np.concatenate(found)[:limit] if found else np.zeros((0, 2), dtype=np.intp)

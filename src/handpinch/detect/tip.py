"""Tip pinch (Algorithm 3): thumb and finger tips a pinch span apart, in a plausible posture.

A thumb configuration ``t`` and a finger configuration ``f`` form a tip pinch at span ``d`` when

* their distal directions are not parallel: ``1 - |v_t . v_f| > 0``;
* the thumb tip is not below the finger tip in y: ``p_et[1] >= p_ef[1]``;
* the finger tip is not below the thumb tip in z: ``p_ef[2] >= p_et[2]`` (Algorithm 3; the
  Sec. 4.3 prose states it the other way round);
* ``|d_f - d| < eps`` with ``d_f = |p_et - p_ef|``.

Only about one pair in ten thousand has a distance within ``eps`` of a span, so the pairs are
screened first: a matrix product gives every squared distance of a tile (``_SpanScreen``, in
``handpinch.detect._screen``), a bound on its rounding error keeps every pair that could pass,
and the exact test above, written with the same expressions as ``tests/reference/tip.py``,
decides on the few survivors. The masks are therefore identical to the plain loops, bit for bit.

The screen touches every pair in posture, so its cost per pair is the detector's cost:

* every finger's tips are one array sorted by y, so the thumb is lifted and walked once for
  all fingers, and ``p_et[1] >= p_ef[1]`` leaves each block of thumb tips (sorted by y) a
  prefix of the columns, screened in tiles of ``_ROWS`` x ``_COLS`` pairs whose work arrays
  stay in cache and whose product runs on one BLAS thread;
* the survivors of many tiles are tested together (up to ``_BATCH``), so the per-call cost of
  numpy is paid per batch, not per tile; only those within ``eps`` of their nearest spans
  (``_near_span``) are compared with every span.

The fingers are indexed once (``TipIndex``); the thumb's configurations then come in blocks of
any size and order (``handpinch.detect.blocks``), each sorted by y on its own. ``detect_tip`` is
that index run over the whole thumb, so the whole-array and the block paths are one code path.

Pruning by distance does not pay here: at Res 1 the tips lie about 2 cm apart against spans
10 cm apart, so the distance ranges of even small boxes of tips meet a span's shell for most
box pairs (four tips per box still keep 43 % of the pairs on Case 4).
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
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
from handpinch.detect.geometry import dot3, norm3, unit_directions
from handpinch.detect.geometry import spans as make_spans

__all__ = ["TipIndex", "TipResult", "detect_tip", "tip_pairs"]

_BLOCK = 8192  # thumb configurations per block of detect_tip, and per progress step
_CHUNK = 8192  # thumb rows screened per exact test, at most
_BATCH = 1 << 18  # screened pairs per exact test, at most (plus one tile)
_ROWS = 192  # thumb configurations per screened tile
_COLS = 256  # finger configurations per screened tile: 192 x 256 pairs stay in cache


@dataclass(frozen=True, eq=False)
class TipResult:
    """Tip-pinch masks per finger and span.

    Attributes
    ----------
    spans : ndarray, shape (S,)
        The pinch spans, in the units of the positions (model units).
    thumb : dict of str to ndarray, shape (S, N), bool
        Per finger, the thumb configurations detected with it at each span.
    finger : dict of str to ndarray, shape (S, M), bool
        Per finger, its configurations detected with the thumb at each span.
    """

    spans: np.ndarray
    thumb: Mapping[str, NDArray[np.bool_]]
    finger: Mapping[str, NDArray[np.bool_]]

    @property
    def thumb_detected(self) -> NDArray[np.bool_]:
        """Thumb configurations detected with any finger at any span, shape (N,)."""
        masks = [m.any(axis=0) for m in self.thumb.values()]
        return np.logical_or.reduce(masks) if masks else np.zeros(0, dtype=bool)

    @property
    def finger_detected(self) -> dict[str, NDArray[np.bool_]]:
        """Per finger, its configurations detected at any span, shape (M,)."""
        return {name: np.asarray(m.any(axis=0)) for name, m in self.finger.items()}


@dataclass(frozen=True)
class _Partners:
    """Every finger's finite tips in one array sorted by y.

    One array for all fingers means one screened tile covers several fingers' columns, so the
    thumb is lifted and walked once, not once per finger. Column ``c`` is configuration
    ``index[c]`` of finger ``finger[c]``, entry ``column[c]`` of the fingers' configurations
    laid end to end.
    """

    tip: np.ndarray
    direction: np.ndarray
    finger: np.ndarray
    index: np.ndarray
    column: np.ndarray


def _partners(fingers: list[tuple[np.ndarray, np.ndarray]]) -> _Partners:
    goods = [np.flatnonzero(np.isfinite(tip).all(axis=1)) for _, tip in fingers]
    tip = np.concatenate([np.zeros((0, 3))] + [t[g] for (_, t), g in zip(fingers, goods, strict=True)])
    direction = np.concatenate([np.zeros((0, 3))] + [
        unit_directions(d, t)[g] for (d, t), g in zip(fingers, goods, strict=True)])
    finger = np.repeat(np.arange(len(fingers)), [g.size for g in goods])
    index = np.concatenate([np.zeros(0, dtype=np.intp), *goods])
    offsets = np.cumsum([0] + [t.shape[0] for _, t in fingers])[:-1].astype(np.intp)
    # Sorted by y, the posture p_et.y >= p_ef.y selects a prefix of the columns per thumb block.
    order = np.argsort(tip[:, 1], kind="stable")
    return _Partners(tip[order], direction[order], finger[order], index[order],
                     (offsets[finger] + index)[order])


def _lift(tip: np.ndarray, screen: _SpanScreen) -> np.ndarray:
    """The partners' tips lifted for ``screen``, (5, M)."""
    return screen.lift_q(tip)


def _thumb_order(thumb_tip: np.ndarray) -> np.ndarray:
    """The thumb configurations with a finite tip, sorted by y."""
    good = np.flatnonzero(np.isfinite(thumb_tip).all(axis=1))
    return good[np.argsort(thumb_tip[good, 1], kind="stable")]


def _screened(
    lifted_t: np.ndarray, rows_y: np.ndarray, f: _Partners, lifted_q: np.ndarray, screen: _SpanScreen
) -> Iterator[tuple[np.ndarray, np.ndarray]]:
    """Yield ``(rows, columns)``: the screened pairs of the next thumb rows (positions in the y
    order of ``rows_y``), at least every ``_CHUNK`` rows and ``_BATCH`` pairs, so the exact
    test's arrays stay small whatever the tolerance."""
    ends = np.searchsorted(f.tip[:, 1], rows_y, side="right")
    found_r: list[np.ndarray] = []
    found_c: list[np.ndarray] = []
    count, last = 0, 0
    for r0 in range(0, rows_y.size, _ROWS):
        r1 = min(r0 + _ROWS, rows_y.size)
        pi, qi = screen.prefix(lifted_t[r0:r1], lifted_q, int(ends[r1 - 1]), _COLS)
        if pi.size:
            found_r.append(pi + r0)
            found_c.append(qi)
            count += pi.size
        if count >= _BATCH or r1 - last >= _CHUNK or r1 == rows_y.size:
            if found_r:
                yield np.concatenate(found_r), np.concatenate(found_c)
            found_r, found_c, count, last = [], [], 0, r1


def _exact(thumb_tip: np.ndarray, v_t: np.ndarray, p: np.ndarray, q: np.ndarray, f: _Partners,
           spans: np.ndarray, eps: float) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """The contract's test on the screened pairs (thumb ``p``, column ``q``), with the
    reference's expressions: ``(thumb_ids, columns, span_ids)`` of the hits. Only the pairs
    near a span (``_near_span``) and in posture are compared with every span."""
    t_tip, f_tip = thumb_tip[p], f.tip[q]
    d_f = norm3(t_tip - f_tip)
    near = np.flatnonzero(_near_span(d_f, np.unique(spans), eps))
    p, q, t_tip, f_tip, d_f = p[near], q[near], t_tip[near], f_tip[near], d_f[near]
    posture = (
        (1.0 - np.abs(dot3(v_t[p], f.direction[q])) > 0)
        & (t_tip[:, 1] >= f_tip[:, 1])
        & (f_tip[:, 2] >= t_tip[:, 2])
    )
    hit, s = np.nonzero((np.abs(d_f[:, None] - spans) < eps) & posture[:, None])
    return p[hit], q[hit], s


def _check_fingers(fingers: Mapping[str, tuple[np.ndarray, np.ndarray]]) -> dict[str, tuple[np.ndarray, np.ndarray]]:
    checked = {}
    for name, pair in fingers.items():
        if len(pair) != 2:
            raise ValueError(f"finger {name!r} must map to (distal, tip), got {len(pair)} arrays")
        checked[name] = _check_pair(name, pair[0], pair[1])
    return checked


class TipIndex:
    """The fingers of tip pinch indexed once; blocks of thumb configurations tested against them.

    A block detector (``handpinch.detect.blocks.BlockDetector``): reference row ``k * S + s`` is
    finger ``k`` (in the mapping's order) at span ``s``; partner mask ``name`` is that finger's
    (S, M) mask.

    Parameters
    ----------
    fingers : mapping of str to (ndarray (M, 3), ndarray (M, 3))
        Per finger, its distal-joint and tip positions per configuration.
    spans : ndarray, shape (S,), optional
        Pinch spans; default the paper's (``paper.TIP``: 0, 0.1, ..., 1.2).
    eps : float
        Tolerance on ``| |p_et - p_ef| - span |``.
    reference_radius : float, optional
        The largest thumb-tip norm, when known: the screen is built for it now. By default, and
        for a block reaching further, a block is screened with a screen built for its own
        extent (``_Screens``): this changes the time a block takes, never what it finds.
    """

    #: Fewest thumb configurations per streamed block (``handpinch.stream``): a block's set-up
    #: (its tips sorted and lifted) is a small share of its screening from here on.
    min_block = 2048

    def __init__(self, fingers: Mapping[str, tuple[np.ndarray, np.ndarray]], spans: np.ndarray | None = None,
                 eps: float = paper.TIP.eps_hl, reference_radius: float | None = None) -> None:
        checked = _check_fingers(fingers)
        self.spans = _check_spans(spans, make_spans(paper.TIP.span_max_hl, paper.TIP.span_step_hl), eps)
        self.eps = float(eps)
        self.names = tuple(checked)
        s = self.spans.size
        self.reference_rows = len(self.names) * s
        self.partner_shapes: dict[str, tuple[int, ...]] = {
            name: (s, tip.shape[0]) for name, (_, tip) in checked.items()}
        self._sizes = [tip.shape[0] for _, tip in checked.values()]
        self._partners = f = _partners(list(checked.values()))
        radius = _max_norm(f.tip)
        if reference_radius is not None and not (np.isfinite(reference_radius) and reference_radius >= 0):
            raise ValueError(f"reference_radius must be a finite norm >= 0, got {reference_radius}")
        # A partial of a module function, not a lambda: the index pickles, to go to workers.
        self._screens = _Screens(self.spans, self.eps, radius, reference_radius, partial(_lift, f.tip))

    def _hits(self, thumb_distal: np.ndarray, thumb_tip: np.ndarray
              ) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
        """Yield ``(thumb_ids, columns, span_ids)``: the hits of checked thumb configurations,
        batch by batch, in the y order of their tips."""
        order = _thumb_order(thumb_tip)
        tips = thumb_tip[order]
        screen, lifted_q = self._screens.get(_max_norm(tips))
        v_t = unit_directions(thumb_distal, thumb_tip)
        for r, c in _screened(screen.lift_p(tips), tips[:, 1], self._partners, lifted_q, screen):
            yield _exact(thumb_tip, v_t, order[r], c, self._partners, self.spans, self.eps)

    def block(self, distal: np.ndarray, tip: np.ndarray) -> BlockHits:
        """Test thumb configurations given by their distal-joint and tip positions, (B, 3)."""
        distal, tip = _check_pair("thumb", distal, tip)
        s_count, f = self.spans.size, self._partners
        reference = np.zeros((self.reference_rows, tip.shape[0]), dtype=bool)
        # Every finger's (S, M) mask side by side, so a batch's hits are one scatter; the
        # block reports each entry once, however many thumbs it pairs with.
        partner = np.zeros((s_count, sum(self._sizes)), dtype=bool)
        for p, c, s in self._hits(distal, tip):
            reference[f.finger[c] * s_count + s, p] = True
            partner[s, f.column[c]] = True
        bounds = np.cumsum([0, *self._sizes])
        return BlockHits(reference, {name: np.flatnonzero(partner[:, lo:hi]) for name, lo, hi
                                     in zip(self.names, bounds[:-1], bounds[1:], strict=True)})

    def finish(self, reference: np.ndarray, partner: dict[str, np.ndarray]) -> TipResult:
        """The ``TipResult`` of the reference masks (R, N) and the fingers' (S, M) masks."""
        s = self.spans.size
        return TipResult(spans=self.spans,
                         thumb={name: reference[k * s : (k + 1) * s] for k, name in enumerate(self.names)},
                         finger={name: partner[name] for name in self.names})


def detect_tip(
    thumb_distal: np.ndarray,
    thumb_tip: np.ndarray,
    fingers: Mapping[str, tuple[np.ndarray, np.ndarray]],
    spans: np.ndarray | None = None,
    eps: float = paper.TIP.eps_hl,
    progress: Callable[[int], None] | None = None,
) -> TipResult:
    """Detect tip pinches between the thumb and each finger (Algorithm 3).

    The fingers are indexed (``TipIndex``) and the thumb run through it in blocks
    (``handpinch.detect.blocks.run_whole``).

    Parameters
    ----------
    thumb_distal, thumb_tip : ndarray, shape (N, 3)
        Thumb distal-joint and tip positions per configuration, hand frame, model units.
    fingers : mapping of str to (ndarray (M, 3), ndarray (M, 3))
        Per finger, its distal-joint and tip positions per configuration.
    spans : ndarray, shape (S,), optional
        Pinch spans; default the paper's (``paper.TIP``: 0, 0.1, ..., 1.2).
    eps : float
        Tolerance on ``| |p_et - p_ef| - span |``.
    progress : callable, optional
        Called with the number of thumb configurations processed so far.

    Returns
    -------
    TipResult
        Per-finger, per-span masks of the thumb and finger configurations detected.
    """
    thumb_distal, thumb_tip = _check_pair("thumb", thumb_distal, thumb_tip)
    index = TipIndex(fingers, spans, eps, reference_radius=_max_norm(thumb_tip))
    result: TipResult = run_whole(index, thumb_distal, thumb_tip, progress, block=_BLOCK)
    return result


def tip_pairs(
    thumb_distal: np.ndarray,
    thumb_tip: np.ndarray,
    finger_distal: np.ndarray,
    finger_tip: np.ndarray,
    span: float,
    eps: float = paper.TIP.eps_hl,
    limit: int = 5,
) -> np.ndarray:
    """A few tip-pinch pairs of one finger at one span, to show a posture.

    Returns
    -------
    ndarray, shape (K, 2), int
        Rows ``(thumb_index, finger_index)``, ``K <= limit``, in the order found.
    """
    thumb_distal, thumb_tip = _check_pair("thumb", thumb_distal, thumb_tip)
    finger = _check_pair("finger", finger_distal, finger_tip)
    if limit < 1:
        raise ValueError(f"limit must be at least 1, got {limit}")
    index = TipIndex({"finger": finger}, np.array([span], dtype=float), eps,
                     reference_radius=_max_norm(thumb_tip))
    found: list[np.ndarray] = []
    total = 0
    for p, c, _ in index._hits(thumb_distal, thumb_tip):
        found.append(np.column_stack([p, index._partners.index[c]]))
        total += p.size
        if total >= limit:
            break
    return np.concatenate(found)[:limit] if found else np.zeros((0, 2), dtype=np.intp)

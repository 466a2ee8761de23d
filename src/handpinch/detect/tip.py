"""Tip pinch (Algorithm 3): thumb and finger tips a pinch span apart, in a plausible posture.

A thumb configuration ``t`` and a finger configuration ``f`` form a tip pinch at span ``d`` when

* their distal directions are not parallel: ``1 - |v_t . v_f| > 0``;
* the thumb tip is not below the finger tip in y: ``p_et[1] >= p_ef[1]``;
* the finger tip is not below the thumb tip in z: ``p_ef[2] >= p_et[2]`` (Algorithm 3; the
  Sec. 4.3 prose states it the other way round);
* ``|d_f - d| < eps`` with ``d_f = |p_et - p_ef|``.

Only about one pair in ten thousand has a distance within ``eps`` of a span, so the pairs are
screened first: a matrix product gives every squared distance of a block (``_SpanScreen``, in
``handpinch.detect._screen``), a bound on its rounding error keeps every pair that could pass,
and the exact test above, written with the same expressions as ``tests/reference/tip.py``,
decides on the few survivors. The masks are therefore identical to the plain loops, bit for bit.
"""

from __future__ import annotations

from collections.abc import Callable, Iterator, Mapping
from dataclasses import dataclass

import numpy as np
from numpy.typing import NDArray

from handpinch import paper
from handpinch.detect._screen import _TARGET, _check_points, _check_spans, _max_norm, _SpanScreen
from handpinch.detect.geometry import dot3, norm3, unit_directions
from handpinch.detect.geometry import spans as make_spans

__all__ = ["TipResult", "detect_tip", "tip_pairs"]

_CHUNK = 8192  # thumb configurations per progress step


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
class _Partner:
    """A finger prepared for screening: finite tips sorted by y, lifted for the screen."""

    distal: np.ndarray
    tip: np.ndarray
    direction: np.ndarray
    order: np.ndarray
    lifted: np.ndarray


def _partner(distal: np.ndarray, tip: np.ndarray, screen: _SpanScreen) -> _Partner:
    good = np.flatnonzero(np.isfinite(tip).all(axis=1))
    # Sorted by y, the posture p_et.y >= p_ef.y selects a prefix of the partners per block.
    good = good[np.argsort(tip[good, 1], kind="stable")]
    return _Partner(distal, tip, unit_directions(distal, tip), good, screen.lift_q(tip[good]))


def _chunk_hits(
    thumb_tip: np.ndarray,
    v_t: np.ndarray,
    ids: np.ndarray,
    f: _Partner,
    screen: _SpanScreen,
    spans: np.ndarray,
    eps: float,
) -> Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """Yield ``(thumb_ids, finger_ids, span_ids)`` of the hits of thumb configurations ``ids``."""
    ids = ids[np.isfinite(thumb_tip[ids]).all(axis=1)]
    # Slabs in y, each sorted by z, so that a block's y and z ranges are both narrow.
    ids = ids[np.argsort(thumb_tip[ids, 1], kind="stable")]
    ids = ids[np.lexsort((thumb_tip[ids, 2], np.arange(ids.size) // 512))]
    lifted_t = screen.lift_p(thumb_tip[ids])
    f_y, f_z = f.tip[f.order, 1], f.tip[f.order, 2]
    pos, block = 0, 64
    while pos < ids.size:
        sel = slice(pos, pos + block)
        rows = ids[sel]
        end = np.searchsorted(f_y, thumb_tip[rows, 1].max(), side="right")
        cand = np.flatnonzero(f_z[:end] >= thumb_tip[rows, 2].min())
        pi, qi = screen.pairs(lifted_t[sel], f.lifted[:, cand])
        pos += rows.size
        block = int(np.clip(_TARGET // max(cand.size, 1), 16, 256))
        if pi.size == 0:
            continue
        p, q = rows[pi], f.order[cand[qi]]
        # The contract's test, with the reference's expressions.
        posture = (
            (1.0 - np.abs(dot3(v_t[p], f.direction[q])) > 0)
            & (thumb_tip[p, 1] >= f.tip[q, 1])
            & (f.tip[q, 2] >= thumb_tip[p, 2])
        )
        d_f = norm3(thumb_tip[p] - f.tip[q])
        for s, d in enumerate(spans):
            hit = posture & (np.abs(d_f - d) < eps)
            if hit.any():
                yield p[hit], q[hit], np.full(int(hit.sum()), s)


def _validate(thumb_distal, thumb_tip, fingers):
    thumb_distal = _check_points("thumb distal", thumb_distal)
    thumb_tip = _check_points("thumb tip", thumb_tip)
    if thumb_distal.shape != thumb_tip.shape:
        raise ValueError(f"thumb distal {thumb_distal.shape} and tip {thumb_tip.shape} differ")
    checked = {}
    for name, pair in fingers.items():
        if len(pair) != 2:
            raise ValueError(f"finger {name!r} must map to (distal, tip), got {len(pair)} arrays")
        distal = _check_points(f"{name} distal", pair[0])
        tip = _check_points(f"{name} tip", pair[1])
        if distal.shape != tip.shape:
            raise ValueError(f"{name} distal {distal.shape} and tip {tip.shape} differ")
        checked[name] = (distal, tip)
    return thumb_distal, thumb_tip, checked


def detect_tip(
    thumb_distal: np.ndarray,
    thumb_tip: np.ndarray,
    fingers: Mapping[str, tuple[np.ndarray, np.ndarray]],
    spans: np.ndarray | None = None,
    eps: float = paper.TIP.eps_hl,
    progress: Callable[[int], None] | None = None,
) -> TipResult:
    """Detect tip pinches between the thumb and each finger (Algorithm 3).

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
    thumb_distal, thumb_tip, fingers = _validate(thumb_distal, thumb_tip, fingers)
    values = _check_spans(spans, make_spans(paper.TIP.span_max_hl, paper.TIP.span_step_hl), eps)
    n = thumb_tip.shape[0]
    thumb = {name: np.zeros((values.size, n), dtype=bool) for name in fingers}
    finger = {name: np.zeros((values.size, f[1].shape[0]), dtype=bool) for name, f in fingers.items()}
    radius = _max_norm(thumb_tip) + max((_max_norm(f[1]) for f in fingers.values()), default=0.0)
    screen = _SpanScreen(values, eps, radius)
    partners = {name: _partner(distal, tip, screen) for name, (distal, tip) in fingers.items()}
    v_t = unit_directions(thumb_distal, thumb_tip)
    for start in range(0, n, _CHUNK):
        ids = np.arange(start, min(start + _CHUNK, n))
        for name, f in partners.items():
            for p, q, s in _chunk_hits(thumb_tip, v_t, ids, f, screen, values, eps):
                thumb[name][s, p] = True
                finger[name][s, q] = True
        if progress is not None:
            progress(int(ids[-1]) + 1)
    return TipResult(spans=values, thumb=thumb, finger=finger)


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
    thumb_distal, thumb_tip, checked = _validate(
        thumb_distal, thumb_tip, {"finger": (finger_distal, finger_tip)}
    )
    if limit < 1:
        raise ValueError(f"limit must be at least 1, got {limit}")
    values = _check_spans(np.array([span], dtype=float), np.zeros(1), eps)
    distal, tip = checked["finger"]
    screen = _SpanScreen(values, eps, _max_norm(thumb_tip) + _max_norm(tip))
    f = _partner(distal, tip, screen)
    v_t = unit_directions(thumb_distal, thumb_tip)
    found: list[np.ndarray] = []
    total = 0
    for start in range(0, thumb_tip.shape[0], _CHUNK):
        ids = np.arange(start, min(start + _CHUNK, thumb_tip.shape[0]))
        for p, q, _ in _chunk_hits(thumb_tip, v_t, ids, f, screen, values, eps):
            found.append(np.column_stack([p, q]))
            total += p.size
            if total >= limit:
                return np.concatenate(found)[:limit]
    return np.concatenate(found)[:limit] if found else np.zeros((0, 2), dtype=np.intp)

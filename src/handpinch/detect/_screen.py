"""Screening helpers shared by the tip- and lateral-pinch detectors.

Both detectors ask the same question of very many point pairs: is ``| |p - q| - d | < eps`` for
one of the spans ``d``? Only about one pair in ten thousand is that close to a span, so testing
every pair exactly would spend nearly all its time on pairs that fail. ``_SpanScreen`` answers
the question for whole blocks at once with one matrix product and keeps a *superset* of the
pairs that can pass: its tolerance is widened by a bound on the product's rounding error, so no
pair that passes the exact test is ever dropped. The detectors then run the exact test, written
with the reference's expressions, on the few survivors only, which is why their masks equal the
plain loops' bit for bit.

The screen's rounding bound needs a radius bounding ``|p| + |q|``, but a detector indexes its
partners before it sees the reference, block by block (``handpinch.detect.blocks``):
``_Screens`` gives a block the screen built for the partners' radius plus the reference's
extent when the caller knows it, or else a screen, and a lifting of the partners, built for
that block. A block is therefore always screened conservatively, and since the exact test
decides, the masks are the same whatever the blocks.

The module also holds the input checks the two detectors share.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Generic, TypeVar

import numpy as np

from handpinch.detect.geometry import dot3, norm3

_UNIT = 2.0**-53
_TARGET = 1 << 17  # screened pairs per block: keeps the work arrays in cache
_CAP = 1 << 18  # pairs screened at once (2 MB per work array)
_BLAS_SINGLE = 1 << 18  # m * n * k below which OpenBLAS stays on the calling thread
_TABLE = 1 << 21  # most bins of squared distance in the screen's table (2 MB)
_FINEST = 10  # bins no narrower than 2**-10 in squared scaled distance


class _SpanScreen:
    """Conservative screen for ``| |p - q| - d | < eps`` over blocks of point pairs.

    Squared distances come from one matrix product of lifted points,
    ``c [p/h, |p|^2/h^2 + b, 1] . [-2q/h, 1, |q|^2/h^2]``, which costs a fraction of a nanosecond
    per pair. ``h`` is the span step and ``c`` a power of two (so scaling by it is exact): the
    product is a squared distance in bins of width ``1/c``, and a table says which bins lie near
    a span. The product runs in single precision; its rounding error is bounded by
    ``E = 64 u (R/h)^2`` (``u = 2^-24``; ``R`` bounds ``|p| + |q|``), and the bias ``b = E``
    puts a computed square in ``[true, true + 2E]``. Every bin that meets a span's interval of
    squares, widened by the twin's own rounding below and by ``2E`` above, with one bin to
    spare on each side, is marked: no pair that passes the exact test can be screened out.

    When the spans are whole steps ``0, h, 2h, ..., K h`` (the paper's, and every span list
    ``geometry.spans`` makes), the table is replaced by arithmetic, which costs about a fifth
    less per pair than the gather in cache-sized tiles: with ``c = 1`` and ``b = 0`` a computed
    square ``x`` lies in ``[D^2 - E, D^2 + E]`` (``D`` the true scaled distance), and a pair is kept when
    ``|x - k^2| <= w`` for ``k = rint(sqrt(|x|))``, ``w = 2 K t + t^2 + E`` (``t`` the tolerance
    below, widened by the spans' distance to whole steps), with a sixteenth to spare. A pair the
    exact test passes has ``|D - k| < t`` for a span ``k``, hence ``sqrt(|x|)`` within half a
    step of ``k`` (checked when the screen is built) and ``|x - k^2| <= 2 k t + t^2 + E``;
    ``k^2`` is exact in single precision and, ``x`` lying within a factor two of it (or
    ``k = 0``), so is ``x - k^2`` (Sterbenz).
    """

    def __init__(self, spans: np.ndarray, eps: float, radius: float) -> None:
        values = np.unique(spans)
        gaps = np.diff(values)
        gaps = gaps[gaps > 0]
        step = float(gaps.min()) if gaps.size else (float(values[0]) if values[0] > 0 else 1.0)
        scaled = values / step
        radius_s = max(float(radius) / step, 1.0)  # in spans: the bound is relative to them
        # Single precision halves the traffic of every pass; its wider rounding only widens
        # the bins marked. Double precision where squares could overflow it.
        self._dtype = np.float32 if radius_s < 1e15 else np.float64
        unit = 2.0**-24 if self._dtype is np.float32 else _UNIT
        self._bias = 64.0 * unit * radius_s**2
        # The exact test's own rounding, in scaled distance; the product's, in squared distance:
        # a computed square lies in [true, true + 2 b].
        tol = (eps / step * (1 + 8 * _UNIT) + 16.0 * _UNIT * (radius_s + scaled.max(initial=0) + 1)
               ) * 1.01 + 1e-12
        self._width = self._whole_steps(scaled, tol, radius_s, self._bias)
        if self._width is not None:
            self._bias = 0.0
            self._scale = 1.0
            self._table = np.zeros(0, dtype=bool)
        else:
            self._build_table(scaled, tol, radius_s)
        self._step = step
        self._buffer = np.empty(0)
        self._bins = np.empty(0, dtype=np.intp)
        self._work = np.empty(0, dtype=self._dtype)
        self._keep = np.empty(0, dtype=bool)

    def _whole_steps(self, scaled: np.ndarray, tol: float, radius_s: float, bias: float) -> float | None:
        """``w`` of the arithmetic test when the spans are the whole steps 0..K, else None."""
        whole = np.rint(scaled)
        if (self._dtype is not np.float32 or scaled.size < 1 or whole[0] != 0
                or not np.array_equal(whole, np.arange(scaled.size))):
            return None
        t = tol + float(np.abs(scaled - whole).max())
        # A kept pair's root within half a step of its span, and squares exact in float32.
        width = (2.0 * float(whole[-1]) * t + t * t + bias) * (1.0 + 2.0**-4)
        if t + np.sqrt(bias) >= 0.45 or width >= 0.25 or radius_s + 2.0 >= 2048.0:
            return None
        return float(np.nextafter(np.float32(width), np.float32(np.inf)))

    def _build_table(self, scaled: np.ndarray, tol: float, radius_s: float) -> None:
        """The table of bins near a span, and the scale ``c`` of the bins."""
        # Squared scaled distances reach at most about radius_s**2; bins that fine enough to
        # keep the table within _TABLE entries, and no finer than 2**-_FINEST.
        top = radius_s**2 * (1 + 1e-6) + 2.0 * self._bias + 1.0
        self._scale = 2.0 ** min(_FINEST, int(np.floor(np.log2(_TABLE / top))))
        table = np.zeros(int(np.ceil(top * self._scale)) + 2, dtype=bool)
        for value in scaled:
            lo = max(abs(value) - tol, 0.0) ** 2 * self._scale
            hi = ((abs(value) + tol) ** 2 + 2.0 * self._bias) * self._scale
            table[max(int(np.floor(lo)) - 1, 0) : int(np.floor(hi)) + 2] = True
        table[-1] = True  # anything past the bound, which only rounding far from it could give
        self._table = table

    def lift_p(self, p: np.ndarray) -> np.ndarray:
        """Rows ``c [p/h, |p|^2/h^2 + b, 1]``, shape (n, 5)."""
        ps = p / self._step
        lifted = np.column_stack([ps, dot3(ps, ps) + self._bias, np.ones(len(p))]) * self._scale
        return lifted.astype(self._dtype)

    def lift_q(self, q: np.ndarray) -> np.ndarray:
        """Columns ``[-2q/h, 1, |q|^2/h^2]``, shape (5, m)."""
        qs = q / self._step
        return np.column_stack([-2.0 * qs, np.ones(len(q)), dot3(qs, qs)]).T.astype(self._dtype)

    def pairs(self, lp: np.ndarray, lq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Row and column indices of the pairs that may be a span apart."""
        n, m = lp.shape[0], lq.shape[1]
        rows = max(1, _CAP // max(m, 1))  # bounds memory and keeps the work arrays in cache
        if n <= rows:
            return self._pairs(lp, lq)
        parts = [self._pairs(lp[i : i + rows], lq) for i in range(0, n, rows)]
        return (np.concatenate([p + i for (p, _), i in zip(parts, range(0, n, rows), strict=True)]),
                np.concatenate([q for _, q in parts]))

    def prefix(self, lp: np.ndarray, lq: np.ndarray, width: int, cols: int) -> tuple[np.ndarray, np.ndarray]:
        """Row and column indices of the pairs that may be a span apart, of rows ``lp``
        against the first ``width`` columns of ``lq``, screened ``cols`` columns at a time.

        The tiles are small enough to stay in cache and for the product to run on one BLAS
        thread (``len(lp) * cols * 5`` up to ``_BLAS_SINGLE``); the detector that walks many
        row blocks pays numpy's per-call costs once per tile, with no split or merge on top.
        """
        n = lp.shape[0]
        self._reserve(n * cols)
        found_p: list[np.ndarray] = []
        found_q: list[np.ndarray] = []
        with np.errstate(invalid="ignore"):  # see _mark
            for c0 in range(0, width, cols):
                w = min(cols, width - c0)
                r = self._buffer[: n * w].reshape(n, w)
                keep = self._keep[: n * w]
                np.matmul(lp, lq[:, c0 : c0 + w], out=r)
                self._mark(r, keep.reshape(n, w))
                flat = keep.nonzero()[0]
                if flat.size:
                    found_p.append(flat // w)
                    found_q.append(flat % w + c0)
        if len(found_p) == 1:
            return found_p[0], found_q[0]
        if not found_p:
            empty = np.zeros(0, dtype=np.intp)
            return empty, empty
        return np.concatenate(found_p), np.concatenate(found_q)

    def _pairs(self, lp: np.ndarray, lq: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n, m = lp.shape[0], lq.shape[1]
        if n * m == 0:
            empty = np.zeros(0, dtype=np.intp)
            return empty, empty
        self._reserve(n * m)
        r = self._buffer[: n * m].reshape(n, m)
        keep = self._keep[: n * m].reshape(n, m)
        # Small products run on one BLAS thread; threaded ones spin and starve numpy's own
        # loops on a busy machine (ten times slower on two cores), so split by rows.
        rows = max(1, _BLAS_SINGLE // (5 * m))
        for i in range(0, n, rows):
            np.matmul(lp[i : i + rows], lq, out=r[i : i + rows])
        with np.errstate(invalid="ignore"):
            self._mark(r, keep)
        flat = np.flatnonzero(keep)
        return flat // m, flat % m

    def _reserve(self, size: int) -> None:
        """Work arrays for ``size`` pairs."""
        if self._buffer.size < size:
            self._buffer = np.empty(size, dtype=self._dtype)
            self._keep = np.empty(size, dtype=bool)
            if self._width is None:
                self._bins = np.empty(size, dtype=np.intp)
            else:
                self._work = np.empty(size, dtype=self._dtype)

    def _mark(self, r: np.ndarray, keep: np.ndarray) -> None:
        """``keep`` = the pairs whose computed square ``r`` may be near a span (both (n, m)).

        Table: truncation is the floor of a non-negative product; NaN and values past int64
        become INT64_MIN, which clips to bin 0, and fail every exact test anyway. Arithmetic:
        NaN fails the comparison, as it fails the exact test.
        """
        if self._width is None:
            bins = self._bins[: r.size].reshape(r.shape)
            np.copyto(bins, r, casting="unsafe")
            np.take(self._table, bins, mode="clip", out=keep)
            return
        k = self._work[: r.size].reshape(r.shape)
        np.abs(r, out=k)
        np.sqrt(k, out=k)
        np.rint(k, out=k)
        np.multiply(k, k, out=k)
        np.subtract(r, k, out=k)
        np.abs(k, out=k)
        np.less_equal(k, self._width, out=keep)


Lifted = TypeVar("Lifted")


class _Screens(Generic[Lifted]):
    """Screens conservative for every block of reference points, whatever its extent.

    Parameters
    ----------
    spans, eps : the spans and tolerance screened for.
    partner_radius : bound on the norm of every partner point.
    reference_radius : the reference norm to build a screen for now, when the caller knows
        the reference's extent; None builds none until the first block.
    lift : the partners lifted for a screen (``_SpanScreen.lift_q`` of their points).

    A block no screen built so far bounds gets one built for the partners' radius plus its
    own, and the partners lifted for it; the last one built is kept, beside the first, for the
    blocks it also bounds. A screen built wider than a block needs only lets more pairs through
    to the exact test, so which screen a block gets changes its cost, never its hits; building
    one costs a lifting of the partners and a table, far less than screening a block.
    """

    def __init__(self, spans: np.ndarray, eps: float, partner_radius: float,
                 reference_radius: float | None, lift: Callable[[_SpanScreen], Lifted]) -> None:
        self._spans, self._eps, self._lift = spans, eps, lift
        self.partner_radius = float(partner_radius)
        # (reference radius, screen, partners lifted): the one built with the index, if any,
        # and the last one built for a block.
        self._built: list[tuple[float, _SpanScreen, Lifted]] = []
        self._keep_first = reference_radius is not None
        if reference_radius is not None:
            self._built.append(self._build(float(reference_radius)))

    def _build(self, reference_radius: float) -> tuple[float, _SpanScreen, Lifted]:
        screen = _SpanScreen(self._spans, self._eps, self.partner_radius + reference_radius)
        return reference_radius, screen, self._lift(screen)

    def get(self, radius: float) -> tuple[_SpanScreen, Lifted]:
        """A screen, and the partners lifted for it, valid for reference points of norm at
        most ``radius``."""
        for reach, screen, lifted in self._built:
            if radius <= reach:
                return screen, lifted
        built = self._build(float(radius))
        self._built[int(self._keep_first):] = [built]
        return built[1], built[2]


def _check_pair(name: str, distal: np.ndarray, tip: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A digit's distal-joint and tip positions, each (n, 3) and of one shape, or a ValueError."""
    distal = _check_points(f"{name} distal", distal)
    tip = _check_points(f"{name} tip", tip)
    if distal.shape != tip.shape:
        raise ValueError(f"{name} distal {distal.shape} and tip {tip.shape} differ")
    return distal, tip


def _check_points(name: str, a: np.ndarray) -> np.ndarray:
    """``a`` as a float array of shape (n, 3), or a ValueError naming ``name``."""
    a = np.asarray(a, dtype=float)
    if a.ndim != 2 or a.shape[1] != 3:
        raise ValueError(f"{name} must have shape (n, 3), got {a.shape}")
    return a


def _check_spans(spans: np.ndarray | None, default: np.ndarray, eps: float) -> np.ndarray:
    """The spans to use (``default`` when None), after checking them and ``eps``."""
    values = default if spans is None else np.atleast_1d(np.asarray(spans, dtype=float))
    if values.ndim != 1 or values.size == 0 or not np.all(np.isfinite(values)):
        raise ValueError(f"spans must be a non-empty 1-D array of finite values, got {spans!r}")
    if not (np.isfinite(eps) and eps > 0):
        raise ValueError(f"eps must be a positive finite tolerance, got {eps}")
    return values


def _near_span(d: np.ndarray, values: np.ndarray, eps: float) -> np.ndarray:
    """Whether ``|d - v| < eps`` for some of the sorted distinct spans ``values``, as the exact
    test evaluates it, from the two spans either side of each ``d``.

    For a fixed ``d`` the rounded difference ``d - v`` is monotone in ``v``, so a span further
    from ``d`` than its neighbour on the same side never passes where the neighbour fails: the
    survivors of a screen pay for the test against every span only when one of these two passes.
    NaN fails, as it does in the exact test.
    """
    i = np.searchsorted(values, d)
    top = values.size - 1
    lo = values[np.clip(i - 1, 0, top)]
    hi = values[np.minimum(i, top)]
    return (np.abs(d - lo) < eps) | (np.abs(d - hi) < eps)


def _max_norm(a: np.ndarray) -> float:
    """Largest finite row norm of ``a`` (n, 3), 0 when there is none: the screen's radius."""
    n = norm3(a)
    n = n[np.isfinite(n)]
    return float(n.max()) if n.size else 0.0

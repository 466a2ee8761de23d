"""The cells and the walk behind ``handpinch.detect.lateral``: which point pairs get screened.

Thumb points and index points are bucketed into small spatial cells (``cells``: a Morton order
cut into the largest octree nodes holding at most ``cap`` points, so dense regions get small
cells). For a thumb cell ``T`` and an index cell ``I`` whose bounding spheres have centres ``D``
apart and radii ``r_T, r_I``, every pair lies between ``D - r_T - r_I`` and ``D + r_T + r_I``
apart: only the few spans within ``eps`` of that interval can be hit (``SpanRange``), and the
cells' bounds on x and y rule out pairs the posture test would refuse.

Only masks are needed, so a pair is screened only while it could still change one: for some
span it may hit, its thumb configuration or its index segment is not yet detected there
(``walk``). Both sides start undetected and fill as the thumb cells go by, after which many
pairs are skipped unseen; what remains to screen are the pairs of the configurations and
segments never detected at a span, within the cells' bounds of that span's shell. Cells trade
the tightness of those bounds (small cells) against the per-cell work of numpy calls (few
cells); at Res 1 on LEAP and Shadow 256 thumb and 64 index points per cell did best.
"""

from __future__ import annotations

from collections.abc import Iterator
from dataclasses import dataclass

import numpy as np

from handpinch.detect._screen import _SpanScreen
from handpinch.detect.geometry import norm3

_STATS = {'I': 0, 'T': 0, 'Icols': 0, 'cols': 0}
_TILE = 1 << 16  # pairs per screened tile
_BITS = 12  # bits per coordinate of the Morton key


@dataclass(frozen=True)
class Cells:
    """Points bucketed into cells; cell ``c`` is ``order[starts[c] : starts[c] + sizes[c]]``."""

    order: np.ndarray  # point ids sorted by cell
    starts: np.ndarray
    sizes: np.ndarray
    centre: np.ndarray  # (C, 3) centre of the cell's bounding box
    radius: np.ndarray  # (C,) largest distance of a member from the centre
    lo: np.ndarray  # (C, 3) the members' smallest coordinates
    hi: np.ndarray  # (C, 3) and largest


def _morton(keys: np.ndarray) -> np.ndarray:
    """Interleaved bits of ``keys`` (n, D) quantised to ``_BITS`` bits over their box."""
    lo, hi = keys.min(axis=0), keys.max(axis=0)
    width = np.where(hi > lo, hi - lo, 1.0)
    q = np.clip(((keys - lo) / width * (1 << _BITS)).astype(np.int64), 0, (1 << _BITS) - 1)
    code = np.zeros(keys.shape[0], dtype=np.int64)
    dims = keys.shape[1]
    for b in range(_BITS):
        for d in range(dims):
            code |= ((q[:, d] >> b) & 1) << (b * dims + d)
    return code


def cells(points: np.ndarray, cap: int, keys: np.ndarray | None = None) -> Cells:
    """Bucket finite ``points`` (n, 3) into octree cells of at most ``cap`` members.

    ``keys`` (n, D), default the points, are the coordinates the tree splits: the index side
    adds its segments' x range, so that a cell's members share a posture too.
    """
    keys = points if keys is None else keys
    n = points.shape[0]
    if n == 0:
        empty = np.zeros(0, dtype=np.intp)
        return Cells(empty, empty, empty, np.zeros((0, 3)), np.zeros(0), np.zeros((0, 3)), np.zeros((0, 3)))
    dims = keys.shape[1]
    code = _morton(keys)
    order = np.argsort(code, kind="stable")
    code = code[order]
    free = np.ones(n, dtype=bool)
    starts: list[np.ndarray] = []
    sizes: list[np.ndarray] = []
    for level in range(_BITS + 1):
        idx = np.flatnonzero(free)
        if idx.size == 0:
            break
        node = code[idx] >> (dims * (_BITS - level))
        first = np.flatnonzero(np.concatenate(([True], node[1:] != node[:-1])))
        count = np.diff(np.append(first, idx.size))
        small = count <= cap if level < _BITS else np.ones(first.size, dtype=bool)
        # A node is a run of consecutive sorted positions, wholly free or wholly taken.
        starts.append(idx[first[small]])
        sizes.append(count[small])
        free[idx[np.repeat(small, count)]] = False
    s, z = np.concatenate(starts), np.concatenate(sizes)
    by = np.argsort(s, kind="stable")
    s, z = s[by], z[by]
    p = points[order]
    lo, hi = np.minimum.reduceat(p, s, axis=0), np.maximum.reduceat(p, s, axis=0)
    centre = (lo + hi) / 2
    radius = np.maximum.reduceat(norm3(p - np.repeat(centre, z, axis=0)), s)
    return Cells(order, s, z, centre, radius, lo, hi)


def members(starts: np.ndarray, sizes: np.ndarray) -> np.ndarray:
    """Positions ``starts[c] .. starts[c] + sizes[c] - 1`` of every cell ``c``, concatenated."""
    total = int(sizes.sum())
    offsets = np.repeat(starts - (np.cumsum(sizes) - sizes), sizes)
    return np.arange(total) + offsets


@dataclass(frozen=True)
class IndexCells:
    """One phalanx's finite sample points in cells, with per-column data in cell order."""

    cells: Cells
    ids: np.ndarray  # flat point id ``u * n_s + j`` of each sorted column
    points: np.ndarray  # (m, 3) its position
    seg: np.ndarray  # its distinct segment
    x_lo: np.ndarray  # its segment's x range
    x_hi: np.ndarray
    x_lo_min: np.ndarray  # per cell, the members' segments' x range, and lowest y
    x_hi_max: np.ndarray
    y_min: np.ndarray


def index_cells(flat: np.ndarray, finite: np.ndarray, x_lo: np.ndarray, x_hi: np.ndarray, n_s: int,
                cap: int) -> IndexCells:
    """Cells of a phalanx's finite sample points ``flat`` (U * n_s, 3); ``x_lo, x_hi`` per segment."""
    ids = np.flatnonzero(finite)
    seg = ids // n_s
    keys = np.column_stack([flat[ids], x_lo[seg], x_hi[seg]])
    c = cells(flat[ids], cap, keys)
    ids, seg = ids[c.order], seg[c.order]
    lo, hi = x_lo[seg], x_hi[seg]
    if ids.size:
        lo_min, hi_max = np.minimum.reduceat(lo, c.starts), np.maximum.reduceat(hi, c.starts)
    else:
        lo_min = hi_max = np.zeros(0)
    return IndexCells(c, ids, flat[ids], seg, lo, hi, lo_min, hi_max, c.lo[:, 1])


class SpanRange:
    """Sorted span positions ``[first, last)`` that a pair between ``near`` and ``far`` apart may hit.

    A hit needs ``| |p - q| - d | < eps``; the slack covers the rounding of the distances the
    bounds and the exact test compute (relative 1e-9, far above a few units in the last place).
    Evenly spaced spans (the paper's) are found by arithmetic, rounded outwards, which may add a
    span whose distance is within a millionth of a step of the bounds: a wider range only costs
    work, never a hit.
    """

    def __init__(self, values: np.ndarray, eps: float) -> None:
        self.values = values
        self._base = float(values[0])
        self._step = float(values[1] - values[0]) if values.size > 1 else 0.0
        grid = self._base + np.arange(values.size) * self._step
        self._even = self._step > 0 and bool(np.all(np.abs(values - grid) <= 1e-9 * self._step))
        self._eps = eps * (1 + 1e-9) + 1e-300
        self._top = float(np.abs(values).max(initial=0.0))

    def __call__(self, near: np.ndarray, far: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        slack = self._eps + 1e-9 * (np.abs(far) + self._top)
        lo, hi = near - slack, far + slack
        if not self._even:
            return np.searchsorted(self.values, lo, side="left"), np.searchsorted(self.values, hi, side="right")
        n = self.values.size
        with np.errstate(invalid="ignore"):
            first = np.clip(np.ceil((lo - self._base) / self._step - 1e-6), 0, n).astype(np.intp)
            last = np.clip(np.floor((hi - self._base) / self._step + 1e-6) + 1, 0, n).astype(np.intp)
        return first, last


class WalkState:
    """What the walk may skip: the detections so far, by sorted span position.

    ``open[c, s]`` counts the columns of index cell ``c`` whose segment is undetected at span
    ``s``, so that a cell with none is passed over without looking at its columns.
    """

    def __init__(self, n: int, ic: IndexCells, spans: int, n_s: int) -> None:
        self.thumb = np.zeros((spans, n), dtype=bool)  # thumb configurations detected
        self.index = np.zeros((spans, int(ic.seg.max(initial=-1)) + 1), dtype=bool)  # segments detected
        cell_of = np.repeat(np.arange(ic.cells.sizes.size), ic.cells.sizes)
        self.open = np.repeat(ic.cells.sizes[:, None], spans, axis=1).astype(np.int32)
        # Each segment's columns' cells, -1 where a sample point is not finite.
        self._cells_of_seg = np.full((self.index.shape[1], n_s), -1, dtype=np.intp)
        self._cells_of_seg[ic.seg, ic.ids % n_s] = cell_of

    def detect(self, si: np.ndarray, owner: np.ndarray, u: np.ndarray) -> None:
        """Record hits at spans ``si`` of thumb configurations ``owner`` and segments ``u``."""
        self.thumb[si, owner] = True
        new = ~self.index[si, u]
        if new.any():
            key = np.unique(si[new] * self.index.shape[1] + u[new])
            s_new, u_new = key // self.index.shape[1], key % self.index.shape[1]
            self.index[s_new, u_new] = True
            cells = self._cells_of_seg[u_new]
            real = cells >= 0
            np.subtract.at(self.open, (cells[real], np.broadcast_to(s_new[:, None], cells.shape)[real]), 1)


@dataclass(frozen=True)
class Side:
    """What ``walk`` screens: the thumb rows (sorted by cell) and one phalanx's columns."""

    rows: np.ndarray  # (n, 3) thumb sample points, cell by cell
    lifted_p: np.ndarray  # (n, 5) lifted for ``screen``
    tcells: Cells  # their cells (a cell's rows are a range)
    owner: np.ndarray  # (n,) each row's thumb configuration
    ic: IndexCells
    lifted_q: np.ndarray  # (m, 5) the columns in cell order, lifted for ``screen``
    screen: _SpanScreen


Hits = Iterator[tuple[np.ndarray, np.ndarray, np.ndarray]]


def walk(side: Side, spans: SpanRange, eps: float, state: WalkState | None) -> Hits:
    """Yield ``(row_ids, segment_ids, sorted_span_positions)`` of the hits of ``side``, recording
    them in ``state``.

    Per thumb cell, the index cells its bounds and posture allow. With a ``state``, a column is
    screened against every row of the thumb cell while its segment is undetected at a span its
    cell may hit (index pass), and else, per span, only against the rows whose configuration is
    undetected there (thumb pass); a pair neither pass screens has both sides detected at every
    span it may hit, so it cannot change a mask.
    """
    t_cells, ic, values = side.tcells, side.ic, spans.values
    c = ic.cells
    if c.starts.size == 0:
        return
    for t in range(t_cells.starts.size):
        r0 = int(t_cells.starts[t])
        r_ids = np.arange(r0, r0 + int(t_cells.sizes[t]))
        x0, x1, y1 = t_cells.lo[t, 0], t_cells.hi[t, 0], t_cells.hi[t, 1]
        ok = np.flatnonzero((ic.x_lo_min <= x1) & (ic.x_hi_max >= x0) & (ic.y_min <= y1))
        gap = norm3(c.centre[ok] - t_cells.centre[t])
        reach = t_cells.radius[t] + c.radius[ok]
        first, last = spans(gap - reach, gap + reach)
        live = last > first
        ok, first, last = ok[live], first[live], last[live]
        if ok.size == 0:
            continue
        if state is None:
            yield from _pairs(side, r_ids, members(c.starts[ok], c.sizes[ok]), values, eps)
            continue
        width = int((last - first).max())
        open_cell = np.zeros(ok.size, dtype=bool)
        for k in range(width):
            at = first + k
            inside = at < last
            open_cell[inside] |= state.open[ok[inside], at[inside]] > 0
        rest_pos = rest_f = rest_l = np.zeros(0, dtype=np.intp)
        if open_cell.any():
            # Index pass: in cells with an undetected column, the columns undetected at a span
            # their cell may hit, against every row.
            sizes = c.sizes[ok[open_cell]]
            pos = members(c.starts[ok[open_cell]], sizes)
            f, la = np.repeat(first[open_cell], sizes), np.repeat(last[open_cell], sizes)
            col_open = np.zeros(pos.size, dtype=bool)
            seg = ic.seg[pos]
            for k in range(width):
                at = f + k
                inside = at < la
                col_open[inside] |= ~state.index[at[inside], seg[inside]]
            yield from _pairs(side, r_ids, pos[col_open], values, eps, state)
            rest_pos, rest_f, rest_l = pos[~col_open], f[~col_open], la[~col_open]
        # Thumb pass: the other columns, per span, against the rows still undetected there.
        owners = side.owner[r_ids]
        shut, f_shut, l_shut = ok[~open_cell], first[~open_cell], last[~open_cell]
        for s in range(int(first.min()), int(last.max())):
            open_t = r_ids[~state.thumb[s, owners]]
            if open_t.size == 0:
                continue
            at = shut[(f_shut <= s) & (s < l_shut)]
            pos = members(c.starts[at], c.sizes[at])
            if rest_pos.size:
                pos = np.concatenate([pos, rest_pos[(rest_f <= s) & (s < rest_l)]])
            if pos.size:
                yield from _pairs(side, open_t, pos, values, eps, state)


def _pairs(side: Side, r_ids: np.ndarray, pos: np.ndarray, values: np.ndarray, eps: float,
           state: WalkState | None = None) -> Hits:
    """Screen rows ``r_ids`` against sorted columns ``pos``, then the exact test; record hits."""
    if r_ids.size == 0 or pos.size == 0:
        return
    # Tiles of at most _TILE pairs: in cache, and one BLAS thread (see _SpanScreen.prefix).
    cols = int(np.clip(_TILE // r_ids.size, 256, 8192))
    pi, qi = side.screen.prefix(side.lifted_p[r_ids], side.lifted_q[pos].T, pos.size, cols)
    if pi.size == 0:
        return
    pid, col = r_ids[pi], pos[qi]
    p_lat, p_lai = side.rows[pid], side.ic.points[col]
    # The contract's test, with the reference's expressions.
    dist = norm3(p_lat - p_lai)
    posture = (p_lat[:, 1] >= p_lai[:, 1]) & ((side.ic.x_lo[col] <= p_lat[:, 0]) & (p_lat[:, 0] <= side.ic.x_hi[col]))
    hit, si = np.nonzero((np.abs(dist[:, None] - values) < eps) & posture[:, None])
    if hit.size == 0:
        return
    u = side.ic.seg[col[hit]]
    if state is not None:
        state.detect(si, side.owner[pid[hit]], u)
    yield pid[hit], u, si

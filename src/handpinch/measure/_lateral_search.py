"""The node pass of the converged lateral search: every partner grid node against a chunk of
samples, screened cheaply, then proven exactly or excluded per cell on the lateral polygon."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ._lateral_polygon import Segs, norm

_SCREEN = 1 << 19  # row x node pairs screened at once (a few 4 MB arrays)
_PAIRS = 1 << 12  # pairs per call of the compiled node pass (a row's pairs are never split)
_FIRST = 1024  # nodes in the first chunk; each next chunk is twice as wide


def span_grid(spans: np.ndarray) -> tuple[bool, float]:
    """Whether the spans are evenly spaced (``open_pairs`` then locates them by arithmetic), and
    the step."""
    step = float(spans[1] - spans[0]) if spans.size > 1 else 0.0
    return bool(step > 0 and np.allclose(np.diff(spans), step, rtol=1e-9, atol=0.0)), step


def open_pairs(open_: np.ndarray, ii: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                spans: np.ndarray) -> np.ndarray:
    """Per pair: may an open span of its row ``ii`` lie in ``[lo, hi]``? Evenly spaced spans are
    located by arithmetic (with 1e-7 of a step to spare, so never fewer), others by a search."""
    cs = np.concatenate([np.zeros((open_.shape[0], 1), dtype=np.int32),
                         np.cumsum(open_, axis=1, dtype=np.int32)], axis=1)
    even, step = span_grid(spans)
    if even:
        with np.errstate(invalid="ignore"):
            a = np.clip(np.ceil((lo - spans[0]) / step - 1e-7), 0, spans.size).astype(np.intp)
            b = np.clip(np.floor((hi - spans[0]) / step + 1e-7) + 1, 0, spans.size).astype(np.intp)
    else:
        a = np.searchsorted(spans, lo, side="left")
        b = np.searchsorted(spans, hi, side="right")
    return cs[ii, b] > cs[ii, a]


@dataclass
class Open:
    """The search state of one chunk of rows against one phalanx, per row and span."""

    proven: np.ndarray  # (r, S)
    possible: np.ndarray  # (r, S)
    q: np.ndarray  # (r, S, kB) the proof's partner configuration
    s: np.ndarray  # (r, S, 2) its segment parameters
    seed_score: np.ndarray  # (r, S, n) the best starts for the refinement, lowest first
    seed_q: np.ndarray  # (r, S, n, kB)
    seed_s: np.ndarray  # (r, S, n, 2)
    provable: np.ndarray  # (r,) False where no partner configuration can pass ``prove``
    cap: int  # cells the relaxed test keeps recorded per span at most (0: none)
    count: np.ndarray  # (r, S) cells recorded
    cells: list[tuple[np.ndarray, np.ndarray, np.ndarray]]  # (row, span, node) of those cells

    @classmethod
    def empty(cls, r: int, s: int, kb: int, starts: int, exclude: bool,
              provable: np.ndarray | None = None, cap: int = 0) -> Open:
        return cls(np.zeros((r, s), dtype=bool), np.full((r, s), not exclude),
                   np.full((r, s, kb), np.nan), np.full((r, s, 2), np.nan),
                   np.full((r, s, starts), np.inf), np.zeros((r, s, starts, kb)),
                   np.zeros((r, s, starts, 2)), np.ones(r, dtype=bool) if provable is None else provable,
                   cap if exclude else 0, np.zeros((r, s), dtype=np.int32), [])

    def unproven(self) -> np.ndarray:
        """(r, S) spans a proof may still close."""
        return ~self.proven & self.provable[:, None]

    def relaxing(self) -> np.ndarray:
        """(r, S) spans the relaxed test still runs for: not yet possible, or possible but open
        with at most ``cap`` cells kept so far (all of them are recorded for the subdivision)."""
        if self.cap == 0:
            return ~self.possible
        return ~self.possible | (self.unproven() & (self.count <= self.cap))

    def recorded(self) -> np.ndarray:
        """(r, S) open spans whose every kept cell is recorded. Rows no proof can pass are left
        out: halving their cells would tighten the upper bound but save no solver start."""
        return self.possible & self.unproven() & (self.count <= self.cap) & (self.cap > 0)


@dataclass(frozen=True)
class Problem:
    """One phalanx of one group of rows: the segments, the partner's nodes and the tolerances."""

    rows_thumb: bool
    spans: np.ndarray  # (S,) sorted
    nodes: Segs  # distinct partner segments
    node_q: np.ndarray  # (U, kB) a configuration giving each
    rho: float  # covering bound on partner point motion within a cell
    exclude: bool  # the seeds cover the box (a product grid)
    tol: float
    shrink: float
    provable: bool = True  # False: the partner's segment can never pass ``prove`` (see ``lateral``)

    @functools.cached_property
    def grid(self) -> tuple[bool, float]:
        """``span_grid`` of the spans, read by every batch of the node pass."""
        return span_grid(self.spans)


def scan(problem: Problem, rows: Segs, state: Open) -> None:
    """Every node against every row: proofs at nodes, exclusions per cell, starts for refinement."""
    p = problem
    n_nodes = p.nodes.p0.shape[0]
    mid_r, half_r, *box_r = rows.screen()
    mid_g, half_g, *box_g = p.nodes.screen()
    # A stride through the nodes finds proofs early, so later chunks screen fewer open spans.
    order = np.random.default_rng(0).permutation(n_nodes)
    # Node chunks have fixed bounds, growing geometrically, and rows are split at row
    # boundaries only: each row meets the same nodes in the same order whatever the other rows
    # of the call, so its answer does not depend on them.
    start, width = 0, _FIRST
    while start < n_nodes:
        nid = order[start:start + width]
        start += width
        width *= 2
        # A node proves a span near 0 only by touching within contact_tol; such spans are left
        # to the refinement, which starts from the nodes other spans bring in.
        open_e = state.unproven() & (p.spans > 10.0 * p.tol)
        open_r = state.relaxing()
        live = np.flatnonzero(open_e.any(axis=1) | open_r.any(axis=1))
        if live.size == 0:
            break
        per = max(1, _SCREEN // nid.size)
        for r0 in range(0, live.size, per):
            _chunk(p, rows, state, live[r0:r0 + per], nid, (mid_r, half_r, box_r), (mid_g, half_g, box_g),
                   open_e, open_r)


def _chunk(p: Problem, rows: Segs, state: Open, live: np.ndarray, nid: np.ndarray, screen_r, screen_g,
           open_e: np.ndarray, open_r: np.ndarray) -> None:
    """Rows ``live`` against nodes ``nid``: the cheap screen, then the polygons of the pairs left."""
    (mid_r, half_r, box_r), (mid_g, half_g, box_g) = screen_r, screen_g
    relax = p.rho + p.tol
    # x ranges and y extremes first: the distances only of the pairs they leave. The exact screen
    # only for rows with a span to prove, the relaxed one only for rows with one to make possible.
    need_e = open_e[live].any(axis=1)
    ok = slab_screen(p, box_r, box_g, live, need_e, nid, 0.0)
    loose = p.exclude and bool(open_r[live].any())
    if loose:
        ok_r = slab_screen(p, box_r, box_g, live, open_r[live].any(axis=1), nid, relax)
        li, jj = np.nonzero(ok | ok_r)
    else:
        li, jj = np.nonzero(ok)
    ii = live[li]
    uu = nid[jj]
    dist = norm(mid_r[ii] - mid_g[uu])
    reach = half_r[ii] + half_g[uu]
    cand = ok[li, jj] & open_pairs(open_e, ii, dist - reach - p.tol, dist + reach + p.tol, p.spans)
    if loose:
        cand |= ok_r[li, jj] & open_pairs(open_r, ii, dist - reach - relax, dist + reach + relax, p.spans)
    ii, uu = ii[cand], uu[cand]
    b0 = 0
    while b0 < ii.size:  # batches end at row boundaries (ii is sorted)
        b1 = min(b0 + _PAIRS, ii.size)
        if b1 < ii.size:
            b1 = int(np.searchsorted(ii, ii[b1], side="left"))
            if b1 <= b0:
                b1 = int(np.searchsorted(ii, ii[b0], side="right"))
        _pairs(p, rows, state, ii[b0:b1], uu[b0:b1])
        b0 = b1


def slab_screen(p: Problem, box_r, box_g, live: np.ndarray, need: np.ndarray, nid: np.ndarray,
                 relax: float) -> np.ndarray:
    """(live, nid) pairs whose x ranges overlap and whose y extremes allow the y condition, both
    relaxed by ``relax``; rows not ``need``-ed are all False."""
    ok = np.zeros((live.size, nid.size), dtype=bool)
    sel = live[need]
    if sel.size == 0:
        return ok
    rb = [v[sel, None] for v in box_r]
    gb = [v[None, nid] for v in box_g]
    (txlo, txhi, _, tyhi), (ixlo, ixhi, iylo, _) = (rb, gb) if p.rows_thumb else (gb, rb)
    ok[need] = (txhi >= ixlo - relax) & (txlo <= ixhi + relax) & (tyhi >= iylo - relax)
    return ok


def _pairs(p: Problem, rows: Segs, state: Open, ii: np.ndarray, uu: np.ndarray) -> None:
    """Exact intervals of the pairs that may prove an open span, relaxed ones of those that may
    make an open span possible: proofs, exclusions and starts for the refinement
    (``_lateral_nodes.node_pass``, compiled)."""
    from ._lateral_nodes import node_pass

    even, step = p.grid
    rec = np.zeros((p.spans.size, ii.size), dtype=bool)
    c = np.ascontiguousarray
    node_pass(c(rows.p0), c(rows.u), c(p.nodes.p0), c(p.nodes.u), p.rows_thumb, c(ii), c(uu), p.spans,
              even, step, p.tol, p.shrink, p.rho, p.exclude, c(p.node_q), state.proven, state.possible,
              state.q, state.s, state.seed_score, state.seed_q, state.seed_s, state.provable, state.count,
              state.cap, rec)
    for s, hit in enumerate(rec):
        j = np.flatnonzero(hit)
        if j.size:
            state.cells.append((ii[j], np.full(j.size, s), uu[j]))

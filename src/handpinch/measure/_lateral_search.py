"""The node pass of the converged lateral search: every partner grid node against a chunk of
samples, screened cheaply, then proven exactly or excluded per cell on the lateral polygon."""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ._lateral_polygon import Segs
from ._lateral_tree import LEAF, Tree, build, gather

_SCREEN = 1 << 19  # row x node pairs screened at once (a few 4 MB arrays)
_PAIRS = 1 << 12  # pairs per call of the compiled node pass (a row's pairs are never split)
_FIRST = 1024  # nodes in the first chunk; each next chunk is twice as wide
_WALKS = 1 << 26  # bytes of leaves kept per call of ``scan`` (``_walks``)
# When the screen prunes by a tree (``_candidates``), and the tree's leaves.
TREE_MIN, TREE_WORTH, TREE_LEAF = 4 * LEAF, 1.0, LEAF
# What the compiled screen reads for "no tree": no groups (``child``, ``bound``, ``leaf``, ``slack``).
_NO_TREE = (np.zeros((0, 2), dtype=np.int64), np.zeros((0, 8)), np.zeros(0, dtype=np.int64), np.float64(0.0))


def span_grid(spans: np.ndarray) -> tuple[bool, float]:
    """Whether the spans are evenly spaced (the compiled screen and node pass then locate a
    distance among them by arithmetic), and the step."""
    step = float(spans[1] - spans[0]) if spans.size > 1 else 0.0
    return bool(step > 0 and np.allclose(np.diff(spans), step, rtol=1e-9, atol=0.0)), step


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

    @functools.cached_property
    def visits(self) -> tuple[np.ndarray, ...]:
        """The screen's view of the nodes, made once: midpoints, half lengths and (4, U) x and y
        ranges, and the order the node pass visits them in (a fixed stride through them finds
        proofs early, so later chunks screen fewer open spans)."""
        mid, half, *xy = self.nodes.screen()
        box = np.stack(xy)  # (4, U): x low, x high, y low, y high
        order = np.random.default_rng(0).permutation(mid.shape[0])
        return mid, half, box, order

    @functools.cached_property
    def tree(self) -> Tree | None:
        """The screen's ``_lateral_tree`` over the nodes (None below ``TREE_MIN`` nodes)."""
        return build(self.nodes, TREE_LEAF) if self.nodes.p0.shape[0] >= TREE_MIN else None

    @functools.cached_property
    def chunks(self) -> list[tuple[np.ndarray, tuple[np.ndarray, ...]]]:
        """The node chunks, fixed per problem (``_FIRST`` nodes, each next twice as wide), each
        with what the compiled screen reads of it: with the tree (a chunk whose nodes outnumber
        the tree's groups ``TREE_WORTH`` times) its nodes grouped by leaf, so a sample meets the
        nodes of the leaves it marks without a look at the others."""
        mid, half, box, order = self.visits
        t = self.tree
        view = gather(mid, half, box)
        out: list[tuple[np.ndarray, tuple[np.ndarray, ...]]] = []
        start, width = 0, _FIRST
        while start < order.size:
            nid = order[start:start + width]
            start, width = start + width, 2 * width
            if t is not None and nid.size >= TREE_WORTH * t.child.shape[0]:
                of = t.member_leaf[nid]
                at = np.argsort(of, kind="stable")  # by leaf, in visiting order within one
                runs = np.searchsorted(of[at], np.arange(t.leaves + 1))
                out.append((nid, (view[nid[at]], runs, at, t.child, t.bound, t.leaf, np.float64(t.slack))))
            else:
                out.append((nid, (view[nid], np.array([0, nid.size]), np.arange(nid.size), *_NO_TREE)))
        return out


def scan(problem: Problem, rows: Segs, state: Open) -> None:
    """Every node against every row: proofs at nodes, exclusions per cell, starts for refinement."""
    p = problem
    mid_r, half_r, *xy_r = rows.screen()
    box_r = np.stack(xy_r)  # (4, n): x low, x high, y low, y high
    mid_g, half_g, box_g, _ = p.visits
    walks = _walks(p, rows.p0.shape[0])
    # Node chunks have fixed bounds, growing geometrically, and rows are split at row
    # boundaries only: each row meets the same nodes in the same order whatever the other rows
    # of the call, so its answer does not depend on them.
    for nid, view in p.chunks:
        # A node proves a span near 0 only by touching within contact_tol; such spans are left
        # to the refinement, which starts from the nodes other spans bring in.
        open_e = state.unproven() & (p.spans > 10.0 * p.tol)
        open_r = state.relaxing()
        live = np.flatnonzero(open_e.any(axis=1) | open_r.any(axis=1))
        if live.size == 0:
            break
        per = max(1, _SCREEN // nid.size)
        for r0 in range(0, live.size, per):
            _chunk(p, rows, state, live[r0:r0 + per], nid, (mid_r, half_r, box_r, walks),
                   (mid_g, half_g, box_g, view), open_e, open_r)


def _walks(p: Problem, n: int) -> tuple[np.ndarray, ...]:
    """Each row's last walk of the tree: the open spans it walked for (to prove, to relax) and
    the leaves it marked (``n_marks`` -1: none yet). The same open spans mark the same leaves, so
    a row walks again only when its spans changed: late in a pass, chunk after chunk, they
    seldom do. Left out (every chunk walks) when the leaves would take more than ``_WALKS``
    bytes."""
    leaves = 0 if p.tree is None else p.tree.leaves
    if leaves == 0 or n * leaves * 4 > _WALKS:
        leaves = n = 0
    s = p.spans.size
    return (np.zeros((n, s), dtype=bool), np.zeros((n, s), dtype=bool), np.empty((n, leaves), dtype=np.int32),
            np.full(n, -1, dtype=np.int64))


def _chunk(p: Problem, rows: Segs, state: Open, live: np.ndarray, nid: np.ndarray, screen_r, screen_g,
           open_e: np.ndarray, open_r: np.ndarray) -> None:
    """Rows ``live`` against nodes ``nid``: the cheap screen, then the polygons of the pairs left."""
    ii, uu = _candidates(p, live, nid, screen_r, screen_g, open_e, open_r)
    b0 = 0
    while b0 < ii.size:  # batches end at row boundaries (ii is sorted)
        b1 = min(b0 + _PAIRS, ii.size)
        if b1 < ii.size:
            b1 = int(np.searchsorted(ii, ii[b1], side="left"))
            if b1 <= b0:
                b1 = int(np.searchsorted(ii, ii[b0], side="right"))
        _pairs(p, rows, state, ii[b0:b1], uu[b0:b1])
        b0 = b1


def _candidates(p: Problem, live: np.ndarray, nid: np.ndarray, screen_r, screen_g, open_e: np.ndarray,
                open_r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(row, node) pairs of ``live`` x ``nid`` that pass the screen (``_lateral_screen.screen_pairs``,
    compiled): x ranges and y extremes first, then the midpoint distances against the spans open
    at the row, exactly for the spans to prove, relaxed for those to make possible."""
    from ._lateral_screen import screen_pairs

    (mid_r, half_r, box_r, walks), (_, _, _, (gx, runs, at, child, bound, leaf, slack)) = screen_r, screen_g
    out_i = np.empty(live.size * nid.size, dtype=np.intp)
    out_u = np.empty_like(out_i)
    even, step = p.grid
    c = np.ascontiguousarray
    walked_e, walked_r, marks, n_marks = walks
    n = screen_pairs(c(live), c(nid), gx, runs, at, mid_r, half_r, box_r, p.rows_thumb, c(open_e), c(open_r),
                     p.exclude, p.spans, even, step, p.tol, p.rho + p.tol, child, bound, leaf, slack, walked_e,
                     walked_r, marks, n_marks, out_i, out_u)
    return out_i[:n], out_u[:n]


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

"""Converged tip pinch: for each sample of one digit, a partner configuration in the partner's
continuous joint box that forms a tip pinch at each span, or a proof that none can.

Thumb ``t`` and finger ``f`` form a tip pinch at span ``s`` when (``handpinch.detect.tip``, with
the distance exactly ``s`` instead of within eps)::

    p_et.y >= p_ef.y,   p_ef.z >= p_et.z,   1 - |v_t . v_f| > 0,   |p_et - p_ef| = s

The partner's grid seeds three searches, all vectorised over samples and grid nodes:

* ``s > 0``: an edge of the grid (two nodes adjacent along one joint axis) whose ends both meet
  the y/z conditions and across which ``|p_et - p_ef| - s`` changes sign is searched for the
  crossing by regula falsi; where no edge does (the feasible part of the shell is small),
  Levenberg-Marquardt on the distance and hinge terms of the posture, started from the nodes
  with the smallest residual, one start at a time until one succeeds.
* ``s = 0``: Levenberg-Marquardt on ``p_eB(q) - p_eA`` from the nearest grid tips.
* the upper bound: a grid cell (the box points within ``h_j / 2`` of a node per joint) can hold a
  partner only if its node is within the Lipschitz radius of the shell and of the posture
  half-spaces; a sample with no such cell is excluded. A (sample, span) pair no edge proves, whose
  shell the screen met in few cells, has those cells halved (``cells.refine_cells``) with the
  same test at the halved widths before any solver start; a pair they all fail is excluded.

On a grid of ``_TILED`` nodes or more (and without per-row bounds) the screen works on a grid
``2^k`` times smaller: edges and starts come from the grid of every other joint value (its edges
are pairs of fine edges), and the upper bound screens the first node of each block of ``2^k``
fine nodes, visiting the block's other nodes only where its radius leaves a span undecided, so
the exclusions are those of screening every node. Shells holding few fine nodes, which the
coarse grid misses, get the fine edges from their nodes (a k-d tree of the fine tips) and a
fine start.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np
from scipy.spatial import cKDTree

from ..detect.geometry import unit_directions
from ..errors import OptionError
from ._tip_parts import (
    Problem,
    Spans,
    bisect,
    holds,
    partner_grid,
    refine,
    row_bounds,
    tiles,
    touch,
)
from ._tip_screen import (
    ball_edges,
    bracket,
    exclude,
    gaps,
    possible_tiled,
    solver_starts,
    span_counts,
)
from .chain import ChainModel
from .search import SpanSearch

__all__ = ["search_tip"]

_WORK_BYTES = 64 * 2**20  # work arrays per chunk of samples
# Sample-node pairs per chunk of the screen. With the screen compiled per sample the chunk only
# sets how often numpy's glue runs: on LEAP's index samples against the thumb 2**16 took 10 %
# less than 2**15 (four samples a chunk) and 2**17 no less.
_PAIRS = 2**16
# Samples per block: candidates are bisected and refined block by block, so larger blocks pay
# the solver's per-call work less often (LEAP, 8,000 thumb samples: 4,096 about 5 % less CPU
# than 1,024).
_BLOCK = 4096
# After the best start of a (sample, span), a start whose ranking residual is above this
# fraction of the seeding grid's Lipschitz radius is not tried: such starts were most of the
# solver's work, and on the Shadow hand's thumb against its index grid none of the successful
# starts had a residual above a fifth of the radius. The best start is always tried.
_LIMIT = 0.15
# Partner grids of at least this many nodes are screened by blocks (``_tip_parts.Tiles``).
_TILED = 64
# The pairs (sample, span) still open after the grid edges have their kept cells halved
# ``_DEPTH`` times (``cells.refine_cells``) before any solver start; a pair the halving empties
# is excluded and gets no start. Only pairs with at most ``_MOST`` candidate blocks of tiles and
# ``_CELLS`` kept cells are refined: a solver start costs about 40 us, a refined cell about
# 1 us per child (16 or 32 per level), so larger pairs cost more to refine than to solve
# (measured on the Shadow hand, thumb against index, every 4th sample: 2.24 s CPU before and
# after, possible pairs 32,426 -> 30,689). ``_CAP`` bounds the cells of one kept cell at a level;
# ``_DEPTH = 0`` turns the exclusion off.
_DEPTH, _CAP, _MOST, _CELLS, _FEW = 2, 1024, 32, 32, 4
# How a (span, sample) was proven, in ``extra["method"]``.
NONE, EDGE, REFINED, TOUCH, HINT = 0, 1, 2, 3, 4


def search_tip(sample_q: np.ndarray, sample: ChainModel, partner: ChainModel, seed_q: np.ndarray,
               spans: np.ndarray, *, sample_is_thumb: bool, contact_tol: float,
               partner_lower: np.ndarray | None = None, partner_upper: np.ndarray | None = None,
               progress: Callable[[int], None] | None = None, seeds: int = 4,
               hint_q: np.ndarray | None = None) -> SpanSearch:
    """Tip pinches of each sample of ``sample`` with some configuration of ``partner``, per span.

    Each sample is answered on its own: the search run on consecutive slices of ``sample_q``
    (with the matching rows of the per-row bounds) returns, joined, the same arrays to the last
    bit as one run on all of them, so the samples may be split across processes.

    What is proven. ``proven[i, n]`` holds only if ``partner_q[i, n]`` lies in the partner's box
    and in the row's bounds, and there (as evaluated in float64, by the same expressions as
    ``handpinch.detect.tip``) ``p_et.y >= p_ef.y``, ``p_ef.z >= p_et.z``, ``1 - |v_t . v_f| > 0``
    and ``| |p_et - p_ef| - s | <= contact_tol`` (at span 0 only the distance and the non-parallel
    test: touching tips meet the y/z conditions with equality, to within ``contact_tol``). A
    grid-edge detection is a point of a grid edge across which the distance crosses ``s``
    (intermediate value theorem), found by regula falsi to within ``contact_tol / 4``.

    What is excluded. ``possible[i, n]`` is False only if no configuration of the box within the
    row's bounds is within ``contact_tol`` of span ``s`` while meeting the y/z conditions: every box
    point ``q`` lies in the cell of a node ``c`` (``|q_j - c_j| <= h_j / 2``), where the partner's
    tip is within ``rho = sum_j L_j h_j / 2`` of its node's (``L = partner.point_lipschitz``), so
    a cell whose node misses the shell or a posture half-space by more than ``rho`` (plus
    ``contact_tol`` and the rounding of the screen) holds no partner. The non-parallel condition
    is not used to exclude.

    Parameters
    ----------
    sample_q : (N, kA) configurations of ``sample``.
    sample, partner : the two digits; one is the thumb (``sample_is_thumb`` says which).
    seed_q : (M, kB) the partner's grid (``grid_samples(JointGrid...).angles``), a full Cartesian
        product; it only seeds the search and sizes the cells of the upper bound.
    spans : (S,) spans in model units, >= 0.
    contact_tol : model units; the distance must be within it of the span.
    partner_lower, partner_upper : (N, kB) per-row partner bounds inside its box (pinned shared
        drivers), or None. Grid edges outside them are not used; the solvers get them as bounds.
    progress : called with the number of samples done.
    seeds : starts per sample and span for the solvers.
    hint_q : (S, N, kB) partner configurations to try first (e.g. ``partner_q`` of a search on a
        coarser grid, so refining the grid never loses a detection), NaN where none.

    Returns
    -------
    SpanSearch
    """
    sample_q = np.atleast_2d(np.asarray(sample_q, dtype=float))
    spans = np.asarray(spans, dtype=float).reshape(-1)
    if not np.all(np.isfinite(spans)) or np.any(spans < 0):
        raise OptionError("spans", f"spans must be finite and >= 0, got {spans}")
    if not contact_tol > 0:
        raise OptionError("contact_tol", f"must be positive, got {contact_tol}")
    if seeds < 1:
        raise OptionError("seeds", f"need at least one start per sample, got {seeds}")
    n, k = sample_q.shape[0], partner.dof
    lower = row_bounds("partner_lower", partner.lower if partner_lower is None else partner_lower, (n, k))
    upper = row_bounds("partner_upper", partner.upper if partner_upper is None else partner_upper, (n, k))
    lower, upper = np.maximum(lower, partner.lower), np.minimum(upper, partner.upper)
    if hint_q is not None:
        hint_q = row_bounds("hint_q", hint_q, (spans.size, n, k))
    pos = sample.positions(sample_q, (sample.distal, sample.tip))
    pb = Problem(partner, pos[sample.tip], unit_directions(pos[sample.distal], pos[sample.tip]),
                  1.0 if sample_is_thumb else -1.0, lower, upper, float(contact_tol))
    grid = partner_grid(partner, seed_q)
    # The non-parallel test needs both distal directions: a sample without one (a zero-length
    # distal segment), or a partner whose rigid distal segment has zero length, proves nothing,
    # so its rows are screened for the upper bound only.
    alive = np.all(np.isfinite(pb.direction), axis=1) & (partner.rigid_distal_length() != 0.0)
    bounded = partner_lower is not None or partner_upper is not None
    if spans.size == 0 or n == 0:
        return SpanSearch(spans, np.zeros((spans.size, n), dtype=bool),
                          np.zeros((spans.size, n), dtype=bool), np.full((spans.size, n, k), np.nan),
                          {"method": np.zeros((spans.size, n), dtype=np.int8)})
    order = np.argsort(spans, kind="stable")
    ss = spans[order]
    proven = np.zeros((ss.size, n), dtype=bool)
    possible = np.zeros((ss.size, n), dtype=bool)
    method = np.zeros((ss.size, n), dtype=np.int8)
    found = np.full((ss.size, n, k), np.nan)
    tree = cKDTree(grid.tip)
    tl = tiles(partner, grid) if not bounded and grid.q.shape[0] >= _TILED and grid.shape else None
    sp = Spans.make(ss)
    for start in range(0, n, _BLOCK):
        rows = np.arange(start, min(start + _BLOCK, n))
        out = (proven[:, rows], possible[:, rows], method[:, rows], found[:, rows])
        hints = None if hint_q is None else np.asarray(hint_q, dtype=float)[order][:, rows]
        _block(pb, grid, tl, tree, rows, sp, bounded, seeds, hints, out, alive)
        proven[:, rows], possible[:, rows], method[:, rows], found[:, rows] = out
        if progress is not None:
            progress(int(rows[-1]) + 1)
    assert not np.any(proven & ~possible), "a proven partner outside every possible cell"
    back = np.empty_like(order)
    back[order] = np.arange(order.size)
    return SpanSearch(spans, proven[back], possible[back], found[back], {"method": method[back]})


def _block(pb, grid, tl, tree, rows, sp, bounded, seeds, hints, out, alive) -> None:
    """Search one block of samples; fill ``out = (proven, possible, method, found)`` in place.
    Rows not ``alive`` are only screened (no partner can pass the checks there)."""
    proven, possible, method, found = out
    ss = sp.values
    m = grid.q.shape[0] if tl is None else tl.coarse.q.shape[0]
    per = 96 if not bounded else 96 + 2 * grid.q.shape[1]
    # _PAIRS sets the chunks; 64 MB bounds their work arrays.
    chunk = max(1, min(_WORK_BYTES // (m * per), _PAIRS // m))
    edges_a, edges_b = [], []
    few = np.zeros_like(possible)  # pairs the screen saw few nodes for: worth refining
    starts: list[tuple[np.ndarray, np.ndarray, np.ndarray]] = []
    for c0 in range(0, rows.size, chunk):
        local = np.arange(c0, min(c0 + chunk, rows.size))
        ea, eb, st = _screen(pb, grid, tl, rows[local], sp, bounded, seeds, possible, few, local)
        edges_a.append(ea)
        edges_b.append(eb)
        starts.append(st)

    def accept(li, si, q, how):
        proven[si, li], found[si, li], method[si, li] = True, q, how

    if hints is not None:
        si, li = np.nonzero(np.isfinite(hints).all(axis=2))
        ok = holds(pb, rows[li], hints[si, li], ss[si])
        accept(li[ok], si[ok], hints[si[ok], li[ok]], HINT)
    zero = np.flatnonzero(ss == 0)
    for z in zero:
        li = np.flatnonzero(possible[z] & ~proven[z] & alive[rows])
        q, _ = touch(pb.tip[rows[li]], pb.partner, grid, tree, pb.lower[rows[li]],
                      pb.upper[rows[li]], seeds, pb.tol, limit=_LIMIT * grid.rho)
        ok = holds(pb, rows[li], q, np.zeros(li.size))
        accept(li[ok], np.full(ok.sum(), z), q[ok], TOUCH)
    failed = []
    for edges in (np.concatenate(edges_a), np.concatenate(edges_b)):
        todo = edges[~proven[edges[:, 1], edges[:, 0]] & alive[rows[edges[:, 0]]]]
        q, ok = bisect(pb, grid if tl is None else tl.coarse, rows, ss, todo)
        accept(todo[ok, 0], todo[ok, 1], q[ok], EDGE)
        failed.append((todo[~ok, 0], todo[~ok, 1], q[~ok]))
    if tl is not None:
        # The coarse grid's edges miss shells smaller than its cells; the fine grid's edges near
        # a small shell are few, and found from the nodes inside it.
        li, si = np.nonzero((possible & ~proven & (ss > 0)[:, None] & alive[rows]).T)
        todo, near = ball_edges(pb, grid, tree, rows, ss, li, si)
        q, ok = bisect(pb, grid, rows, ss, todo)
        accept(todo[ok, 0], todo[ok, 1], q[ok], EDGE)
        failed.append(near)
    # Pairs whose kept cells all fail the upper bound's test once halved hold no partner: they
    # are excluded, and get no solver start.
    _exclude(pb, grid, tl, rows, sp, bounded, proven, possible & few, alive, possible)
    li = np.concatenate([f[0] for f in failed] + [s[0] for s in starts])
    si = np.concatenate([f[1] for f in failed] + [s[1] for s in starts])
    q0 = np.concatenate([f[2] for f in failed] + [s[2] for s in starts])
    keep = possible[si, li] & ~proven[si, li] & (ss[si] > 0) & alive[rows[li]]
    li, si, q0 = li[keep], si[keep], q0[keep]
    # One start per (sample, span) at a time, in the order above (failed edges, then starts by
    # rank): a later start runs only where the earlier ones failed. A row's starts come from its
    # own sample, so the result does not depend on the other rows of the block.
    key = li * ss.size + si
    order = np.argsort(key, kind="stable")
    sorted_key = key[order]
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size) - np.searchsorted(sorted_key, sorted_key, side="left")
    for r in range(int(rank.max(initial=-1)) + 1):
        sel = np.flatnonzero((rank == r) & ~proven[si, li])
        q, ok = refine(pb, rows[li[sel]], ss[si[sel]], q0[sel])
        accept(li[sel[ok]], si[sel[ok]], q[ok], REFINED)


def _exclude(pb, grid, tl, rows, sp, bounded, proven, wanted, alive, possible) -> None:
    """Set ``possible`` False for the open (sample, span > 0) pairs whose kept cells, halved, all
    fail the upper bound's test (``_tip_screen.exclude``). Rows not ``alive`` run no solver, so
    there is no work to save and they keep the screen's bound."""
    si, li = np.nonzero(wanted & ~proven & (sp.values > 0)[:, None] & alive[rows])
    if li.size == 0 or _DEPTH == 0:
        return
    still = exclude(pb, grid, tl, rows, sp, li, si, bounded, depth=_DEPTH, cap=_CAP, most=_MOST,
                    cells=_CELLS)
    possible[si[~still], li[~still]] = False


def _screen(pb, grid, tl, rows, ss, bounded, seeds, possible, few, local):
    """Grid screen of a chunk of samples: possible cells, bracketing edges, refinement starts.

    With tiles ``tl`` (unbounded rows), the edges and starts come from the coarse grid and the
    fine nodes are visited only in the blocks that may decide an exclusion; without, every fine
    node is screened.

    Returns two edge candidates ``(local, span, code)`` per bracketed (sample, span) (code =
    ``axis * M + node`` in the seeding grid), and ``(local, span, q0)`` solver starts for the
    possible (sample, span) pairs that no edge brackets.
    """
    n, s_count = rows.size, ss.size
    a = pb.tip[rows]
    # The distance is computed coordinate-wise, so its rounding is a few ulps of the positions.
    # Per row, so a sample's answer does not depend on the other samples of its chunk.
    scale = np.max(np.abs(a), axis=1, keepdims=True) + grid.scale
    eps = 1e-12 * (1.0 + scale)
    reach = grid.rho + pb.tol + eps
    seeder = grid if tl is None else tl.coarse
    d, viol = gaps(a, seeder.tip, pb.sign)
    ok = viol <= 0
    if tl is None:
        near = viol <= reach
        if bounded:
            lo, hi = pb.lower[rows][:, None], pb.upper[rows][:, None]
            ok &= np.all((grid.q[None] >= lo) & (grid.q[None] <= hi), axis=2)
            near &= np.all((grid.q[None] >= lo - grid.half) & (grid.q[None] <= hi + grid.half), axis=2)
        count = span_counts(ss, d, reach, near, None, n, counts=True)
        poss = count > 0
        few[:, local] = (count <= _CELLS).T
    else:
        poss, count = possible_tiled(a, d[:, tl.rep], viol[:, tl.rep], reach, eps, pb.sign, grid, tl, ss)
        few[:, local] = (count <= _FEW).T
    possible[:, local] = poss.T
    grid = seeder
    cand_a, cand_b = bracket(d, ok, poss, grid, ss)
    starts = solver_starts(d, viol, grid, ss.values, poss, cand_a.reshape(n, s_count) >= 0, seeds, _LIMIT * grid.rho)
    out = []
    for cand in (cand_a, cand_b):
        key = np.flatnonzero(cand >= 0)
        out.append(np.column_stack([local[key // s_count], key % s_count, cand[key]]))
    return out[0], out[1], (local[starts[0]], starts[1], starts[2])

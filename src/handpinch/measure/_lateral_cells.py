"""Exclusion by subdivision for the converged lateral search: the cells the relaxed polygon keeps
for a (sample, span) that nothing has proven, halved until they decide (``cells.refine_cells``).

A cell of the partner's grid is its node plus or minus the half-widths ``h`` per joint; inside it
each point of the partner's segment moves at most ``rho = L @ h`` from the node's
(``ChainModel.point_lipschitz``), so a cell can hold a solution only if ``d`` lies within ``rho``
of the distance interval of the polygon relaxed by ``rho`` (the node pass's test, at the cell's
own half-widths). Halving a cell halves ``rho``; a row all of whose cells are dropped at some
level has no solution in the partner's box (the level-0 cells cover it), which is a proof that
least squares has nothing to find there.

Joints the segment does not depend on (``L_j = 0``) are not split, and their value is fixed, so
nodes that differ only there are one cell.
"""

from __future__ import annotations

import numpy as np

from ._lateral_polygon import Segs, bounds, intervals
from ._lateral_search import Open, Problem
from .cells import refine_cells

_PAIRS = 1 << 12  # pairs per polygon computation


def relaxed_keep(p: Problem, rows: Segs, segs_at, lip: np.ndarray, n_spans: int):
    """The per-cell test for ``refine_cells``: row id ``i`` is sample ``i // n_spans`` at span
    ``i % n_spans``; ``segs_at(q)`` gives the partner's segments at configurations ``q``."""

    def keep(ids: np.ndarray, centres: np.ndarray, half: np.ndarray) -> np.ndarray:
        relax = float(lip @ half) + p.tol
        out = np.zeros(ids.size, dtype=bool)
        for b0 in range(0, ids.size, _PAIRS):
            sl = slice(b0, b0 + _PAIRS)
            moving, still = segs_at(centres[sl]), rows.take(ids[sl] // n_spans)
            t, i = (still, moving) if p.rows_thumb else (moving, still)
            d = p.spans[ids[sl] % n_spans]
            # The cheap enclosure first; the polygon only where it cannot decide.
            fb, lb, hb = bounds(t, i, relax)
            j = np.flatnonzero(fb & (lb - relax <= d) & (d <= hb + relax))
            if j.size:
                fr, lr, hr, _, _ = intervals(t.take(j), i.take(j), relax)
                out[b0 + j] = fr & (lr - relax <= d[j]) & (d[j] <= hr + relax)
        return out

    return keep


def cell_table(node_q: np.ndarray, group: np.ndarray, lip: np.ndarray,
               lower: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The distinct cells of each distinct segment: ``(first, centres)``, the cells of segment
    ``u`` being ``centres[first[u]:first[u + 1]]``. Joints the segment does not depend on take the
    value ``lower``, so nodes that differ only there are one cell."""
    c = node_q.copy()
    free = lip == 0.0
    c[:, free] = lower[free]
    key = np.unique(np.concatenate([group[:, None].astype(float), c], axis=1), axis=0)
    u = key[:, 0].astype(np.intp)
    return np.searchsorted(u, np.arange(int(group.max(initial=-1)) + 2)), key[:, 1:]


def exclude(p: Problem, rows: Segs, state: Open, segs_at, lip: np.ndarray, half: np.ndarray,
            cells: tuple[np.ndarray, np.ndarray], *, depth: int, cap: int) -> None:
    """Set ``possible`` False for the open spans whose kept cells were all recorded by the node
    pass (``Open.recorded``) and all drop within ``depth`` halvings; ``cells`` is the
    ``cell_table`` of the distinct segments."""
    open_ = state.recorded()
    if not p.exclude or not open_.any() or depth < 1 or not state.cells:
        return
    ri, si, ui = (np.concatenate(v) for v in zip(*state.cells, strict=True))
    mine = open_[ri, si]
    ri, si, ui = ri[mine], si[mine], ui[mine]
    first, table = cells
    size = (first[1:] - first[:-1])[ui]
    at = np.repeat(first[ui], size) + (np.arange(size.sum()) - np.repeat(np.cumsum(size) - size, size))
    n_spans = p.spans.size
    ids = np.repeat(ri * n_spans + si, size)
    h = np.where(lip == 0.0, 0.0, half)
    keep = relaxed_keep(p, rows, segs_at, lip, n_spans)
    still = refine_cells(state.possible.size, ids, table[at], h, keep, depth=depth, cap=cap)
    state.possible &= still.reshape(state.possible.shape) | ~open_

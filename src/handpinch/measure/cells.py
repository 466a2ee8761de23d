"""Exclusion by subdividing grid cells: the upper bounds' cells, halved until they decide.

Every converged measure excludes a (sample, span) when no cell of the partner's grid can hold a
solution: a cell is its node plus or minus the half-widths ``h`` per joint, and a Lipschitz bound
says how far the tested quantity (a direction, a tip, a phalanx point) can move inside it. A
whole-grid cell often cannot decide because its radius is large, though no point of it solves.
Halving every side of the cells the test keeps halves that radius; after a few levels most such
cells are dropped, which is a proof (each level's cells cover the previous level's) and is cheaper
than a solver that has nothing to find.
"""

from __future__ import annotations

from collections.abc import Callable

import numpy as np

__all__ = ["children", "refine_cells"]

#: ``keep(rows, centres, half)``: per cell (row id, centre ``(P, k)``, half-widths ``(k,)``
#: common to all), may the cell hold a solution for its row.
Keep = Callable[[np.ndarray, np.ndarray, np.ndarray], np.ndarray]


def refine_cells(n_rows: int, rows: np.ndarray, centres: np.ndarray, half: np.ndarray, keep: Keep, *,
                 depth: int, cap: int) -> np.ndarray:
    """Which rows may still hold a solution once their cells are halved ``depth`` times.

    Parameters
    ----------
    n_rows : number of row ids; ``rows`` are in ``[0, n_rows)``.
    rows : (P,) the row each cell belongs to (a row may have many cells).
    centres : (P, k) the cells' centres (grid nodes at the first level).
    half : (k,) the cells' half-widths per joint; joints of zero width are not split.
    keep : the test of one level (see ``Keep``); it must be sound: it drops a cell only when no
        point of it solves its row.
    depth : how many times the cells are halved.
    cap : most cells a row may hold at one level; a row with more is left open (undecided)
        rather than refined, so the work per row is bounded.

    Returns
    -------
    (n_rows,) bool: False where every cell of the row was dropped at some level (a proof that the
    row has no solution in the union of its input cells), True where a cell survived every level
    or the row reached ``cap``. Rows without cells are False. Each row is refined on its own, so
    the answer for a row does not depend on the other rows.
    """
    rows = np.asarray(rows, dtype=np.int64).reshape(-1)
    half = np.asarray(half, dtype=float).reshape(-1)
    centres = np.asarray(centres, dtype=float).reshape(rows.size, half.size)
    still = np.zeros(n_rows, dtype=bool)
    per = 2 ** int(np.count_nonzero(half > 0))
    for _ in range(depth):
        if rows.size == 0 or per == 1:
            break
        full = np.bincount(rows, minlength=n_rows) * per > cap
        still |= full
        stay = ~full[rows]
        kids, half = children(centres[stay], half)
        rows = np.repeat(rows[stay], per)
        kept = np.asarray(keep(rows, kids, half), dtype=bool)
        rows, centres = rows[kept], kids[kept]
    still[rows] = True
    return still


def children(centres: np.ndarray, half: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The cells of half the size that cover cells ``centres`` (P, k) of half-widths ``half``.

    Returns ``(kids, half / 2)``: ``kids`` (P * 2^j, k), the ``2^j`` children of each cell in turn
    (``j`` the joints of nonzero width, the others not split), child ``b`` of a cell lying on the
    upper side of its centre along the ``i``-th split joint where bit ``j - 1 - i`` of ``b`` is set.
    """
    split = np.flatnonzero(half > 0)
    half = half.copy()
    half[split] /= 2.0
    signs = np.array(np.meshgrid(*[[-1.0, 1.0]] * split.size, indexing="ij")).reshape(split.size, -1).T
    kids = np.repeat(centres, signs.shape[0], axis=0)
    kids[:, split] += np.tile(signs, (centres.shape[0], 1)) * half[split]
    return kids, half

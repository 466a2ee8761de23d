"""The alignment search's cell exclusion: partner grid cells that provably hold no aligned partner.

A sample ``q_A`` (direction ``v_A``, distal segment projected on ``v_A`` as ``[a_lo, a_hi]``)
has an aligned partner only in a cell of the partner's grid that can hold a configuration ``q``
with ``|v(q) - v_A| < chord_tol`` and overlapping segments. A cell is a node (or a refined centre)
``c`` with a range ``dq_j in [dlo_j, dhi_j]`` per joint: ``[-h_j, h_j]`` clipped to the row's box,
since no point outside the box counts. Three sound tests drop a cell:

* Lipschitz: ``|v(q) - v(c)| <= A = sum_j c_j max(|dlo_j|, |dhi_j|)`` (``direction_lipschitz``),
  so a cell with ``|v(c) - v_A| - A >= chord_tol`` holds none.
* First order: with ``w = v(c) - v_A``, ``n = w / |w|`` and ``J = dv/dq`` at ``c``,
  ``|v(q) - v_A| >= n . (v(q) - v_A) >= |w| + sum_j min(g_j dlo_j, g_j dhi_j) - R`` where
  ``g = n J``. ``R`` bounds the Taylor remainder: along ``q(t) = c + t dq`` a rigid segment's
  direction moves as ``v' = W x v`` with ``W`` the last body's angular velocity, ``|W| <= A``,
  and ``v'' = W' x v + W x (W x v)`` with ``|W'| <= sum_{i<j} a_i a_j <= A^2 / 2`` (each joint
  axis turns with the joints before it), so ``|v''| <= 1.5 A^2`` and the remainder is at most
  ``0.75 A^2``; ``_REMAINDER`` keeps a margin above that.
* Overlap: a point moves at most ``point_lipschitz . max|dq|`` in the cell, so the partner's
  segment projected on ``v_A`` lies in its node's interval widened by that; a cell whose widened
  interval cannot overlap ``[a_lo, a_hi]`` holds no partner.

The nodes within the Lipschitz reach of ``v_A`` (a ball query on the k-d tree of the grid's unit
directions) cover every aligned partner of the box; the cells these tests keep are halved
(``handpinch.measure.cells.refine_cells``) and tested again. A row whose cells are all dropped is
proven to have no partner. Each row is decided from its own cells, so the answer of a sample
does not depend on the other samples of the call.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .cells import refine_cells
from .chain import ChainModel

#: Taylor remainder of the distal direction over a cell, times ``A^2`` (0.75 is the bound).
_REMAINDER = 1.0
#: Rows whose ball holds more grid nodes than this are not tested: such a direction lies among
#: many nodes, the cells rarely all drop, and the test would cost more than the solver it saves.
_BALL = 128
#: Levels of halving, and most cells a row may hold at one level (``refine_cells``).
_DEPTH = 1
_CAP = 256


@dataclass(frozen=True, eq=False)
class PartnerCells:
    """The partner's grid as cells: what the per-cell tests read.

    Attributes
    ----------
    model : the partner digit.
    seed_q : (M, kB) its grid nodes.
    half : (kB,) the cells' half-widths.
    distal, tip : (M, 3) node positions.
    tree : k-d tree of the unit directions of the nodes ``good`` (finite directions).
    good : indices of the nodes in the tree.
    reach : the Lipschitz radius ``direction_lipschitz . half`` of a whole cell.
    """

    model: ChainModel
    seed_q: np.ndarray
    half: np.ndarray
    distal: np.ndarray
    tip: np.ndarray
    tree: cKDTree
    good: np.ndarray
    reach: float

    @property
    def lipschitz(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        m = self.model
        return m.direction_lipschitz(), m.point_lipschitz(m.distal), m.point_lipschitz(m.tip)


@dataclass(frozen=True, eq=False)
class Rows:
    """The samples tested: direction, projected segment, its length, and the partner box per row."""

    v_a: np.ndarray
    a_lo: np.ndarray
    a_hi: np.ndarray
    seg: np.ndarray
    lo: np.ndarray
    hi: np.ndarray

    def take(self, i: np.ndarray) -> Rows:
        """The rows ``i``."""
        return Rows(*(x[i] for x in (self.v_a, self.a_lo, self.a_hi, self.seg, self.lo, self.hi)))


def still_possible(rows: Rows, cells: PartnerCells, chord_tol: float, *, ball: int | None = None,
                   depth: int | None = None, cap: int | None = None) -> np.ndarray:
    """(n,) bool: False where no configuration of the row's box can be aligned with its sample.

    Rows whose ball (the grid nodes within ``reach + chord_tol`` of ``v_A``) holds more than
    ``ball`` nodes are left True (untested), as are rows ``refine_cells`` leaves open; ``depth``
    and ``cap`` are its levels and cap (the module's defaults when None).
    """
    ball = _BALL if ball is None else ball
    depth = _DEPTH if depth is None else depth
    cap = _CAP if cap is None else cap
    n = rows.v_a.shape[0]
    if n == 0 or ball <= 0 or not np.isfinite(cells.reach):
        return np.ones(n, dtype=bool)
    radius = (cells.reach + chord_tol) * (1.0 + 1e-9) + 1e-12
    # The ball's nodes, up to ``ball + 1`` of them: a row with more is not tested.
    k = min(ball + 1, cells.good.size)
    dist, idx = cells.tree.query(rows.v_a, k=k, distance_upper_bound=radius)
    dist, idx = dist.reshape(n, k), idx.reshape(n, k)
    inside = np.isfinite(dist)
    tested = np.flatnonzero(inside.sum(axis=1) <= ball)
    still = np.ones(n, dtype=bool)
    if tested.size == 0:
        return still
    inside = inside[tested]
    row = np.nonzero(inside)[0]
    node = cells.good[idx[tested][inside]]
    sub = rows.take(tested)
    # The first level at the nodes themselves: positions are known, Jacobians made once per node.
    uniq, inv = np.unique(node, return_inverse=True)
    v, jv, _ = cells.model.direction(cells.seed_q[uniq])
    centres = cells.seed_q[node]
    kept = holds(sub, cells, row, centres, cells.half, chord_tol,
                 (v[inv], jv[inv], cells.distal[node], cells.tip[node]))

    def keep(r: np.ndarray, c: np.ndarray, h: np.ndarray) -> np.ndarray:
        return holds(sub, cells, r, c, h, chord_tol)

    still[tested] = refine_cells(tested.size, row[kept], centres[kept], cells.half, keep, depth=depth, cap=cap)
    return still


def holds(rows: Rows, cells: PartnerCells, r: np.ndarray, c: np.ndarray, h: np.ndarray, chord_tol: float,
          at: tuple[np.ndarray, ...] | None = None) -> np.ndarray:
    """Per cell (row ``r``, centre ``c`` (P, kB), half-widths ``h``): may it hold an aligned partner.

    ``at`` gives the direction, its Jacobian and the distal and tip positions at ``c`` when known.
    """
    m = cells.model
    if at is None:
        v, jv, pos = m.direction(c)
        p_d, p_t = pos[m.distal], pos[m.tip]
    else:
        v, jv, p_d, p_t = at
    lo, hi = rows.lo[r], rows.hi[r]
    dlo, dhi = np.maximum(-h, lo - c), np.minimum(h, hi - c)
    # A cell outside the box holds nothing; one touching it only on a face (zero width where the
    # box has width) is covered by its sibling across that face.
    ok = ~((dhi < dlo) | ((dhi <= dlo) & (hi > lo))).any(axis=1)
    c_dir, l_distal, l_tip = cells.lipschitz
    ext = np.maximum(np.abs(dlo), np.abs(dhi))
    amp = ext @ c_dir
    v_a = rows.v_a[r]
    w = v - v_a
    d = np.linalg.norm(w, axis=1)
    with np.errstate(invalid="ignore", divide="ignore"):
        g = np.einsum("ni,nik->nk", w / d[:, None], jv)
    first = d + np.minimum(g * dlo, g * dhi).sum(axis=1) - _REMAINDER * amp * amp
    bound = np.where(d > 0, np.fmax(d - amp, first), d - amp)
    ok &= ~(bound > chord_tol * (1.0 + 1e-9) + 1e-12)
    b1, b2 = np.einsum("ni,ni->n", v_a, p_d), np.einsum("ni,ni->n", v_a, p_t)
    rd, rt = ext @ l_distal, ext @ l_tip
    top, bottom = np.maximum(b1 + rd, b2 + rt), np.minimum(b1 - rd, b2 - rt)
    overlap = np.minimum(rows.a_hi[r], top) - np.maximum(rows.a_lo[r], bottom)
    ok &= ~(overlap < -1e-9 * rows.seg[r])
    return ok

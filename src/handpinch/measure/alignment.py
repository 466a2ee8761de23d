"""Converged distal-phalanx alignment: is there a partner configuration, anywhere in its box?

A sample configuration ``q_A`` of digit A counts against partner B when some ``q_B`` in B's
continuous joint box makes the two distal directions parallel, ``angle(v_A, v_B) < angle_tol``,
with the distal segments overlapping along ``v_A`` by ``L > 0`` (``L >= 0`` with
``overlap="closed"``): Algorithm 1's test with the tolerance taken to (almost) zero and the
partner's grid replaced by its box. At exact parallelism the projection on ``v_A`` and on
``v_B`` agree, so the criterion is the same whichever digit is the paper's reference.

Lower bound (a proof). Seeds are the partner's grid nodes nearest in direction (a k-d tree on
unit directions), ranked by how parallel and how overlapped they are; from each seed in turn a
batched box-constrained Levenberg-Marquardt (``handpinch.measure.solve``) drives the residual
``[v_B(q_B) - v_A, max(0, delta - L) / l_A]`` to zero, using the analytic Jacobians of
``handpinch.measure.chain``. A sample is proven once a found ``q_B`` passes the test; that ``q_B``
is returned, so every detection can be shown as a posture.

Upper bound (an exclusion). Every point of the box lies within ``h_j / 2`` of a grid node in each
joint ``j`` (endpoint-inclusive grids), and the distal direction turns at most ``c_j`` radians
per radian of joint ``j`` (``ChainModel.direction_lipschitz``). So if even the nearest grid
direction is farther than ``sum_j c_j h_j / 2 + angle_tol`` from ``v_A``, no configuration of
the box is parallel to it. A sample whose nearest grid directions are sparse gets its cells
tested one by one (``_align_cells``; before the first solver start when even the nearest is far,
after it otherwise): each cell within that reach, clipped
to the box, is dropped when a first-order bound on its direction, or the overlap widened by the
point Lipschitz bounds, rules it out, and the kept cells are halved once and tested again
(``handpinch.measure.cells.refine_cells``). A sample whose cells all drop is excluded and gets no
solver start. Every exclusion is a proof, so the proofs are those of the solver alone.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from ..detect.geometry import OVERLAPS
from ..errors import OptionError
from ._align_cells import PartnerCells, Rows, still_possible
from .chain import ChainModel, unit_direction
from .search import cell_halfwidths
from .solve import box_least_squares

#: Seeds tried per sample come from this many nearest grid directions, ranked.
_CANDIDATES_PER_SEED = 4
#: Samples per batch: the solver's work arrays stay within tens of MB.
_BATCH = 8192
#: The overlap the solver aims for, relative to the sample's distal segment length, so that a
#: converged point has L > 0 with a margin rounding cannot take away.
_OVERLAP_MARGIN = 1e-6
#: Samples whose nearest grid direction is farther than this fraction of the whole-cell reach
#: are tested for exclusion before the first solver start, the others after it.
_FAR = 0.25
#: The cell exclusion tests only samples whose nearest grid directions are sparse: the last of
#: the ranked candidates farther than this fraction of the whole-cell reach. Among dense
#: directions the cells rarely all drop, and finding them costs more than the solver saves.
_SPARSE = 0.4


@dataclass(frozen=True, eq=False)
class AlignmentSearch:
    """What the search found for each sample of digit A against one partner.

    Attributes
    ----------
    proven : (N,) bool, a partner configuration passing the test was found.
    possible : (N,) bool, not excluded by the Lipschitz bound (``proven`` implies ``possible``).
    partner_q : (N, kB) the partner configuration of each proof, NaN where not proven.
    angle : (N,) the angle (radians) between the distal directions at the best point found.
    overlap : (N,) the overlap ``L`` (model units) at that point.
    """

    proven: np.ndarray
    possible: np.ndarray
    partner_q: np.ndarray
    angle: np.ndarray
    overlap: np.ndarray


def search_alignment(sample_q: np.ndarray, sample: ChainModel, partner: ChainModel, seed_q: np.ndarray, *,
                     angle_tol: float, seeds: int = 4, overlap: str = "open",
                     partner_lower: np.ndarray | None = None, partner_upper: np.ndarray | None = None,
                     seed_points: tuple[np.ndarray, np.ndarray] | None = None,
                     progress: Callable[[int], None] | None = None) -> AlignmentSearch:
    """Search the partner's box for a configuration aligned with each sample of digit A.

    Each sample is answered on its own: the search run on consecutive slices of ``sample_q``
    (with the matching rows of the per-row bounds) returns, joined, the same arrays to the last
    bit as one run on all of them, so the samples may be split across processes.

    Parameters
    ----------
    sample_q : (N, kA) configurations of digit A (``sample``).
    sample, partner : the two digits.
    seed_q : (M, kB) the partner's grid configurations; they seed the search and set the
        upper bound's cells, and must form a Cartesian grid of the partner's box.
    angle_tol : largest angle (radians) between distal directions that counts as parallel.
    seeds : starting points tried per sample before giving up.
    overlap : ``open`` (L > 0) or ``closed`` (L >= 0).
    partner_lower, partner_upper : (N, kB) per-sample partner bounds (joints pinned to a
        value the sample shares through a coupling), or None for the partner's box.
    seed_points : the partner's distal-joint and tip positions at ``seed_q``, (M, 3) each, when
        the caller has them (``handpinch.kinematics.sample_digit`` composes a grid fastest).
    progress : called with the number of samples done.
    """
    if overlap not in OVERLAPS:
        raise OptionError("overlap", f"must be one of {', '.join(OVERLAPS)}, got {overlap!r}")
    if not (np.isfinite(angle_tol) and 0 < angle_tol < 0.1):
        raise OptionError("angle_tol", f"must be in (0, 0.1) radians, got {angle_tol}")
    n = sample_q.shape[0]
    lo = partner.lower if partner_lower is None else np.asarray(partner_lower, dtype=float)
    hi = partner.upper if partner_upper is None else np.asarray(partner_upper, dtype=float)
    if seed_points is None:
        nodes = partner.positions(seed_q, (partner.distal, partner.tip))
    else:
        nodes = {partner.distal: seed_points[0], partner.tip: seed_points[1]}
    v_nodes = _unit(nodes[partner.tip] - nodes[partner.distal])
    good = np.flatnonzero(np.isfinite(v_nodes).all(axis=1))
    out = AlignmentSearch(np.zeros(n, bool), np.zeros(n, bool), np.full((n, partner.dof), np.nan),
                          np.full(n, np.inf), np.full(n, np.nan))
    if good.size == 0:  # a distal segment of zero length has no direction: it aligns with nothing
        return out
    tree = cKDTree(v_nodes[good])
    chord_tol = 2.0 * np.sin(angle_tol / 2.0)
    half = cell_halfwidths(seed_q, partner.lower, partner.upper)
    # Seeds that are not a grid cover nothing provably: then no sample is excluded.
    reach = np.inf if half is None else float(partner.direction_lipschitz() @ half)
    cells = None if half is None or not np.isfinite(reach) else PartnerCells(
        partner, seed_q, half, nodes[partner.distal], nodes[partner.tip], tree, good, reach)
    for start in range(0, n, _BATCH):
        rows = np.arange(start, min(n, start + _BATCH))
        _search_batch(rows, sample_q, sample, partner, tree, good, seed_q, nodes, lo, hi,
                      chord_tol, reach, seeds, overlap == "closed", out, cells)
        if progress is not None:
            progress(int(rows[-1]) + 1)
    return out


def _unit(d: np.ndarray) -> np.ndarray:
    with np.errstate(invalid="ignore", divide="ignore"):
        return d / np.linalg.norm(d, axis=1)[:, None]


def _extent(v: np.ndarray, a: np.ndarray, b: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """The segment ``a b`` projected on ``v``: (min, max)."""
    pa, pb = np.einsum("ni,ni->n", v, a), np.einsum("ni,ni->n", v, b)
    return np.minimum(pa, pb), np.maximum(pa, pb)


def _search_batch(rows, sample_q, sample, partner, tree, good, seed_q, nodes, lo, hi,
                  chord_tol, reach, seeds, closed, out: AlignmentSearch, cells: PartnerCells | None) -> None:
    """One batch of samples: the exclusion test, then seeds tried in rank order until proven."""
    pos = sample.positions(sample_q[rows], (sample.distal, sample.tip))
    v_a = _unit(pos[sample.tip] - pos[sample.distal])
    a_lo, a_hi = _extent(v_a, pos[sample.distal], pos[sample.tip])
    seg = np.linalg.norm(pos[sample.tip] - pos[sample.distal], axis=1)
    finite = np.isfinite(v_a).all(axis=1)
    k = min(good.size, max(1, seeds) * _CANDIDATES_PER_SEED)
    v_query = np.where(finite[:, None], v_a, 0.0)
    dist, idx = tree.query(v_query, k=k)
    dist, idx = dist.reshape(rows.size, k), good[idx.reshape(rows.size, k)]
    out.possible[rows] = finite & (dist[:, 0] <= (reach + chord_tol) * (1.0 + 1e-9) + 1e-12)
    # Rank candidates: how far from parallel plus how far from overlapping (in segment lengths).
    b_lo, b_hi = _extent(np.repeat(v_a, k, axis=0), nodes[partner.distal][idx.reshape(-1)],
                         nodes[partner.tip][idx.reshape(-1)])
    gap = (np.maximum(a_lo.repeat(k), b_lo) - np.minimum(a_hi.repeat(k), b_hi)).reshape(rows.size, k)
    score = dist + np.maximum(gap, 0.0) / np.maximum(seg, 1e-300)[:, None]
    order = np.take_along_axis(idx, np.argsort(score, axis=1, kind="stable"), axis=1)
    lo_r = lo if lo.ndim == 1 else lo[rows]
    hi_r = hi if hi.ndim == 1 else hi[rows]
    todo = np.flatnonzero(out.possible[rows])
    for s in range(min(seeds, k)):
        if s <= 1 and cells is not None and todo.size:
            todo = _exclude(todo, s, rows, v_a, a_lo, a_hi, seg, lo_r, hi_r, dist, reach + chord_tol, cells,
                            chord_tol, out)
        if todo.size == 0:
            break
        q, angle, overlap = _solve(partner, seed_q[order[todo, s]], v_a[todo], a_lo[todo], a_hi[todo],
                                   seg[todo], lo_r if lo_r.ndim == 1 else lo_r[todo],
                                   hi_r if hi_r.ndim == 1 else hi_r[todo], chord_tol)
        ok = (angle < 2.0 * np.arcsin(min(1.0, chord_tol / 2.0))) & ((overlap >= 0) if closed else (overlap > 0))
        better = angle < out.angle[rows[todo]]
        upd = rows[todo[ok | better]]
        sel = ok | better
        out.angle[upd], out.overlap[upd] = angle[sel], overlap[sel]
        out.partner_q[rows[todo[ok]]] = q[ok]
        out.proven[rows[todo[ok]]] = True
        todo = todo[~ok]
    out.partner_q[rows[~out.proven[rows]]] = np.nan


def _exclude(todo, s, rows, v_a, a_lo, a_hi, seg, lo_r, hi_r, dist, radius, cells, chord_tol, out):
    """The samples ``todo`` left once the cell exclusion has dropped those it proves empty.

    Before the first start (``s == 0``) it tests the samples whose nearest grid direction is far
    (most have no partner, and their failing starts are the solver's costliest); after it, the
    other samples still unproven. Only samples whose ranked candidates are sparse are tested.
    """
    far = dist[todo, 0] > _FAR * radius
    test = (dist[todo, -1] > _SPARSE * radius) & (far if s == 0 else ~far)
    pick = np.flatnonzero(test)
    if pick.size == 0:
        return todo
    t = todo[pick]
    box = Rows(v_a[t], a_lo[t], a_hi[t], seg[t],
               *(np.broadcast_to(b, (rows.size, b.shape[-1]))[t] for b in (lo_r, hi_r)))
    empty = pick[~still_possible(box, cells, chord_tol)]
    out.possible[rows[todo[empty]]] = False
    return np.delete(todo, empty)


def _solve(partner: ChainModel, q0, v_a, a_lo, a_hi, seg, lo, hi, chord_tol):
    """Levenberg-Marquardt from ``q0``; the final point's angle and overlap."""
    margin = _OVERLAP_MARGIN * seg

    def residual(q: np.ndarray, rows: np.ndarray):
        v, jv, l_val, jl = _direction_and_overlap(partner, q, v_a[rows], a_lo[rows], a_hi[rows])
        short = margin[rows] - l_val
        hinge = np.where(short > 0, short, 0.0) / seg[rows]
        jh = np.where((short > 0)[:, None], -jl, 0.0) / seg[rows][:, None]
        return np.concatenate([v - v_a[rows], hinge[:, None]], axis=1), np.concatenate([jv, jh[:, None, :]], axis=1)

    sol = box_least_squares(residual, q0, lo, hi, tol=0.1 * chord_tol)
    v, _, l_val, _ = _direction_and_overlap(partner, sol.q, v_a, a_lo, a_hi)
    cosine = np.clip(np.einsum("ni,ni->n", v, v_a), -1.0, 1.0)
    chord = np.linalg.norm(v - v_a, axis=1)
    angle = np.where(cosine > 0.5, 2.0 * np.arcsin(np.minimum(1.0, chord / 2.0)), np.arccos(cosine))
    angle[~np.isfinite(angle)] = np.inf
    return sol.q, angle, l_val


def _direction_and_overlap(partner: ChainModel, q, v_a, a_lo, a_hi):
    """Partner direction and its Jacobian; overlap ``L`` along ``v_a`` and its gradient."""
    pos, jac = partner.jacobians(q, (partner.distal, partner.tip))
    v, jv = unit_direction(pos[partner.distal], pos[partner.tip], jac[partner.distal], jac[partner.tip])
    b1, b2 = np.einsum("ni,ni->n", v_a, pos[partner.distal]), np.einsum("ni,ni->n", v_a, pos[partner.tip])
    g1, g2 = np.einsum("ni,nik->nk", v_a, jac[partner.distal]), np.einsum("ni,nik->nk", v_a, jac[partner.tip])
    top_b, bottom_b = np.maximum(b1, b2), np.minimum(b1, b2)
    g_top = np.where((b1 >= b2)[:, None], g1, g2)
    g_bottom = np.where((b1 >= b2)[:, None], g2, g1)
    top = np.minimum(a_hi, top_b)
    bottom = np.maximum(a_lo, bottom_b)
    gl = np.where((top_b < a_hi)[:, None], g_top, 0.0) - np.where((bottom_b > a_lo)[:, None], g_bottom, 0.0)
    return v, jv, top - bottom, gl

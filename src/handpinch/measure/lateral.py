"""Converged lateral pinch: Algorithm 2's conditions met exactly, the partner in its continuous box.

A thumb point ``p_lat = p_jt + s1 (p_et - p_jt)`` and an index point ``p_lai = a_k + s2 (b_k - a_k)``
on phalanx ``k`` form a lateral pinch at span ``d`` when ``|p_lat - p_lai| = d``,
``p_lat.y >= p_lai.y`` and ``min(a_k.x, b_k.x) <= p_lat.x <= max(a_k.x, b_k.x)``. A sample of one
digit counts at ``(d, k)`` when SOME configuration of the other digit in its joint box and some
``s1, s2`` in ``[0, 1]`` meet the three conditions.

For fixed configurations of both digits the ``(s1, s2)`` meeting x and y form a convex polygon on
which the distances reached are exactly an interval (``_lateral_polygon``): the paper's 11
points per segment become continuous, and the level crossing on the segment from the
polygon's nearest to its farthest point is the root of a quadratic, in closed form. Per partner grid node
(``_lateral_search``):

* proof (lower bound): ``d`` lies in the node's interval; the point is found on that segment and
  every condition is checked again on the positions (the polygon is shrunk by
  ``contact_tol / 1000`` so rounding cannot push the point out). Where no node proves ``d`` but
  ``d`` is not excluded, projected Levenberg-Marquardt (``solve.box_least_squares``) moves the
  partner joints and ``s1, s2`` on ``[distance - d, y and x hinges]`` (the difference vector at
  span 0, where the distance is not smooth) from the ``starts`` nodes nearest a solution: by the
  distance from ``d`` plus the violation of x and y at their start. This replaces crossing
  partner-joint edges one by one: it follows the crossing through all joints at once, and it
  finds small feasible sets that no edge of the grid crosses. The end configuration is proven
  as at a node. A start that has not halved its residual in 15 iterations is dropped. Starts
  come only from cells the exclusion below leaves open. An index segment whose x range is
  thinner than the shrink (``slab_empty``: a segment along y or z, or of zero length, which
  rigid motion keeps so) can pass no proof, so neither the node pass nor least squares tries.
* exclusion (upper bound): a configuration of the partner's box lies within the covering radius
  ``h_j`` of a node along every joint, so each partner point moves at most
  ``rho = sum_j L_j h_j`` from the node's (``ChainModel.point_lipschitz``). Relaxing x and y by
  ``rho`` gives a larger polygon; a cell can hold a solution only if ``d`` lies within ``rho`` of
  that polygon's interval. The covering needs the seeds to be a product grid (clipped to the
  per-sample box); other seeds exclude nothing.

Accepted proofs meet ``| |p_lat - p_lai| - d | <= contact_tol`` (the closed-form crossing gives about 1e-12
relative; at span 0 only least squares can touch) and the y and x conditions exactly.
``contact_tol`` is in model units, default 1e-9 times the largest point Lipschitz bound of the
two digits (about 1e-9 hand lengths per radian). Node proofs depend on the seed grid only
through the nodes; ``known`` carries an earlier run's proofs over, so a finer grid loses none.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from ..errors import OptionError
from ._lateral_cells import cell_table, exclude
from ._lateral_polygon import Segs, lateral_holds, prove, segs, slab_empty
from ._lateral_residual import residual
from ._lateral_search import Open, Problem, scan
from .chain import ChainModel
from .search import SpanSearch, cell_halfwidths
from .solve import box_least_squares

__all__ = ["lateral_holds", "search_lateral"]

# Samples per chunk (and progress step). The solver's and the node pass's batches are a chunk's,
# so larger chunks pay their per-call work less often: on LEAP 1,024 took 10-14 % less CPU than
# 256 on 4,096 samples, 4,096 no less.
_ROWS = 1024
_QUICK, _LONG = 15, 30  # least-squares iterations: every start, then those still improving
_KIDS, _DEPTH, _CAP = 256, 3, 4096  # first-level cells per open span subdivided, halvings, cells per level


@dataclass(frozen=True)
class _Partner:
    """The partner chain, the frames of its segment for this phalanx, the row box and its cells."""

    chain: ChainModel
    frames: tuple[str, str]
    lower: np.ndarray  # (kB,)
    upper: np.ndarray
    lip: np.ndarray | None = None  # (kB,) the segment's point Lipschitz bound per joint
    half: np.ndarray | None = None  # (kB,) the cells' half-widths (None: the seeds cover nothing)
    cells: tuple[np.ndarray, np.ndarray] | None = None  # the cells of each distinct segment

    def segs(self, q: np.ndarray) -> Segs:
        return segs(self.chain.positions(q, self.frames), *self.frames)

    def segs_at(self, q: np.ndarray) -> Segs:
        """The segments at configurations ``q`` clipped to the box: a cell reaching beyond the box
        needs covering only inside it, which the cell at the clipped centre does."""
        return self.segs(np.clip(q, self.lower, self.upper))


def _residual(p: Problem, partner: _Partner, fixed: Segs, d: np.ndarray, margin: float):
    """``[distance - d, y hinge, two x hinges, (p_lat - p_lai at span 0)]`` over ``(q_B, s1, s2)``
    and its Jacobian (compiled: ``_lateral_residual``). ``fixed`` and ``d`` are per problem."""
    kb = partner.chain.dof
    a, b = partner.frames

    def fun(x: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = x.shape[0]
        pos, jac = partner.chain.jacobians(x[:, :kb], partner.frames)
        r, jr = np.empty((n, 7)), np.empty((n, 7, kb + 2))
        residual(pos[a], pos[b], jac[a], jac[b], fixed.p0, fixed.u, np.asarray(idx, dtype=np.int64),
                 np.ascontiguousarray(x), d, margin, p.rows_thumb, r, jr)
        return r, jr

    return fun


def _verify(p: Problem, partner: _Partner, rows: Segs, ii: np.ndarray, q: np.ndarray,
            d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows whose partner configuration ``q`` forms the pinch exactly, and the ``(s1, s2)`` found."""
    q = np.clip(q, partner.lower, partner.upper)
    moving, still = partner.segs(q), rows.take(ii)
    t, i = (still, moving) if p.rows_thumb else (moving, still)
    return prove(t, i, d, p.tol, p.shrink)


def _refine(p: Problem, partner: _Partner, rows: Segs, state: Open) -> None:
    """Least squares from the best starts of every span not proven but not excluded either,
    one start at a time: a later start runs only where the earlier ones failed."""
    kb = partner.chain.dof
    lower = np.concatenate([partner.lower, [0.0, 0.0]])
    upper = np.concatenate([partner.upper, [1.0, 1.0]])
    for m in range(state.seed_score.shape[2]):
        ri, si = np.nonzero(state.possible & state.unproven() & np.isfinite(state.seed_score[:, :, m]))
        if ri.size == 0:
            return
        d = p.spans[si]
        x0 = np.concatenate([state.seed_q[ri, si, m], state.seed_s[ri, si, m]], axis=1)
        # Hinges with a margin of two tolerances: a solved row meets y and x with one to spare.
        fun = _residual(p, partner, rows.take(ri), d, 2.0 * p.tol)
        sol = box_least_squares(fun, x0, lower, upper, tol=p.tol, max_iter=_QUICK)
        start = sol.start
        assert start is not None  # box_least_squares always records it
        # A start that has not halved its residual by then sits at a positive local minimum (most
        # spans a node could not prove are out of reach): only the others go on.
        go = np.flatnonzero((sol.cost >= p.tol) & (sol.cost < 0.5 * start))
        q = sol.q.copy()
        if go.size:
            more = box_least_squares(_subset(fun, go), sol.q[go], lower, upper, tol=p.tol, max_iter=_LONG)
            q[go] = more.q
        ok, s = _verify(p, partner, rows, ri, q[:, :kb], d)
        state.proven[ri[ok], si[ok]] = True
        state.q[ri[ok], si[ok]] = np.clip(q[ok, :kb], partner.lower, partner.upper)
        state.s[ri[ok], si[ok]] = s[ok]


def _cells(part: _Partner) -> int:
    """Cells per open span the node pass records for the subdivision: as many as make ``_KIDS``
    cells at the first halving (each cell has 2^j children, j the joints the segment depends on);
    more cost more than the least-squares starts they save."""
    if part.lip is None:
        return 0
    return _KIDS >> int(np.count_nonzero(part.lip))


def _subset(fun, rows: np.ndarray):
    """The residual ``fun`` of the problems ``rows`` only, numbered from 0."""
    return lambda x, idx: fun(x, rows[idx])


def _distinct(segs: Segs) -> tuple[np.ndarray, np.ndarray]:
    """First row of each distinct segment (a phalanx depends on few joints, so many repeat), and
    per row the position of its segment among them."""
    bits = np.ascontiguousarray(np.concatenate([segs.p0, segs.u], axis=1)).view(np.uint64)
    _, index, inverse = np.unique(bits, axis=0, return_index=True, return_inverse=True)
    order = np.argsort(index)
    rank = np.empty_like(order)
    rank[order] = np.arange(order.size)
    return index[order], rank[inverse.reshape(-1)]


def _once(rows: Segs) -> tuple[np.ndarray, np.ndarray]:
    """The rows to search, and per row the one whose answer it gets: a sample's answer depends on
    its segment alone, and on a grid a phalanx moved by few joints repeats its segment over many
    samples, so each distinct segment is searched once."""
    return _distinct(rows)


def _rows_box(bound, default: np.ndarray, n: int, name: str) -> np.ndarray:
    if bound is None:
        return np.broadcast_to(default, (n, default.size))
    b = np.asarray(bound, dtype=float)
    if b.shape != (n, default.size):
        raise OptionError(name, f"needs shape ({n}, {default.size}), got {b.shape}")
    return b


def _checked(sample_q, sample: ChainModel, seed_q, partner: ChainModel, spans):
    q = np.atleast_2d(np.asarray(sample_q, dtype=float))
    seeds = np.atleast_2d(np.asarray(seed_q, dtype=float))
    if q.shape[1] != sample.dof or seeds.shape[1] != partner.dof or seeds.shape[0] == 0:
        raise OptionError("samples", f"sample angles {q.shape} and seeds {seeds.shape} do not match "
                                     f"{sample.digit} ({sample.dof} joints) and {partner.digit} ({partner.dof})")
    d = np.asarray(spans, dtype=float).reshape(-1)
    if d.size == 0 or not np.all(np.isfinite(d)) or np.any(d < 0):
        raise OptionError("spans", f"needs finite non-negative spans, got {d}")
    return q, seeds, d


def search_lateral(sample_q, sample: ChainModel, partner: ChainModel, seed_q, spans, *,
                   sample_is_thumb: bool, partner_lower=None, partner_upper=None,
                   progress: Callable[[int], None] | None = None, contact_tol: float | None = None,
                   starts: int = 4, known: SpanSearch | None = None) -> SpanSearch:
    """The converged lateral-pinch search of every sample against the partner's continuous box.

    Each sample is answered on its own: the search run on consecutive slices of ``sample_q``
    (with the matching rows of the per-row bounds) returns, joined, the same arrays to the last
    bit as one run on all of them, so the samples may be split across processes.

    Parameters
    ----------
    sample_q : (N, kA) configurations of the sample digit (the thumb if ``sample_is_thumb``,
        else the index).
    sample, partner : the two digits as chains; the index digit's phalanx points give K
        segments.
    seed_q : (M, kB) partner configurations, a product grid of the partner's box (its joint
        grid): they seed the search and, through their covering radius, bound the exclusion.
    spans : (S,) pinch spans, model units.
    sample_is_thumb : which of the two is the thumb.
    partner_lower, partner_upper : (N, kB) per-sample partner box (joints shared through a
        cross-branch coupling pinned), default the partner's box.
    progress : called with the number of samples done.
    contact_tol : accepted ``| |p_lat - p_lai| - d |``, model units; default 1e-9 times the
        largest point Lipschitz bound of the two digits.
    starts : least-squares starts per open sample and span (the nodes nearest the span).
    known : an earlier search of the same samples and spans (e.g. on a coarser seed grid); its
        proofs are checked again and kept, so refining the seeds loses none.

    Returns
    -------
    SpanSearch
        ``proven``, ``possible`` (S, K, N); ``partner_q`` (S, K, N, kB); ``extra["s1"]``,
        ``extra["s2"]`` (S, K, N).
    """
    q, seeds, d_in = _checked(sample_q, sample, seed_q, partner, spans)
    thumb, index = (sample, partner) if sample_is_thumb else (partner, sample)
    k_count = len(index.points) - 1
    if k_count < 1:
        raise OptionError("points", f"{index.digit} needs at least two phalanx points")
    order = np.argsort(d_in, kind="stable")
    d = d_in[order]
    n, kb = q.shape[0], partner.dof
    if contact_tol is None:
        lips = [c.point_lipschitz(f).max(initial=0.0) for c in (thumb, index)
                for f in dict.fromkeys((c.distal, c.tip, *c.points))]
        contact_tol = 1e-9 * max(max(lips), 1e-300)
    tol = float(contact_tol)
    lo_rows = _rows_box(partner_lower, partner.lower, n, "partner_lower")
    hi_rows = _rows_box(partner_upper, partner.upper, n, "partner_upper")
    if not np.all(lo_rows <= hi_rows):
        raise OptionError("partner_upper", "needs partner_lower <= partner_upper in every row")
    segment_frames = [(index.points[k], index.points[k + 1]) for k in range(k_count)]
    thumb_frames = (thumb.distal, thumb.tip)
    spos = sample.positions(q, thumb_frames if sample_is_thumb else index.points)
    if known is not None and (known.proven.shape != (d.size, k_count, n)
                              or not np.array_equal(known.spans, d_in)):
        raise OptionError("known", f"an earlier search of other samples or spans: proofs "
                                   f"{known.proven.shape}, expected {(d.size, k_count, n)}")
    out = _Output.empty(d.size, k_count, n, kb)
    boxes, group = np.unique(np.concatenate([lo_rows, hi_rows], axis=1), axis=0, return_inverse=True)
    done = 0
    for g, box in enumerate(boxes):
        lower, upper = box[:kb], box[kb:]
        nodes = np.unique(np.clip(seeds, lower, upper), axis=0)
        cover = cell_halfwidths(nodes, lower, upper)
        problems = _problems(partner, [segment_frames[k] if sample_is_thumb else thumb_frames
                                       for k in range(k_count)], nodes, box, cover,
                             sample_is_thumb, d, tol)
        members = np.flatnonzero(group.reshape(-1) == g)
        for c0 in range(0, members.size, _ROWS):
            chunk = members[c0:c0 + _ROWS]
            for k, (part, prob) in enumerate(problems):
                frames = thumb_frames if sample_is_thumb else segment_frames[k]
                rows = segs({f: v[chunk] for f, v in spos.items()}, *frames)
                first, copy = _once(rows) if known is None else (np.arange(chunk.size),) * 2
                rows = rows.take(first)
                provable = (np.full(first.size, prob.provable) if sample_is_thumb
                            else ~slab_empty(rows, prob.shrink))
                state = Open.empty(first.size, d.size, kb, starts, prob.exclude, provable, _cells(part))
                if known is not None:
                    _recheck(prob, part, rows, state, known, order, k, chunk)
                scan(prob, rows, state)
                # Spans whose few kept cells all drop when halved hold no solution: least squares
                # starts only where some survive (halving first costs about what the first start
                # would prove there, which is nothing).
                if part.half is not None and part.lip is not None and part.cells is not None:
                    exclude(prob, rows, state, part.segs_at, part.lip, part.half, part.cells,
                            depth=_DEPTH, cap=_CAP)
                _refine(prob, part, rows, state)
                out.store(k, chunk, order, state, copy)
            done += chunk.size
            if progress is not None:
                progress(done)
    return SpanSearch(d_in.copy(), out.proven, out.possible, out.q, {"s1": out.s1, "s2": out.s2})


def _problems(partner: ChainModel, frames: list[tuple[str, str]], nodes: np.ndarray, box: np.ndarray,
              cover: np.ndarray | None, rows_thumb: bool, spans: np.ndarray,
              tol: float) -> list[tuple[_Partner, Problem]]:
    """Per phalanx: the partner's distinct segments over the nodes and their cell bound ``rho``."""
    kb = partner.dof
    out: list[tuple[_Partner, Problem]] = []
    made: dict[tuple[str, str], tuple[_Partner, Problem]] = {}
    for pair in frames:
        # The index's samples meet the thumb's one segment on every phalanx: one problem (its
        # tree and screen views made once) serves them all.
        if pair not in made:
            at_nodes = segs(partner.positions(nodes, pair), *pair)
            first, group = _distinct(at_nodes)
            lip = np.maximum(partner.point_lipschitz(pair[0]), partner.point_lipschitz(pair[1]))
            rho = float(lip @ cover) if cover is not None else 0.0
            part = _Partner(partner, pair, box[:kb], box[kb:], lip, cover,
                            cell_table(nodes, group, lip, box[:kb]) if cover is not None else None)
            shrink = tol * 1e-3
            made[pair] = (part, Problem(rows_thumb, spans, at_nodes.take(first), nodes[first], rho,
                                        cover is not None, tol, shrink,
                                        not rows_thumb or _provable(partner, pair, at_nodes, shrink)))
        out.append(made[pair])
    return out


def _provable(partner: ChainModel, pair: tuple[str, str], at_nodes: Segs, shrink: float) -> bool:
    """False when the partner's segment is an index phalanx that no configuration can prove
    on: both ends on one link (a rigid motion keeps its length) and shorter than ``shrink / 2``,
    so its x range is thinner than ``prove`` needs (``slab_empty``) everywhere in the box."""
    rigid = partner.same_link(*pair)
    return not (rigid and bool(np.all(np.linalg.norm(at_nodes.u, axis=1) < 0.5 * shrink)))


def _recheck(p: Problem, partner: _Partner, rows: Segs, state: Open, known: SpanSearch,
             order: np.ndarray, k: int, chunk: np.ndarray) -> None:
    """Keep the proofs of an earlier search that still hold (same samples and spans)."""
    proven = known.proven[order][:, k][:, chunk].T  # (r, S)
    ri, si = np.nonzero(proven)
    if ri.size == 0:
        return
    q = known.partner_q[order][:, k][:, chunk].transpose(1, 0, 2)[ri, si]
    ok, s = _verify(p, partner, rows, ri, q, p.spans[si])
    state.proven[ri[ok], si[ok]] = True
    state.q[ri[ok], si[ok]] = np.clip(q[ok], partner.lower, partner.upper)
    state.s[ri[ok], si[ok]] = s[ok]


@dataclass(frozen=True)
class _Output:
    proven: np.ndarray
    possible: np.ndarray
    q: np.ndarray
    s1: np.ndarray
    s2: np.ndarray

    @classmethod
    def empty(cls, s: int, k: int, n: int, kb: int) -> _Output:
        return cls(np.zeros((s, k, n), dtype=bool), np.zeros((s, k, n), dtype=bool),
                   np.full((s, k, n, kb), np.nan), np.full((s, k, n), np.nan), np.full((s, k, n), np.nan))

    def store(self, k: int, chunk: np.ndarray, order: np.ndarray, state: Open, copy: np.ndarray) -> None:
        """Write a chunk's state back in the caller's span order: sample ``chunk[i]`` gets the
        state's row ``copy[i]``."""
        at = (order[:, None], k, chunk[None, :])
        self.proven[at] = state.proven[copy].T
        self.possible[at] = state.possible[copy].T
        self.q[at] = state.q[copy].transpose(1, 0, 2)
        self.s1[at] = state.s[copy, :, 0].T
        self.s2[at] = state.s[copy, :, 1].T

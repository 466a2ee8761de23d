"""The parts of the converged tip-pinch search that work on one block of (sample, partner) pairs:
the partner's grid as the search sees it, the posture test, bisection along a grid edge, and the
Levenberg-Marquardt refinements (``handpinch.measure.tip`` drives them)."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..detect.geometry import dot3, norm3, unit_directions
from ..errors import OptionError
from .chain import ChainModel
from .search import halfwidths
from .solve import box_least_squares

HALVINGS = 40
SECANT = 16  # regula falsi steps before halving
ITERATIONS, PROBE, PROGRESS = 40, 8, 0.8  # solver iterations; see _solve


@dataclass(frozen=True, eq=False)
class Grid:
    """The partner's seed grid in C order, its tips and directions, and its cell half-widths."""

    shape: tuple[int, ...]
    q: np.ndarray  # (M, k)
    tip: np.ndarray  # (M, 3)
    direction: np.ndarray  # (M, 3)
    half: np.ndarray  # (k,) h_j / 2
    rho: float  # sum_j L_j h_j / 2
    scale: float  # max |tip| over the grid, for rounding bounds


@dataclass(frozen=True, eq=False)
class Problem:
    """Everything a check needs: the samples' tips and directions, the partner and the rules."""

    partner: ChainModel
    tip: np.ndarray  # (N, 3) sample tips
    direction: np.ndarray  # (N, 3)
    sign: float  # +1 when the sample is the thumb
    lower: np.ndarray  # (N, kB) partner bounds per row
    upper: np.ndarray
    tol: float


@dataclass(frozen=True, eq=False)
class Spans:
    """Sorted spans, with the arithmetic of evenly spaced ones (the usual case), by which the
    compiled screen (``_tip_kernel``) buckets distances without a binary search."""

    values: np.ndarray
    start: float
    step: float  # 0 when the spans are not evenly spaced
    slack: float  # how far a span may be from start + i * step, plus rounding

    @classmethod
    def make(cls, values: np.ndarray) -> Spans:
        s = values.size
        step = (values[-1] - values[0]) / (s - 1) if s > 1 else 0.0
        dev = float(np.max(np.abs(values - (values[0] + step * np.arange(s))))) if s > 1 else 0.0
        even = step > 0 and dev <= 1e-9 * step
        return cls(values, float(values[0]) if s else 0.0, float(step) if even else 0.0,
                   dev + 1e-12 * (1.0 + float(np.max(values, initial=0.0))))

    @property
    def size(self) -> int:
        return int(self.values.size)


def partner_grid(partner: ChainModel, seed_q: np.ndarray) -> Grid:
    q = np.clip(np.asarray(seed_q, dtype=float), partner.lower, partner.upper)
    if q.ndim != 2 or q.shape[1] != partner.dof or q.shape[0] == 0:
        raise OptionError("seed_q", f"need an (M, {partner.dof}) grid of {partner.digit}, got {q.shape}")
    values = [np.unique(q[:, j]) for j in range(partner.dof)]
    shape = tuple(v.size for v in values)
    multi = tuple(np.searchsorted(v, q[:, j]) for j, v in enumerate(values))
    flat = np.ravel_multi_index(multi, shape) if shape else np.zeros(1, dtype=np.intp)
    if flat.size != int(np.prod(shape)) or np.unique(flat).size != flat.size:
        raise OptionError("seed_q", f"the seeds of {partner.digit} must be a full Cartesian grid "
                                    f"({flat.size} nodes for {'x'.join(map(str, shape))} values)")
    q = q[np.argsort(flat)]
    h = 2.0 * halfwidths(values, partner.lower, partner.upper)  # every box point within h_j / 2
    lip = partner.point_lipschitz(partner.tip)
    rho = float(np.sum(np.where(h > 0, lip * h, 0.0)) / 2)
    pos = partner.positions(q, (partner.distal, partner.tip))
    return Grid(shape, q, pos[partner.tip], unit_directions(pos[partner.distal], pos[partner.tip]),
                 h / 2, rho, float(np.max(np.abs(pos[partner.tip]), initial=0.0)))


@dataclass(frozen=True, eq=False)
class Tiles:
    """The fine grid seen two nodes per joint at a time, so that most of the screen runs on a
    grid ``2^k`` times smaller.

    ``coarse`` keeps every other value of each joint and the last one (a grid of its own, with
    its own cells): its edges are pairs of fine edges through a fine node, and it seeds the
    bisections and the solvers. The blocks
    ``{2a, 2a + 1}`` per joint partition the fine grid; a block's nodes lie within ``radius`` of
    its first node ``rep`` (a node of ``coarse``), which lets the upper bound skip whole blocks.
    """

    coarse: Grid
    rep: np.ndarray  # (B,) each block's first node, as an index into coarse
    members: np.ndarray  # (B, 2^k) the block's nodes in the fine grid (repeated at an odd end)
    radius: np.ndarray  # (B,) max |tip(member) - tip(rep)|


def tiles(partner: ChainModel, grid: Grid) -> Tiles:
    """The :class:`Tiles` of ``partner``'s fine grid (with at least one joint)."""
    shape = grid.shape
    keep = [np.unique(np.r_[np.arange(0, n, 2), n - 1]) for n in shape]
    cols = np.ravel_multi_index(np.ix_(*keep), shape).reshape(-1)
    coarse = partner_grid(partner, grid.q[cols])
    starts = [np.arange(0, n, 2) for n in shape]
    rep = np.ravel_multi_index(np.ix_(*[np.arange(s.size) for s in starts]), coarse.shape).reshape(-1)
    offsets = np.array(np.meshgrid(*[[0, 1]] * len(shape), indexing="ij")).reshape(len(shape), -1)
    base = np.array(np.meshgrid(*starts, indexing="ij")).reshape(len(shape), -1)
    limit = np.array(shape)[:, None, None] - 1
    multi = np.minimum(base[:, :, None] + offsets[:, None, :], limit)
    members = np.ravel_multi_index(tuple(multi), shape)
    radius = np.linalg.norm(grid.tip[members] - coarse.tip[rep][:, None], axis=2).max(axis=1)
    return Tiles(coarse, rep, members, radius)


def row_bounds(option: str, value, shape: tuple[int, ...]) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    try:
        return np.broadcast_to(a, shape)
    except ValueError:
        raise OptionError(option, f"needs shape {shape}, got {a.shape}") from None


def holds(pb: Problem, rows: np.ndarray, q: np.ndarray, span: np.ndarray) -> np.ndarray:
    """The tip-pinch conditions at partner configurations ``q`` for samples ``rows``, with the
    distance within ``tol`` of ``span`` (at span 0 only the distance and the non-parallel test)."""
    if rows.size == 0:
        return np.zeros(0, dtype=bool)
    part = pb.partner
    pos = part.positions(q, (part.distal, part.tip))
    tip_b, v_b = pos[part.tip], unit_directions(pos[part.distal], pos[part.tip])
    tip_a, v_a = pb.tip[rows], pb.direction[rows]
    p_et, p_ef = (tip_a, tip_b) if pb.sign > 0 else (tip_b, tip_a)
    inside = np.all((q >= pb.lower[rows]) & (q <= pb.upper[rows]), axis=1)
    posture = (p_et[:, 1] >= p_ef[:, 1]) & (p_ef[:, 2] >= p_et[:, 2]) | (span == 0)
    return (inside & posture & (1.0 - np.abs(dot3(v_a, v_b)) > 0)
            & (np.abs(norm3(p_et - p_ef) - span) <= pb.tol))



def bisect(pb, grid, rows, ss, edges):
    """Find the crossing of the span along the edges ``(local, span, code)``: the point of the
    edge where the distance is within ``tol / 4`` of the span, and whether it passes every check.

    Illinois regula falsi keeps a bracket of the sign change and converges superlinearly on the
    smooth distance, in a handful of evaluations where halving takes 40; a row that has not
    converged after ``SECANT`` steps goes on by halving, ``HALVINGS`` at most. An edge whose
    ends do not bracket the span (the screen counts spans below a distance up to rounding)
    keeps its nearer end, which the checks then judge.
    """
    k = grid.q.shape[1]
    if edges.shape[0] == 0:
        return np.zeros((0, k)), np.zeros(0, dtype=bool)
    li, si, code = edges[:, 0], edges[:, 1], edges[:, 2]
    m = grid.q.shape[0]
    axis, node = code // m, code % m
    stride = np.array([int(np.prod(grid.shape[j + 1:])) for j in range(k)])
    q_lo, q_hi = grid.q[node], grid.q[node + stride[axis]]
    r, s = rows[li], ss[si]
    part, goal = pb.partner, pb.tol / 4

    def point(t, sel):
        q = q_lo[sel] + t[:, None] * (q_hi[sel] - q_lo[sel])
        return np.clip(q, np.minimum(q_lo[sel], q_hi[sel]), np.maximum(q_lo[sel], q_hi[sel]))

    def f(t, sel):
        return norm3(pb.tip[r[sel]] - part.positions(point(t, sel), (part.tip,))[part.tip]) - s[sel]

    n = li.size
    every = np.arange(n)
    ta, tb = np.zeros(n), np.ones(n)
    fa, fb = f(ta, every), f(tb, every)
    t = np.where(np.abs(fa) <= np.abs(fb), ta, tb)
    ft = np.minimum(np.abs(fa), np.abs(fb))
    side = np.zeros(n, dtype=np.int8)
    live = np.flatnonzero((np.sign(fa) != np.sign(fb)) & (ft > goal))
    for step in range(SECANT + HALVINGS):
        if live.size == 0:
            break
        a, b, va, vb = ta[live], tb[live], fa[live], fb[live]
        if step < SECANT:
            with np.errstate(divide="ignore", invalid="ignore"):
                x = (a * vb - b * va) / (vb - va)
            x = np.where(np.isfinite(x) & (x > a) & (x < b), x, 0.5 * (a + b))
        else:
            x = 0.5 * (a + b)
        fx = f(x, live)
        t[live], ft[live] = x, np.abs(fx)
        right = np.sign(fx) == np.sign(vb)  # the crossing lies in [a, x]
        tb[live] = np.where(right, x, b)
        fb[live] = np.where(right, fx, vb)
        ta[live] = np.where(right, a, x)
        fa[live] = np.where(right, va, fx)
        # Illinois: an end kept twice in a row has its value halved, so the secant moves it.
        sd = side[live]
        fa[live] = np.where(right & (sd == 1), 0.5 * fa[live], fa[live])
        fb[live] = np.where(~right & (sd == -1), 0.5 * fb[live], fb[live])
        side[live] = np.where(right, 1, -1)
        live = live[np.abs(fx) > goal]
    q = point(t, every)
    return q, holds(pb, r, q, s)


def refine(pb, rows, s, q0):
    """Levenberg-Marquardt on ``[d - s, hinges of the y/z conditions]`` from ``q0``; rows are
    (sample, span) problems. Accepted points pass every check; the hinge terms carry a margin of
    ``tol`` so that a residual below ``tol / 2`` means the posture holds strictly."""
    if rows.size == 0:
        return q0, np.zeros(0, dtype=bool)
    part, sign, tol = pb.partner, pb.sign, pb.tol

    def fun(q, live):
        a = pb.tip[rows[live]]
        pos, jac = part.jacobians(q, (part.tip,))
        b, jb = pos[part.tip], jac[part.tip]
        diff = b - a
        dist = np.maximum(norm3(diff), 1e-300)
        r0 = dist - s[live]
        j0 = np.einsum("ni,nik->nk", diff / dist[:, None], jb)
        hy = sign * (b[:, 1] - a[:, 1]) + tol
        hz = sign * (a[:, 2] - b[:, 2]) + tol
        jy = np.where((hy > 0)[:, None], sign * jb[:, 1], 0.0)
        jz = np.where((hz > 0)[:, None], -sign * jb[:, 2], 0.0)
        res = np.stack([r0, np.maximum(hy, 0.0), np.maximum(hz, 0.0)], axis=1)
        return res, np.stack([j0, jy, jz], axis=1)

    q, _ = _solve(fun, q0, pb.lower[rows], pb.upper[rows], tol / 2)
    return q, holds(pb, rows, q, s)


def touch(target, partner, grid, tree, lower, upper, seeds, tol, limit=np.inf):
    """Minimise ``|p_tip(q) - target|`` over the box ``[lower, upper]`` (per row) from the ``seeds``
    grid tips nearest each target (after the nearest, only those within ``limit`` of it).
    Returns the best ``q`` (n, k) and its distance (n,)."""
    n, k = target.shape[0], grid.q.shape[1]
    if n == 0:
        return np.zeros((0, k)), np.zeros(0)
    kk = min(seeds, grid.q.shape[0])
    gap, near = tree.query(target, k=kk)
    near = np.asarray(near).reshape(n, kk)
    far = np.asarray(gap).reshape(n, kk) > limit
    far[:, 0] = False
    rep = np.repeat(np.arange(n), kk)

    def fun(q, live):
        pos, jac = partner.jacobians(q, (partner.tip,))
        return pos[partner.tip] - target[rep[live]], jac[partner.tip]

    # One start at a time: a later start runs only for the targets the earlier ones missed.
    q = grid.q[near.reshape(-1)].astype(float)
    cost = np.full(n * kk, np.inf)
    open_ = np.arange(n)
    for r in range(kk):
        open_ = open_[~far[open_, r]]
        if open_.size == 0:
            break
        idx = open_ * kk + r
        qr, cr = _solve(lambda x, live, idx=idx: fun(x, idx[live]), q[idx], lower[rep[idx]], upper[rep[idx]],
                        tol / 2)
        q[idx], cost[idx] = qr, cr
        open_ = open_[cr >= tol / 2]
        if open_.size == 0:
            break
    cost = cost.reshape(n, kk)
    best = np.argmin(cost, axis=1)
    return q.reshape(n, kk, k)[np.arange(n), best], cost[np.arange(n), best]


def _solve(fun, q0, lower, upper, tol):
    """``box_least_squares`` in two stages: after ``PROBE`` iterations only the starts that have
    cut their residual by at least ``1 - PROGRESS`` go on. Most starts lead nowhere (their
    sample has no partner at that span), and they would otherwise take all the iterations."""
    first = box_least_squares(fun, q0, lower, upper, tol=tol, max_iter=PROBE)
    go = np.flatnonzero((first.cost >= tol) & (first.cost <= PROGRESS * first.start))
    q, cost = first.q, first.cost
    if go.size:
        more = box_least_squares(lambda x, live: fun(x, go[live]), q[go], lower[go], upper[go],
                                 tol=tol, max_iter=ITERATIONS - PROBE)
        q[go], cost[go] = more.q, more.cost
    return q, cost

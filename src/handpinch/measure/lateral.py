"""Converged lateral pinch: Algorithm 2's conditions met exactly, the partner in its continuous box.

A thumb point ``p_lat = p_jt + s1 (p_et - p_jt)`` and an index point ``p_lai = a_k + s2 (b_k - a_k)``
on phalanx ``k`` form a lateral pinch at span ``d`` when ``|p_lat - p_lai| = d``,
``p_lat.y >= p_lai.y`` and ``min(a_k.x, b_k.x) <= p_lat.x <= max(a_k.x, b_k.x)``. A sample of one
digit counts at ``(d, k)`` when SOME configuration of the other digit in its joint box and some
``s1, s2`` in ``[0, 1]`` meet the three conditions.

For fixed configurations of both digits the conditions on ``(s1, s2)`` are linear (the x
condition bounds ``s1``, the y condition is a half-plane), so the feasible set is a convex
polygon, and the distance, a norm of an affine map, is convex on it: the distances it reaches
form exactly the interval ``[min, max]`` over the polygon (a vertex gives the max, a 2x2 solve or
an edge the min). This makes the paper's sampling of 11 points per segment exact, and the
level crossing along ``s1`` and ``s2`` a bisection on the segment from the minimiser to the
maximiser, which stays in the polygon. Per partner grid node:

* proof (lower bound): ``d`` lies in the node's interval; the point is found by bisection and
  every condition is checked again on the positions (the polygon is shrunk by ``contact_tol /
  1000`` so rounding cannot push the point out). Where no node's interval holds ``d`` but the
  span is not excluded, projected Levenberg-Marquardt (``solve.box_least_squares``) on the
  residual ``[distance - d, y and x hinge violations]`` moves the partner joints and ``s1, s2``
  from the nodes nearest ``d``, and the end configuration is proven the same exact way.
* exclusion (upper bound): a configuration of the partner's box lies within the covering radius
  ``h_j`` of a node along every joint, so each partner point moves at most
  ``rho = sum_j L_j h_j`` from the node's (``ChainModel.point_lipschitz``). Relaxing the x and y
  conditions by ``rho`` gives a larger polygon; a cell can hold a solution only if ``d`` lies
  within ``rho`` of that polygon's interval. The covering needs the seeds to be a product grid;
  other seeds exclude nothing.

Accepted proofs meet ``| |p_lat - p_lai| - d | <= contact_tol`` (bisection gives about 1e-15
relative) and the y and x conditions exactly. ``contact_tol`` is in model units, default 1e-9
times the largest point Lipschitz bound of the two digits (about 1e-9 hand lengths per radian).
A cheap screen (x ranges, y extremes, bounding spheres) keeps a pair of segments away from the
polygon computation unless it can decide a span still open.
"""

from __future__ import annotations

from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from ..errors import OptionError
from .chain import ChainModel
from .solve import box_least_squares

_SCREEN = 1 << 19  # row x node pairs screened at once (a few 4 MB arrays)
_PAIRS = 1 << 16  # pairs per polygon computation (about 60 work arrays of this length)
_ROWS = 256  # samples per progress step
_QUICK, _LONG = 15, 30  # least-squares iterations: every start, then those still improving


@dataclass(frozen=True, eq=False)
class SpanSearch:
    """Proofs and exclusions per span (and, for lateral pinch, per index phalanx).

    Attributes
    ----------
    spans : (S,) model units.
    proven : (S, K, N) bool, a partner configuration was found (lower bound).
    possible : (S, K, N) bool, not excluded (upper bound); proven implies possible.
    partner_q : (S, K, N, kB) the partner configuration of each proof, NaN where not proven.
    extra : ``s1``, ``s2`` (S, K, N): the segment parameters of each proof, NaN where not proven.
    """

    spans: np.ndarray
    proven: np.ndarray
    possible: np.ndarray
    partner_q: np.ndarray
    extra: dict = field(default_factory=dict)


@dataclass(frozen=True)
class _Segs:
    """Segments ``p0 + s (p1 - p0)``, one per row, with what the screen reads."""

    p0: np.ndarray
    u: np.ndarray

    @property
    def p1(self) -> np.ndarray:
        return self.p0 + self.u

    def take(self, idx: np.ndarray) -> _Segs:
        return _Segs(self.p0[idx], self.u[idx])

    def screen(self) -> tuple[np.ndarray, ...]:
        """Midpoints, half lengths, x range, y range."""
        p1 = self.p1
        return ((self.p0 + p1) / 2, np.linalg.norm(self.u, axis=1) / 2,
                np.minimum(self.p0[:, 0], p1[:, 0]), np.maximum(self.p0[:, 0], p1[:, 0]),
                np.minimum(self.p0[:, 1], p1[:, 1]), np.maximum(self.p0[:, 1], p1[:, 1]))


def _segs(pos: dict[str, np.ndarray], a: str, b: str) -> _Segs:
    return _Segs(pos[a], pos[b] - pos[a])


def _dot(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    return np.einsum("ij,ij->i", a, b)


def _intervals(t: _Segs, i: _Segs, rho) -> tuple[np.ndarray, ...]:
    """The polygon's distance interval (see ``_polygon``); degenerate rows divide by zero harmlessly."""
    with np.errstate(all="ignore"):
        return _polygon(t, i, rho)


def _polygon(t: _Segs, i: _Segs, rho) -> tuple[np.ndarray, ...]:
    """Distances ``|p(s1) - q(s2)|`` reached on the lateral polygon, each condition relaxed by ``rho``.

    ``t`` is the thumb segment, ``i`` the index one (rows paired). Returns ``feasible`` (n,),
    ``lo``, ``hi`` (n,) and their points ``s_lo``, ``s_hi`` (n, 2); ``rho < 0`` shrinks the polygon.
    """
    c, u, w = t.p0 - i.p0, t.u, i.u
    a1, b1 = _x_range(t, i, rho)
    n = len(c)
    zero, one = np.zeros(n), np.ones(n)
    # Constraints g . s >= h: s1 >= a1, s1 <= b1, s2 >= 0, s2 <= 1, y condition.
    alpha, beta, gamma = u[:, 1], -w[:, 1], -rho - c[:, 1]
    cons = [(one, zero, a1), (-one, zero, -b1), (zero, one, zero), (zero, -one, -one), (alpha, beta, gamma)]
    nrm = np.hypot(alpha, beta)
    with np.errstate(divide="ignore", invalid="ignore"):
        hx, hy = np.where(nrm > 0, alpha / nrm, 0.0), np.where(nrm > 0, beta / nrm, 0.0)
        hc = np.where(nrm > 0, gamma / nrm, 0.0)
    # The y condition's boundary meets the unit square only within sqrt(2) of the origin.
    near = (nrm > 0) & (np.abs(hc) <= 2.0)
    hc = np.where(near, hc, 0.0)
    lines = [((a1, zero), (zero, one)), ((b1, zero), (zero, one)), ((zero, zero), (one, zero)),
             ((zero, one), (one, zero)), ((hc * hx, hc * hy), (-hy, hx))]
    lo, hi = np.full(n, np.inf), np.full(n, -np.inf)
    s_lo, s_hi = np.zeros((n, 2)), np.zeros((n, 2))
    feasible = np.zeros(n, dtype=bool)
    for li, ((o1, o2), (e1, e2)) in enumerate(lines):
        t0, t1_ = np.full(n, -np.inf), np.full(n, np.inf)
        ok = near.copy() if li == 4 else np.ones(n, dtype=bool)
        for cj, (g1, g2, h) in enumerate(cons):
            if cj == li:
                continue
            a, b = g1 * e1 + g2 * e2, h - (g1 * o1 + g2 * o2)
            with np.errstate(divide="ignore", invalid="ignore"):
                r = b / a
            t0 = np.where(a > 0, np.maximum(t0, r), t0)
            t1_ = np.where(a < 0, np.minimum(t1_, r), t1_)
            ok &= (a != 0) | (b <= 0)
        ok &= t0 <= t1_
        feasible |= ok
        m = c + o1[:, None] * u - o2[:, None] * w
        nv = e1[:, None] * u - e2[:, None] * w
        nn, mn = _dot(nv, nv), _dot(m, nv)
        with np.errstate(divide="ignore", invalid="ignore"):
            tm = np.where(nn > 0, -mn / nn, t0)
        for tt, is_min in ((t0, False), (t1_, False), (np.clip(tm, t0, t1_), True)):
            tt = np.where(ok, tt, 0.0)
            f = np.linalg.norm(m + tt[:, None] * nv, axis=1)
            s = np.stack([o1 + tt * e1, o2 + tt * e2], axis=1)
            better_lo = ok & (f < lo)
            lo, s_lo = np.where(better_lo, f, lo), np.where(better_lo[:, None], s, s_lo)
            if not is_min:
                better_hi = ok & (f > hi)
                hi, s_hi = np.where(better_hi, f, hi), np.where(better_hi[:, None], s, s_hi)
    # The unconstrained minimiser, when it lies inside the polygon.
    uu, ww, uw = _dot(u, u), _dot(w, w), _dot(u, w)
    det = uu * ww - uw * uw
    with np.errstate(divide="ignore", invalid="ignore"):
        cu, cw = _dot(c, u), _dot(c, w)
        s1 = (-cu * ww + cw * uw) / det
        s2 = (cw * uu - cu * uw) / det
    inner = (det > 1e-12 * uu * ww) & (s1 >= a1) & (s1 <= b1) & (s2 >= 0) & (s2 <= 1)
    inner &= alpha * s1 + beta * s2 >= gamma
    f = np.linalg.norm(c + np.where(inner, s1, 0)[:, None] * u - np.where(inner, s2, 0)[:, None] * w, axis=1)
    better = inner & (f < lo)
    lo = np.where(better, f, lo)
    s_lo = np.where(better[:, None], np.stack([s1, s2], axis=1), s_lo)
    return feasible, lo, hi, s_lo, s_hi


def _x_range(t: _Segs, i: _Segs, rho) -> tuple[np.ndarray, np.ndarray]:
    """The ``s1`` range ``[a1, b1]`` of ``[0, 1]`` meeting the x condition relaxed by ``rho``."""
    q1x = i.p0[:, 0] + i.u[:, 0]
    x_lo, x_hi = np.minimum(i.p0[:, 0], q1x) - rho, np.maximum(i.p0[:, 0], q1x) + rho
    ux = t.u[:, 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        t1, t2 = (x_lo - t.p0[:, 0]) / ux, (x_hi - t.p0[:, 0]) / ux
    inside = (x_lo <= t.p0[:, 0]) & (t.p0[:, 0] <= x_hi)
    a1 = np.where(ux > 0, t1, np.where(ux < 0, t2, np.where(inside, 0.0, 1.0)))
    b1 = np.where(ux > 0, t2, np.where(ux < 0, t1, np.where(inside, 1.0, 0.0)))
    return np.maximum(a1, 0.0), np.minimum(b1, 1.0)


def _bounds(t: _Segs, i: _Segs, rho) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Cheap enclosure of ``_intervals``: the x condition's ``s1`` range, y at the best corner,
    bounding spheres below and the farthest corner above."""
    a1, b1 = _x_range(t, i, rho)
    c = t.p0 - i.p0
    alpha, beta = t.u[:, 1], -i.u[:, 1]
    y_best = np.maximum(alpha * a1, alpha * b1) + np.maximum(beta, 0.0) + rho + c[:, 1]
    feasible = (a1 <= b1) & (y_best >= 0)
    pa, pb = t.p0 + a1[:, None] * t.u, t.p0 + b1[:, None] * t.u
    q1 = i.p0 + i.u
    hi = np.maximum(np.maximum(_norm(pa - i.p0), _norm(pa - q1)), np.maximum(_norm(pb - i.p0), _norm(pb - q1)))
    lo = _norm((pa + pb - i.p0 - q1) / 2) - _norm(pb - pa) / 2 - _norm(i.u) / 2
    # The gap between the bounding boxes is a lower bound too, and the sharper one near contact.
    gap = np.maximum(np.minimum(pa, pb) - np.maximum(i.p0, q1), np.minimum(i.p0, q1) - np.maximum(pa, pb))
    return feasible, np.maximum(lo, _norm(np.maximum(gap, 0.0))), hi


def _norm(v: np.ndarray) -> np.ndarray:
    return np.sqrt(np.einsum("ij,ij->i", v, v))


def _point(t: _Segs, i: _Segs, s: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    return t.p0 + s[:, :1] * t.u, i.p0 + s[:, 1:] * i.u


def _bisect(t: _Segs, i: _Segs, s_lo: np.ndarray, s_hi: np.ndarray, d: np.ndarray) -> np.ndarray:
    """A point of the segment ``s_lo -> s_hi`` at distance ``d`` (its nearer end if none is)."""
    a, b = np.zeros(len(d)), np.ones(len(d))
    for _ in range(64):
        mid = (a + b) / 2
        p, q = _point(t, i, s_lo + mid[:, None] * (s_hi - s_lo))
        below = np.linalg.norm(p - q, axis=1) < d
        a, b = np.where(below, mid, a), np.where(below, b, mid)
    # The polygon's corners may sit a rounding error outside the unit square.
    return np.clip(s_lo + ((a + b) / 2)[:, None] * (s_hi - s_lo), 0.0, 1.0)


def lateral_holds(p_jt, p_et, a, b, s1, s2, d, tol) -> np.ndarray:
    """Algorithm 2's conditions, distance within ``tol``, at segment parameters ``s1, s2`` (rows)."""
    p_lat = p_jt + np.asarray(s1)[..., None] * (p_et - p_jt)
    p_lai = a + np.asarray(s2)[..., None] * (b - a)
    dist = np.linalg.norm(p_lat - p_lai, axis=-1)
    x = p_lat[..., 0]
    return ((np.abs(dist - d) <= tol) & (p_lat[..., 1] >= p_lai[..., 1])
            & (np.minimum(a[..., 0], b[..., 0]) <= x) & (x <= np.maximum(a[..., 0], b[..., 0])))


def _prove(t: _Segs, i: _Segs, d: np.ndarray, tol: float, shrink: float) -> tuple[np.ndarray, np.ndarray]:
    """Rows where ``d`` is reached exactly on the (shrunk) polygon, and the point ``(s1, s2)``."""
    feasible, lo, hi, s_lo, s_hi = _intervals(t, i, -shrink)
    ok = feasible & (lo - tol <= d) & (d <= hi + tol)
    s = _bisect(t, i, s_lo, s_hi, d)
    ok &= lateral_holds(t.p0, t.p1, i.p0, i.p1, s[:, 0], s[:, 1], d, tol)
    return ok, s


def _open_pairs(open_: np.ndarray, ii: np.ndarray, lo: np.ndarray, hi: np.ndarray,
                spans: np.ndarray) -> np.ndarray:
    """Per pair: may an open span of its row ``ii`` lie in ``[lo, hi]``? Evenly spaced spans are
    located by arithmetic (with 1e-7 of a step to spare, so never fewer), others by a search."""
    cs = np.concatenate([np.zeros((open_.shape[0], 1), dtype=np.int32),
                         np.cumsum(open_, axis=1, dtype=np.int32)], axis=1)
    step = spans[1] - spans[0] if spans.size > 1 else 0.0
    if step > 0 and np.allclose(np.diff(spans), step, rtol=1e-9, atol=0.0):
        with np.errstate(invalid="ignore"):
            a = np.clip(np.ceil((lo - spans[0]) / step - 1e-7), 0, spans.size).astype(np.intp)
            b = np.clip(np.floor((hi - spans[0]) / step + 1e-7) + 1, 0, spans.size).astype(np.intp)
    else:
        a = np.searchsorted(spans, lo, side="left")
        b = np.searchsorted(spans, hi, side="right")
    return cs[ii, b] > cs[ii, a]


@dataclass
class _Open:
    """The search state of one chunk of rows against one phalanx, per row and span."""

    proven: np.ndarray  # (r, S)
    possible: np.ndarray  # (r, S)
    q: np.ndarray  # (r, S, kB) the proof's partner configuration
    s: np.ndarray  # (r, S, 2) its segment parameters
    seed_score: np.ndarray  # (r, S, n) the best starts for the refinement, lowest first
    seed_q: np.ndarray  # (r, S, n, kB)
    seed_s: np.ndarray  # (r, S, n, 2)

    @classmethod
    def empty(cls, r: int, s: int, kb: int, starts: int, exclude: bool) -> _Open:
        return cls(np.zeros((r, s), dtype=bool), np.full((r, s), not exclude),
                   np.full((r, s, kb), np.nan), np.full((r, s, 2), np.nan),
                   np.full((r, s, starts), np.inf), np.zeros((r, s, starts, kb)),
                   np.zeros((r, s, starts, 2)))

    def offer(self, span: int, rows: np.ndarray, score: np.ndarray, q: np.ndarray, s: np.ndarray) -> None:
        """Keep, per row, the ``n`` lowest-scoring starts among the current and the offered ones."""
        keep = score < self.seed_score[rows, span, -1]
        rows, score, q, s = rows[keep], score[keep], q[keep], s[keep]
        if rows.size == 0:
            return
        r, n = self.seed_score.shape[0], self.seed_score.shape[2]
        all_rows = np.concatenate([np.repeat(np.arange(r), n), rows])
        all_score = np.concatenate([self.seed_score[:, span].reshape(-1), score])
        all_q = np.concatenate([self.seed_q[:, span].reshape(r * n, -1), q])
        all_s = np.concatenate([self.seed_s[:, span].reshape(r * n, 2), s])
        order = np.lexsort((all_score, all_rows))
        sorted_rows = all_rows[order]
        rank = np.arange(order.size) - np.searchsorted(sorted_rows, sorted_rows, side="left")
        top = rank < n
        dst, pick = (sorted_rows[top], rank[top]), order[top]
        self.seed_score[dst[0], span, dst[1]] = all_score[pick]
        self.seed_q[dst[0], span, dst[1]] = all_q[pick]
        self.seed_s[dst[0], span, dst[1]] = all_s[pick]


@dataclass(frozen=True)
class _Problem:
    """One phalanx of one group of rows: the segments, the partner's nodes and the tolerances."""

    rows_thumb: bool
    spans: np.ndarray  # (S,) sorted
    nodes: _Segs  # distinct partner segments
    node_q: np.ndarray  # (U, kB) a configuration giving each
    rho: float  # covering bound on partner point motion within a cell
    exclude: bool  # the seeds cover the box (a product grid)
    tol: float
    shrink: float

    def pair(self, rows: _Segs, ii: np.ndarray, uu: np.ndarray) -> tuple[_Segs, _Segs]:
        """Thumb and index segments of the pairs (row ``ii``, node ``uu``)."""
        a, b = rows.take(ii), self.nodes.take(uu)
        return (a, b) if self.rows_thumb else (b, a)


def _scan(problem: _Problem, rows: _Segs, state: _Open) -> None:
    """Every node against every row: proofs at nodes, exclusions per cell, starts for refinement."""
    p = problem
    r, n_nodes = rows.p0.shape[0], p.nodes.p0.shape[0]
    mid_r, half_r, *box_r = rows.screen()
    mid_g, half_g, *box_g = p.nodes.screen()
    width = max(1, _SCREEN // max(r, 1))
    relax = p.rho + p.tol
    # A stride through the nodes finds proofs early, so later chunks screen fewer open spans.
    order = np.random.default_rng(0).permutation(n_nodes)
    for start in range(0, n_nodes, width):
        open_e, open_r = ~state.proven, ~state.possible
        if not (open_e.any() or open_r.any()):
            break
        # A node proves a span near 0 only by touching within contact_tol; such spans are left
        # to the refinement, which starts from the nodes other spans bring in.
        open_e = open_e & (p.spans > 10.0 * p.tol)
        nid = order[start:start + width]
        rb = [v[:, None] for v in box_r]
        gb = [v[None, nid] for v in box_g]
        (txlo, txhi, _, tyhi), (ixlo, ixhi, iylo, _) = (rb, gb) if p.rows_thumb else (gb, rb)
        # x ranges and y extremes first: the distances only of the pairs they leave.
        live = np.asarray(open_e.any(axis=1) | open_r.any(axis=1))[:, None]
        ok = (txhi >= ixlo) & (txlo <= ixhi) & (tyhi >= iylo) & live
        loose = p.exclude and bool(open_r.any())
        if loose:
            ok_r = (txhi >= ixlo - relax) & (txlo <= ixhi + relax) & (tyhi >= iylo - relax) & live
            ii, jj = np.nonzero(ok | ok_r)
        else:
            ii, jj = np.nonzero(ok)
        uu = nid[jj]
        dist = _norm(mid_r[ii] - mid_g[uu])
        reach = half_r[ii] + half_g[uu]
        cand = ok[ii, jj] & _open_pairs(open_e, ii, dist - reach - p.tol, dist + reach + p.tol, p.spans)
        if loose:
            cand |= ok_r[ii, jj] & _open_pairs(open_r, ii, dist - reach - relax, dist + reach + relax, p.spans)
        ii, jj = ii[cand], jj[cand]
        for b0 in range(0, ii.size, _PAIRS):
            _pairs(p, rows, state, ii[b0:b0 + _PAIRS], nid[jj[b0:b0 + _PAIRS]])


def _pairs(p: _Problem, rows: _Segs, state: _Open, ii: np.ndarray, uu: np.ndarray) -> None:
    """Exact intervals of the pairs that may prove an open span, relaxed ones of those that may
    make an open span possible: proofs, exclusions and starts for the refinement."""
    t, i = p.pair(rows, ii, uu)
    fb, lb, hb = _bounds(t, i, 0.0)
    exact = fb & _open_pairs(~state.proven, ii, lb - p.tol, hb + p.tol, p.spans)
    if exact.any():
        _exact(p, state, ii[exact], uu[exact], t.take(exact), i.take(exact))
    if p.exclude:
        relax = p.rho + p.tol
        fb, lb, hb = _bounds(t, i, relax)
        loose = fb & _open_pairs(~state.possible, ii, lb - relax, hb + relax, p.spans)
        if loose.any():
            _relaxed(p, state, ii[loose], uu[loose], t.take(loose), i.take(loose))


def _exact(p: _Problem, state: _Open, ii: np.ndarray, uu: np.ndarray, t: _Segs, i: _Segs) -> None:
    fe, le, he, sle, she = _intervals(t, i, -p.shrink)
    for s, d in enumerate(p.spans):
        open_ = fe & ~state.proven[ii, s]
        cov = open_ & (le - p.tol <= d) & (d <= he + p.tol)
        if cov.any():
            j = np.flatnonzero(cov)
            j = j[np.unique(ii[j], return_index=True)[1]]
            sj = _bisect(t.take(j), i.take(j), sle[j], she[j], np.full(j.size, d))
            good = lateral_holds(t.p0[j], t.p1[j], i.p0[j], i.p1[j], sj[:, 0], sj[:, 1], d, p.tol)
            j, sj = j[good], sj[good]
            state.proven[ii[j], s] = True
            state.possible[ii[j], s] |= p.exclude  # the relaxed polygon holds the exact one
            state.q[ii[j], s] = p.node_q[uu[j]]
            state.s[ii[j], s] = sj
        # Starts for the refinement: the nodes nearest d on the exact polygon.
        j = np.flatnonzero(open_ & ~state.proven[ii, s])
        if j.size:
            low = le[j] >= d
            state.offer(s, ii[j], np.maximum(np.maximum(le[j] - d, d - he[j]), 0.0), p.node_q[uu[j]],
                        np.where(low[:, None], sle[j], she[j]))


def _relaxed(p: _Problem, state: _Open, ii: np.ndarray, uu: np.ndarray, t: _Segs, i: _Segs) -> None:
    relax = p.rho + p.tol
    fr, lr, hr, slr, shr = _intervals(t, i, relax)
    for s, d in enumerate(p.spans):
        cov = fr & (lr - relax <= d) & (d <= hr + relax) & ~state.possible[ii, s]
        state.possible[ii[cov], s] = True
        # Starts from nodes that meet the conditions only relaxed, ranked with the exact ones by
        # how far (model units) the start is from the span plus how far it violates x and y.
        j = np.flatnonzero(cov & ~state.proven[ii, s])
        if j.size:
            low = lr[j] >= d
            start = np.where(low[:, None], slr[j], shr[j])
            gap = np.maximum(np.maximum(lr[j] - d, d - hr[j]), 0.0)
            state.offer(s, ii[j], gap + _violation(t.take(j), i.take(j), start), p.node_q[uu[j]], start)


def _violation(t: _Segs, i: _Segs, s: np.ndarray) -> np.ndarray:
    """How far the points at ``s`` are from meeting the y and x conditions (model units)."""
    p, q = _point(t, i, s)
    q1x = i.p0[:, 0] + i.u[:, 0]
    return (np.maximum(q[:, 1] - p[:, 1], 0.0) + np.maximum(np.minimum(i.p0[:, 0], q1x) - p[:, 0], 0.0)
            + np.maximum(p[:, 0] - np.maximum(i.p0[:, 0], q1x), 0.0))


@dataclass(frozen=True)
class _Partner:
    """The partner chain, the frames of its segment for this phalanx and the row box."""

    chain: ChainModel
    frames: tuple[str, str]
    lower: np.ndarray  # (kB,)
    upper: np.ndarray

    def segs(self, q: np.ndarray) -> _Segs:
        return _segs(self.chain.positions(q, self.frames), *self.frames)


def _residual(p: _Problem, partner: _Partner, fixed: _Segs, d: np.ndarray, margin: float):
    """``[distance - d, y hinge, two x hinges, (p_lat - p_lai at span 0)]`` over ``(q_B, s1, s2)``
    and its Jacobian."""
    kb = partner.chain.dof

    def fun(x: np.ndarray, idx: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        n = x.shape[0]
        pos, jac = partner.chain.jacobians(x[:, :kb], partner.frames)
        a, b = partner.frames
        moving = _Segs(pos[a], pos[b] - pos[a])
        j0 = np.zeros((n, 3, kb + 2))
        j0[:, :, :kb] = jac[a]
        ju = np.zeros((n, 3, kb + 2))
        ju[:, :, :kb] = jac[b] - jac[a]
        zero = np.zeros((n, 3, kb + 2))
        still = fixed.take(idx)
        t, i = (still, moving) if p.rows_thumb else (moving, still)
        jt0, jtu, ji0, jiu = (zero, zero, j0, ju) if p.rows_thumb else (j0, ju, zero, zero)
        s1, s2 = x[:, kb], x[:, kb + 1]
        pl, pi = t.p0 + s1[:, None] * t.u, i.p0 + s2[:, None] * i.u
        jpl = jt0 + s1[:, None, None] * jtu
        jpl[:, :, kb] += t.u
        jpi = ji0 + s2[:, None, None] * jiu
        jpi[:, :, kb + 1] += i.u
        diff = pl - pi
        dist = np.maximum(np.linalg.norm(diff, axis=1), 1e-300)
        r = np.zeros((n, 7))
        jr = np.zeros((n, 7, kb + 2))
        # At span 0 the difference itself is the residual: smooth where the distance is not.
        touch = d[idx] == 0.0
        r[:, 4:] = np.where(touch[:, None], diff, 0.0)
        jr[:, 4:] = np.where(touch[:, None, None], jpl - jpi, 0.0)
        r[:, 0] = np.where(touch, 0.0, dist - d[idx])
        jr[:, 0] = np.where(touch[:, None], 0.0, np.einsum("ni,nik->nk", diff / dist[:, None], jpl - jpi))
        hy = pi[:, 1] - pl[:, 1] + margin
        r[:, 1] = np.maximum(hy, 0.0)
        jr[:, 1] = (hy > 0)[:, None] * (jpi[:, 1] - jpl[:, 1])
        i1x = i.p0[:, 0] + i.u[:, 0]
        first_low = i.p0[:, 0] <= i1x
        jx0, jx1 = ji0[:, 0], ji0[:, 0] + jiu[:, 0]
        jlo = np.where(first_low[:, None], jx0, jx1)
        jhi = np.where(first_low[:, None], jx1, jx0)
        lo_h = np.minimum(i.p0[:, 0], i1x) - pl[:, 0] + margin
        hi_h = pl[:, 0] - np.maximum(i.p0[:, 0], i1x) + margin
        r[:, 2], r[:, 3] = np.maximum(lo_h, 0.0), np.maximum(hi_h, 0.0)
        jr[:, 2] = (lo_h > 0)[:, None] * (jlo - jpl[:, 0])
        jr[:, 3] = (hi_h > 0)[:, None] * (jpl[:, 0] - jhi)
        return r, jr

    return fun


def _verify(p: _Problem, partner: _Partner, rows: _Segs, ii: np.ndarray, q: np.ndarray,
            d: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Rows whose partner configuration ``q`` forms the pinch exactly, and the ``(s1, s2)`` found."""
    q = np.clip(q, partner.lower, partner.upper)
    moving, still = partner.segs(q), rows.take(ii)
    t, i = (still, moving) if p.rows_thumb else (moving, still)
    return _prove(t, i, d, p.tol, p.shrink)


def _refine(p: _Problem, partner: _Partner, rows: _Segs, state: _Open) -> None:
    """Least squares from the best starts of every span not proven but not excluded either,
    one start at a time: a later start runs only where the earlier ones failed."""
    kb = partner.chain.dof
    lower = np.concatenate([partner.lower, [0.0, 0.0]])
    upper = np.concatenate([partner.upper, [1.0, 1.0]])
    for m in range(state.seed_score.shape[2]):
        ri, si = np.nonzero(state.possible & ~state.proven & np.isfinite(state.seed_score[:, :, m]))
        if ri.size == 0:
            return
        d = p.spans[si]
        x0 = np.concatenate([state.seed_q[ri, si, m], state.seed_s[ri, si, m]], axis=1)
        # Hinges with a margin of two tolerances: a solved row meets y and x with one to spare.
        fun = _residual(p, partner, rows.take(ri), d, 2.0 * p.tol)
        start = np.linalg.norm(fun(x0, np.arange(ri.size))[0], axis=1)
        sol = box_least_squares(fun, x0, lower, upper, tol=p.tol, max_iter=_QUICK)
        # A start that has not halved its residual by then sits at a positive local minimum (most
        # spans a node could not prove are out of reach): only the others go on.
        go = np.flatnonzero((sol.cost >= p.tol) & (sol.cost < 0.5 * start))
        q = sol.q.copy()
        if go.size:
            more = box_least_squares(lambda x, idx: fun(x, go[idx]), sol.q[go], lower, upper,
                                     tol=p.tol, max_iter=_LONG)
            q[go] = more.q
        ok, s = _verify(p, partner, rows, ri, q[:, :kb], d)
        state.proven[ri[ok], si[ok]] = True
        state.q[ri[ok], si[ok]] = np.clip(q[ok, :kb], partner.lower, partner.upper)
        state.s[ri[ok], si[ok]] = s[ok]


def _distinct(segs: _Segs) -> np.ndarray:
    """First row of each distinct segment (a phalanx depends on few joints, so many repeat)."""
    bits = np.ascontiguousarray(np.concatenate([segs.p0, segs.u], axis=1)).view(np.uint64)
    return np.sort(np.unique(bits, axis=0, return_index=True)[1])


def _covering(nodes: np.ndarray, lower: np.ndarray, upper: np.ndarray) -> np.ndarray | None:
    """(kB,) per joint, the farthest a configuration of the box can be from the nearest node value,
    when the nodes are a product grid; None otherwise (the nodes then cover nothing provably)."""
    values = [np.unique(nodes[:, j]) for j in range(nodes.shape[1])]
    if nodes.shape[0] != np.prod([v.size for v in values]):
        return None
    out = np.zeros(len(values))
    for j, v in enumerate(values):
        gaps = np.diff(v)
        out[j] = max(v[0] - lower[j], upper[j] - v[-1], gaps.max() / 2 if gaps.size else 0.0)
    return out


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
    segment_frames = [(index.points[k], index.points[k + 1]) for k in range(k_count)]
    thumb_frames = (thumb.distal, thumb.tip)
    spos = sample.positions(q, thumb_frames if sample_is_thumb else index.points)
    out = _Output.empty(d.size, k_count, n, kb)
    boxes, group = np.unique(np.concatenate([lo_rows, hi_rows], axis=1), axis=0, return_inverse=True)
    done = 0
    for g, box in enumerate(boxes):
        lower, upper = box[:kb], box[kb:]
        nodes = np.unique(np.clip(seeds, lower, upper), axis=0)
        cover = _covering(nodes, lower, upper)
        problems = []
        cache: dict[tuple[str, str], _Segs] = {}
        for k in range(k_count):
            frames = segment_frames[k] if sample_is_thumb else thumb_frames
            part = _Partner(partner, frames, lower, upper)
            segs = cache[frames] if frames in cache else cache.setdefault(frames, part.segs(nodes))
            first = _distinct(segs)
            lip = np.maximum(partner.point_lipschitz(frames[0]), partner.point_lipschitz(frames[1]))
            rho = float(lip @ cover) if cover is not None else 0.0
            problems.append((part, _Problem(sample_is_thumb, d, segs.take(first), nodes[first], rho,
                                            cover is not None, tol, tol * 1e-3)))
        members = np.flatnonzero(group.reshape(-1) == g)
        for c0 in range(0, members.size, _ROWS):
            chunk = members[c0:c0 + _ROWS]
            for k, (part, prob) in enumerate(problems):
                frames = thumb_frames if sample_is_thumb else segment_frames[k]
                rows = _segs({f: v[chunk] for f, v in spos.items()}, *frames)
                state = _Open.empty(chunk.size, d.size, kb, starts, prob.exclude)
                if known is not None:
                    _recheck(prob, part, rows, state, known, order, k, chunk)
                _scan(prob, rows, state)
                _refine(prob, part, rows, state)
                out.store(k, chunk, order, state)
            done += chunk.size
            if progress is not None:
                progress(done)
    return SpanSearch(d_in.copy(), out.proven, out.possible, out.q, {"s1": out.s1, "s2": out.s2})


def _recheck(p: _Problem, partner: _Partner, rows: _Segs, state: _Open, known: SpanSearch,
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

    def store(self, k: int, chunk: np.ndarray, order: np.ndarray, state: _Open) -> None:
        """Write a chunk's state back in the caller's span order."""
        at = (order[:, None], k, chunk[None, :])
        self.proven[at] = state.proven.T
        self.possible[at] = state.possible.T
        self.q[at] = state.q.transpose(1, 0, 2)
        self.s1[at] = state.s[:, :, 0].T
        self.s2[at] = state.s[:, :, 1].T

"""The numpy node pass of the converged lateral search, on the numpy polygon, and its numpy
screen: the definitions the compiled pass and screen (``handpinch.measure._lateral_nodes``,
``_lateral_screen``) must match bit for bit. Tests swap them in for ``_lateral_search._pairs`` and ``_candidates``."""

from __future__ import annotations

import numpy as np

from handpinch.measure._lateral_polygon import (
    Segs,
    bisect,
    enclosure,
    lateral_holds,
    norm,
    polygon,
    violation,
)
from handpinch.measure._lateral_search import Open, Problem, span_grid


def _enclosure(t: Segs, i: Segs, rho: float):
    with np.errstate(all="ignore"):
        return enclosure(t, i, rho)


def _polygon(t: Segs, i: Segs, rho: float):
    with np.errstate(all="ignore"):
        return polygon(t, i, rho)


def offer(self: Open, span: int, rows: np.ndarray, score: np.ndarray, q: np.ndarray, s: np.ndarray) -> None:
    """Keep, per row, the ``n`` lowest-scoring starts among the current and the offered ones."""
    keep = score < self.seed_score[rows, span, -1]
    rows, score, q, s = rows[keep], score[keep], q[keep], s[keep]
    if rows.size == 0:
        return
    # Only the rows offered to: their kept starts first, then the offers, as one sort.
    n = self.seed_score.shape[2]
    mine = np.unique(rows)
    all_rows = np.concatenate([np.repeat(mine, n), rows])
    all_score = np.concatenate([self.seed_score[mine, span].reshape(-1), score])
    all_q = np.concatenate([self.seed_q[mine, span].reshape(mine.size * n, -1), q])
    all_s = np.concatenate([self.seed_s[mine, span].reshape(mine.size * n, 2), s])
    order = np.lexsort((all_score, all_rows))
    sorted_rows = all_rows[order]
    rank = np.arange(order.size) - np.searchsorted(sorted_rows, sorted_rows, side="left")
    top = rank < n
    dst, pick = (sorted_rows[top], rank[top]), order[top]
    self.seed_score[dst[0], span, dst[1]] = all_score[pick]
    self.seed_q[dst[0], span, dst[1]] = all_q[pick]
    self.seed_s[dst[0], span, dst[1]] = all_s[pick]


def pairs(p: Problem, rows: Segs, state: Open, ii: np.ndarray, uu: np.ndarray) -> None:
    """Exact intervals of the pairs that may prove an open span, relaxed ones of those that may
    make an open span possible: proofs, exclusions and starts for the refinement."""
    a, b = rows.take(ii), p.nodes.take(uu)
    t, i = (a, b) if p.rows_thumb else (b, a)
    fb, lb, hb = _enclosure(t, i, 0.0)
    exact = fb & open_pairs(state.unproven(), ii, lb - p.tol, hb + p.tol, p.spans)
    if exact.any():
        exact_pass(p, state, ii[exact], uu[exact], t.take(exact), i.take(exact))
    if p.exclude:
        relax = p.rho + p.tol
        fb, lb, hb = _enclosure(t, i, relax)
        loose = fb & open_pairs(state.relaxing(), ii, lb - relax, hb + relax, p.spans)
        if loose.any():
            relaxed_pass(p, state, ii[loose], uu[loose], t.take(loose), i.take(loose))


def exact_pass(p: Problem, state: Open, ii: np.ndarray, uu: np.ndarray, t: Segs, i: Segs) -> None:
    fe, le, he, sle, she = _polygon(t, i, -p.shrink)
    for s, d in enumerate(p.spans):
        open_ = fe & ~state.proven[ii, s]
        cov = open_ & (le - p.tol <= d) & (d <= he + p.tol)
        if cov.any():
            j = np.flatnonzero(cov)
            j = j[np.unique(ii[j], return_index=True)[1]]
            sj = bisect(t.take(j), i.take(j), sle[j], she[j], np.full(j.size, d))
            good = lateral_holds(t.p0[j], t.p1[j], i.p0[j], i.p1[j], sj[:, 0], sj[:, 1], d, p.tol)
            j, sj = j[good], sj[good]
            state.proven[ii[j], s] = True
            state.possible[ii[j], s] |= p.exclude  # the relaxed polygon holds the exact one
            state.q[ii[j], s] = p.node_q[uu[j]]
            state.s[ii[j], s] = sj
        # Starts for the refinement: the nodes nearest d on the exact polygon.
        j = np.flatnonzero(open_ & ~state.proven[ii, s])
        if j.size:
            gap = np.maximum(np.maximum(le[j] - d, d - he[j]), 0.0)
            if p.exclude:  # a start in a cell the relaxed bound excludes would have to leave it
                keep = gap <= p.rho + p.tol
                j, gap = j[keep], gap[keep]
            low = le[j] >= d
            offer(state, s, ii[j], gap, p.node_q[uu[j]], np.where(low[:, None], sle[j], she[j]))


def relaxed_pass(p: Problem, state: Open, ii: np.ndarray, uu: np.ndarray, t: Segs, i: Segs) -> None:
    relax = p.rho + p.tol
    fr, lr, hr, slr, shr = _polygon(t, i, relax)
    relaxing = state.relaxing()
    for s, d in enumerate(p.spans):
        hit = fr & (lr - relax <= d) & (d <= hr + relax) & relaxing[ii, s]
        if state.cap:
            rec = np.flatnonzero(hit & ~state.proven[ii, s] & state.provable[ii])
            if rec.size:
                state.cells.append((ii[rec], np.full(rec.size, s), uu[rec]))
                np.add.at(state.count[:, s], ii[rec], 1)
        cov = hit & ~state.possible[ii, s]
        state.possible[ii[cov], s] = True
        # Starts from nodes that meet the conditions only relaxed, ranked with the exact ones by
        # how far (model units) the start is from the span plus how far it violates x and y.
        j = np.flatnonzero(cov & ~state.proven[ii, s] & state.provable[ii])
        if j.size:
            low = lr[j] >= d
            start = np.where(low[:, None], slr[j], shr[j])
            gap = np.maximum(np.maximum(lr[j] - d, d - hr[j]), 0.0)
            offer(state, s, ii[j], gap + violation(t.take(j), i.take(j), start), p.node_q[uu[j]], start)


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


def candidates(p: Problem, live: np.ndarray, nid: np.ndarray, screen_r, screen_g, open_e: np.ndarray,
               open_r: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """``_lateral_search._candidates`` in numpy: the screen over the whole (live, nid) block."""
    (mid_r, half_r, box_r, *_), (mid_g, half_g, box_g, *_) = screen_r, screen_g
    relax = p.rho + p.tol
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
    return ii[cand], uu[cand]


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

"""The direction-cell index behind Algorithm 1: parallel distal directions found by cells, not pairs.

For unit vectors ``|v_t - v_f|^2 = 2 (1 - v_t . v_f)``, so the pairs that pass the parallel test
lie within a chord of ``sqrt(2 eps)``. Directions are bucketed into small power-of-two cells, a
k-d tree over the partners' cell representatives finds candidate cell pairs within a slightly
inflated chord, the cell pairs whose projected intervals cannot meet are dropped
(``candidate_cells``), and each remaining cell pair is evaluated as one dense block with the
exact test of :mod:`handpinch.detect.geometry`. :mod:`handpinch.detect.alignment` drives it.

Of the cell pairs the direction alone finds on Case 4, about three quarters of the member pairs
lie in cell pairs whose segments are too far apart along their common direction to overlap.
"""

from __future__ import annotations

import math
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .geometry import dot3, norm3, unit_directions

CAP = 32  # members per direction cell at most


def chord_radius(eps: float, dev: float = 0.0) -> float:
    """Chord within which every pair passing ``|1 - v_t . v_f| < eps`` must lie.

    ``|v_t - v_f|^2 = |v_t|^2 + |v_f|^2 - 2 v_t . v_f < 2 eps + dev``, where ``dev`` bounds how
    far ``|v_t|^2 + |v_f|^2`` is from 2 (a few ulps, unless a segment is so short that its norm
    is subnormal). ``3e-14`` covers the rounding of the dot product, and the pads the k-d tree's
    own, so the index is a conservative prefilter and the exact test decides.
    """
    return math.sqrt(2.0 * eps + dev * (1.0 + 1e-12) + 3e-14) * (1.0 + 1e-9) + 1e-12


def cell_size(radius: float) -> float:
    """Power-of-two cell edge for bucketing directions: fine relative to the search chord.

    Keys pack 21 bits per coordinate, which bounds the cell below by ``2**-19``.
    """
    return 2.0 ** min(-2, max(-19, math.floor(math.log2(radius / 128.0))))


def spread(cell: float) -> float:
    """Bound on the distance between two directions of one cell: the cube's diagonal.

    ``v / cell`` is exact for a power-of-two ``cell``, so cell membership is exact too.
    """
    return math.sqrt(3.0) * cell * (1.0 + 1e-12)


@dataclass(frozen=True)
class Cells:
    """Configurations bucketed by direction cell; each cell is a run of at most ``CAP`` in ``order``."""

    order: np.ndarray  # configuration indices sorted by cell (non-finite directions dropped)
    v_sorted: np.ndarray  # (kept, 3) directions in that order
    starts: np.ndarray  # first position of each cell in ``order``
    sizes: np.ndarray  # members per cell
    reps: np.ndarray  # (cells, 3) one member's direction per cell
    dev: float  # max | |v|^2 - 1 | over the members


def bucket(v: np.ndarray, cell: float, within: np.ndarray | None = None) -> Cells:
    """Sort the directions ``v`` (n, 3) by cell of edge ``cell``; non-finite ones are dropped.

    ``within`` (n,), if given, orders the members of each cell.
    """
    finite = np.isfinite(v[:, 0] + v[:, 1] + v[:, 2])
    dev = float(np.abs(dot3(v, v) - 1.0)[finite].max(initial=0.0))
    # |v| <= 1 and cell >= 2**-19, so q is in [2**19, 3 * 2**19] for finite v: no clipping.
    scaled = v * (1.0 / cell) + float(1 << 20)
    scaled[~finite] = 0.0
    q = scaled.astype(np.int64)
    key = (q[:, 0] << 42) | (q[:, 1] << 21) | q[:, 2]
    key[~finite] = -1
    order = np.argsort(key) if within is None else np.lexsort((within, key))
    order = order[np.count_nonzero(~finite):]  # -1 keys sort first
    sorted_key = key[order]
    runs = np.flatnonzero(np.concatenate((sorted_key[:1] == sorted_key[:1], sorted_key[1:] != sorted_key[:-1])))
    run_sizes = np.diff(np.append(runs, order.size))
    v_sorted = np.take(v, order, axis=0)  # faster than v[order] for rows
    long = np.flatnonzero(run_sizes > CAP)
    if long.size == 0:
        starts, sizes, reps = runs, run_sizes, v_sorted[runs]
    else:
        # Long runs are cut into cells of CAP members, so dense blocks stay small; the pieces
        # keep their run's representative.
        pieces = np.ones(runs.size, dtype=np.int64)
        pieces[long] = -(-run_sizes[long] // CAP)
        run_of = np.repeat(np.arange(runs.size), pieces)
        k = np.arange(run_of.size) - np.repeat(np.cumsum(pieces) - pieces, pieces)
        starts = runs[run_of] + k * CAP
        sizes = np.minimum(CAP, run_sizes[run_of] - k * CAP)
        reps = v_sorted[runs[run_of]]
    return Cells(order, v_sorted, starts, sizes, reps, dev)


def size_class(n: np.ndarray) -> np.ndarray:
    """Round cell sizes up to 3 significant bits (1..8, 10, 12, 14, 16, 20, ...).

    Cell pairs of one class are evaluated together as dense blocks; rounding keeps the number
    of classes small at a padding cost below 25 %.
    """
    e = np.maximum(0, np.floor(np.log2(np.maximum(n, 1))).astype(np.int64) - 2)
    return -(-n // (1 << e)) * (1 << e)


@dataclass(frozen=True)
class PartnerCells:
    """One partner's configurations indexed by direction cell (``partner_cells``).

    Built on its own, so that each partner can be indexed in its own process; ``stack_partners``
    joins them.
    """

    rows: int  # configurations of the partner
    cell: float  # edge of the direction cells
    order: np.ndarray  # partner row of each sorted position (non-finite directions dropped)
    table: np.ndarray | None  # (9, kept) direction, distal, tip in cell order; None if written to a joined table
    starts: np.ndarray  # first sorted position of each cell
    counts: np.ndarray  # members per cell
    reps: np.ndarray  # (cells, 3) one member's direction per cell
    lo: np.ndarray  # per cell, least ``min(v . distal, v . tip)`` of its members (own direction v)
    hi: np.ndarray  # per cell, greatest ``max(v . distal, v . tip)``
    dev: float  # max | |v|^2 - 1 | over the members
    extent: float  # max |distal|, |tip| over the members


def hulls(lo_sorted: np.ndarray, hi_sorted: np.ndarray, starts: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Per cell, the least ``lo`` and greatest ``hi`` of its members (sorted positions).

    NaN members are left out; a cell whose members are all NaN gets ``(-inf, inf)``, so a bound
    built on the hulls never drops a pair it cannot judge.
    """
    if starts.size == 0:
        return np.zeros(0), np.zeros(0)
    lo = np.fmin.reduceat(lo_sorted, starts)
    hi = np.fmax.reduceat(hi_sorted, starts)
    lo[np.isnan(lo)] = -np.inf
    hi[np.isnan(hi)] = np.inf
    return lo, hi


def partner_cells(distal: np.ndarray, tip: np.ndarray, cell: float, out: np.ndarray | None = None) -> PartnerCells:
    """Index one partner's checked ``(distal, tip)`` positions (float64, (M, 3)) by direction cell.

    Within a cell, members are sorted by their projected interval, so that the cells cut from a
    long run hold nearby segments and their hulls stay narrow. With ``out`` ((9, M), the
    partner's columns of a joined table, ``table_columns``), the table is written there, the
    unused columns NaN, and the part holds none of its own.
    """
    v = unit_directions(distal, tip)
    a1, a2 = dot3(v, distal), dot3(v, tip)
    lo, hi = np.minimum(a1, a2), np.maximum(a1, a2)
    del a1, a2
    c = bucket(v, cell, within=lo)
    lo_c, hi_c = hulls(np.take(lo, c.order), np.take(hi, c.order), c.starts)
    del v, lo, hi
    k = c.order.size
    table = np.empty((9, k)) if out is None else out[:, :k]
    table[0:3] = c.v_sorted.T
    table[3:6] = np.take(distal, c.order, axis=0).T
    table[6:9] = np.take(tip, c.order, axis=0).T
    if out is not None:
        out[:, k:] = np.nan
    norms = np.maximum(norm3(table[3:6].T), norm3(table[6:9].T))
    return PartnerCells(rows=int(distal.shape[0]), cell=cell, order=c.order, table=table if out is None else None,
                        starts=c.starts, counts=c.sizes, reps=c.reps, lo=lo_c, hi=hi_c, dev=c.dev,
                        extent=float(norms.max(initial=0.0)))


def table_columns(rows: Mapping[str, int], table: np.ndarray) -> dict[str, np.ndarray]:
    """Each partner's columns of a joined table of shape ``(9, sum(rows) + 1)``, partners in order."""
    sizes = [int(r) for r in rows.values()]
    if table.shape != (9, sum(sizes) + 1):
        raise ValueError(f"a joined table has shape (9, {sum(sizes) + 1}), got {table.shape}")
    ends = np.cumsum(sizes)
    return {name: table[:, e - m:e] for name, m, e in zip(rows, sizes, ends, strict=True)}


@dataclass(frozen=True)
class Partners:
    """All partners stacked and sorted by cell, so that one tree query serves them all.

    Partner ``p`` owns the sorted positions ``offset[p] .. offset[p] + rows[p]``, of which the
    first ``kept`` are its members; the rest, and the last column ``pad``, are NaN padding.
    """

    names: list[str]
    sizes: list[int]
    order: np.ndarray  # (pad + 1,) stacked row of each sorted position; ``pad`` where none
    table: np.ndarray  # (9, pad + 1) direction, distal joint, tip in cell order; NaN padding
    starts: np.ndarray  # first sorted position of each cell
    counts: np.ndarray  # members per cell
    owner: np.ndarray  # partner index of each cell
    lo: np.ndarray  # per cell, the hull of the members' own-direction projections
    hi: np.ndarray
    dev: float  # max | |v|^2 - 1 | over all partners
    extent: float  # max |distal|, |tip| over all partners
    tree: cKDTree | None

    @property
    def pad(self) -> int:
        """The padding column: NaN, never aligned."""
        return self.table.shape[1] - 1


def stack_partners(rows: Mapping[str, int], parts: Iterable[tuple[str, PartnerCells]],
                   table: np.ndarray | None = None) -> Partners:
    """Join the partners' indices, ``rows`` (name to configurations) in order, ``parts`` in any order.

    ``table`` ((9, sum(rows) + 1)) is the joined table that parts without a table of their own
    were written into (``partner_cells(out=...)``); the others are copied in as they come, so
    only one part need be held beside the joined index.
    """
    names = list(rows)
    sizes = [int(rows[n]) for n in names]
    offsets = dict(zip(names, np.cumsum(sizes) - sizes, strict=True))
    total = int(sum(sizes))
    if table is None:
        table = np.empty((9, total + 1))
    columns = table_columns(rows, table)
    table[:, total] = np.nan  # the padding column
    order = np.full(total + 1, total, dtype=np.int64)
    cells: dict[str, tuple] = {}
    for name, part in parts:
        if part.rows != rows[name]:
            raise ValueError(f"{name}: an index of {part.rows} configurations, expected {rows[name]}")
        o, k = int(offsets[name]), part.order.size
        if part.table is not None:
            columns[name][:, :k] = part.table
            columns[name][:, k:] = np.nan
        order[o:o + k] = part.order + o
        cells[name] = (part.starts + o, part.counts, part.reps, part.lo, part.hi, part.dev, part.extent)
    if cells.keys() != set(names):
        raise ValueError(f"partners indexed: {sorted(cells)}, expected {names}")
    per = [cells[n] for n in names]
    reps = np.vstack([c[2] for c in per])
    return Partners(
        names=names,
        sizes=sizes,
        order=order,
        table=table,
        starts=np.concatenate([c[0] for c in per]),
        counts=np.concatenate([c[1] for c in per]),
        owner=np.concatenate([np.full(c[0].size, p, dtype=np.int64) for p, c in enumerate(per)]),
        lo=np.concatenate([c[3] for c in per]),
        hi=np.concatenate([c[4] for c in per]),
        dev=max(c[5] for c in per),
        extent=max(c[6] for c in per),
        tree=cKDTree(reps) if reps.shape[0] else None,
    )


def overlap_slack(eps: float, dev: float, extent: float) -> float:
    """How far ``v_t . x`` can be from ``v_f . x`` for a pair passing the parallel test.

    ``|v_t - v_f| <= chord_radius(eps, dev)`` for such a pair, so the projections of a point
    ``x`` on the two directions differ by at most that times ``|x| <= extent``; ``1e-12``
    covers the rounding of both dot products and of the bound itself.
    """
    return (chord_radius(eps, dev) + 1e-12) * extent * (1.0 + 1e-9)


def members(starts: np.ndarray, sizes: np.ndarray, width: int, pad: int) -> np.ndarray:
    """(P, width) sorted positions of each cell's members, padded with the index ``pad``."""
    col = np.arange(width)
    return np.where(col < sizes[:, None], starts[:, None] + col, pad)


def pair_test(vt_s: np.ndarray, lo_s: np.ndarray, hi_s: np.ndarray, table: np.ndarray,
          ia: np.ndarray, ib: np.ndarray, eps: float, closed: bool) -> np.ndarray:
    """Algorithm 1's test for the pairs ``(ia, ib)`` (broadcastable index arrays).

    ``vt_s``, ``lo_s``, ``hi_s`` are the reference directions and ``min, max`` of
    ``a1, a2``; ``table`` the partners' directions, distal joints and tips, component-major.
    """
    vt = np.moveaxis(vt_s[:, ia], 0, -1)
    tb = np.moveaxis(table[:, ib], 0, -1)
    parallel = np.abs(1.0 - dot3(vt, tb[..., 0:3])) < eps
    b1 = dot3(vt, tb[..., 3:6])
    b2 = dot3(vt, tb[..., 6:9])
    top = np.minimum(hi_s[ia], np.maximum(b1, b2))
    overlap = top - np.maximum(lo_s[ia], np.minimum(b1, b2))
    return parallel & ((overlap >= 0) if closed else (overlap > 0))


def candidate_cells(rc: Cells, lo_s: np.ndarray, hi_s: np.ndarray, P: Partners, cell: float,
                    eps: float) -> tuple[np.ndarray, np.ndarray]:
    """Pairs ``(reference cell, partner cell)`` that may hold an aligned pair of configurations.

    The k-d tree finds the cell pairs whose directions may pass the parallel test; of those,
    the pairs whose projected intervals cannot meet are dropped. A partner's interval on the
    reference direction ``v_t`` lies within ``overlap_slack`` of its interval on its own
    direction, which the cell's hull bounds, so a dropped pair holds no aligned pair, open or
    closed.
    """
    dev = rc.dev + P.dev
    # Members lie within ``spread`` of their representative, so this chord misses no pair.
    reach = (chord_radius(eps, dev) + 2.0 * spread(cell)) * (1.0 + 1e-9)
    found = cKDTree(rc.reps).sparse_distance_matrix(P.tree, reach, output_type="ndarray")
    gi, gj = found["i"].astype(np.int64), found["j"].astype(np.int64)
    slack = overlap_slack(eps, dev, P.extent)
    if not math.isfinite(slack):
        return gi, gj
    lo, hi = hulls(lo_s, hi_s, rc.starts)
    keep = (lo[gi] <= P.hi[gj] + slack) & (P.lo[gj] - slack <= hi[gi])
    return gi[keep], gj[keep]


def evaluate_block(distal: np.ndarray, tip: np.ndarray, ref_hit: np.ndarray, P: Partners, part_hit: np.ndarray,
           cell: float, eps: float, closed: bool, max_pairs: int) -> np.ndarray:
    """Evaluate one block of reference configurations against every partner, in place.

    ``ref_hit`` (partners, B) and ``part_hit`` (kept + 1,) in the partners' cell order are
    updated; the positions of ``part_hit`` this block set are returned (with repeats). Pairs
    whose two sides ``part_hit`` and the block already hold are skipped, so a position set by
    an earlier block of the same ``part_hit`` may be missing from the return. Data are sorted by cell, so a cell pair is a dense (A, B) block: gathers are paid
    per member, and the per-pair arithmetic is plain broadcasting. A first, cheap pass pairs each
    member with one member of every candidate cell; most detections show up there, and the full
    pass then drops the cell pairs whose members are all detected on both sides.
    """
    vt = unit_directions(distal, tip)
    a1 = dot3(vt, distal)
    a2 = dot3(vt, tip)
    rc = bucket(vt, cell)
    newly: list[np.ndarray] = [np.zeros(0, dtype=np.int64)]
    if rc.starts.size == 0:
        return newly[0]
    n_kept = rc.order.size
    # Sorted reference data with one NaN row at the end for padding: NaN never aligns.
    vt_s = np.empty((3, n_kept + 1))
    vt_s[:, :-1] = rc.v_sorted.T
    vt_s[:, -1] = np.nan
    lo_s = np.append(np.take(np.minimum(a1, a2), rc.order), np.nan)
    hi_s = np.append(np.take(np.maximum(a1, a2), rc.order), np.nan)
    hit_s = np.zeros((ref_hit.shape[0], n_kept + 1), dtype=bool)
    hit_s[:, -1] = True  # padding counts as settled
    flat_hit = hit_s.reshape(-1)
    gi, gj = candidate_cells(rc, lo_s[:-1], hi_s[:-1], P, cell, eps)
    ca, cb = size_class(rc.sizes[gi]), size_class(P.counts[gj])
    by_class = np.lexsort((cb, ca))
    bounds = np.flatnonzero(np.diff(ca[by_class] * 4096 + cb[by_class])) + 1
    pad_b = P.pad
    for full in (False, True):
        for sel in np.split(by_class, bounds):
            if sel.size == 0:
                continue
            A, B = int(ca[sel[0]]), int(cb[sel[0]])
            step = max(1, max_pairs // (A * B if full else max(A, B)))
            for c0 in range(0, sel.size, step):
                s = sel[c0:c0 + step]
                ia = members(rc.starts[gi[s]], rc.sizes[gi[s]], A, n_kept)
                ib = members(P.starts[gj[s]], P.counts[gj[s]], B, pad_b)
                row = P.owner[gj[s]][:, None] * (n_kept + 1)
                if full:
                    todo = ~(flat_hit[row + ia].all(axis=1) & part_hit[ib].all(axis=1))
                    if not todo.all():
                        ia, ib, row = ia[todo], ib[todo], row[todo]
                    ia, ib = ia[:, :, None], ib[:, None, :]
                    row = row[:, :, None]
                elif A >= B:
                    ib = ib[:, np.arange(A) % B]
                else:
                    ia = ia[:, np.arange(B) % A]
                if ia.shape[0] == 0:
                    continue
                hit = pair_test(vt_s, lo_s, hi_s, P.table, ia, ib, eps, closed)
                flat_hit[np.broadcast_to(row + ia, hit.shape)[hit]] = True
                newly.append(np.broadcast_to(ib, hit.shape)[hit])
                part_hit[newly[-1]] = True
    ref_hit[:, rc.order] = hit_s[:, :-1]
    return np.concatenate(newly)

"""The direction-cell index behind Algorithm 1: parallel distal directions found by cells, not pairs.

For unit vectors ``|v_t - v_f|^2 = 2 (1 - v_t . v_f)``, so the pairs that pass the parallel test
lie within a chord of ``sqrt(2 eps)``. Directions are bucketed into small power-of-two cells, a
k-d tree over the partners' cell representatives finds candidate cell pairs within a slightly
inflated chord, and each candidate cell pair is evaluated as one dense block with the exact test
of :mod:`handpinch.detect.geometry`. :mod:`handpinch.detect.alignment` drives it.
"""

from __future__ import annotations

import math
from collections.abc import Mapping
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .geometry import dot3, unit_directions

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


def bucket(v: np.ndarray, cell: float) -> Cells:
    """Sort the directions ``v`` (n, 3) by cell of edge ``cell``; non-finite ones are dropped."""
    finite = np.isfinite(v[:, 0] + v[:, 1] + v[:, 2])
    dev = float(np.abs(dot3(v, v) - 1.0)[finite].max(initial=0.0))
    # |v| <= 1 and cell >= 2**-19, so q is in [2**19, 3 * 2**19] for finite v: no clipping.
    scaled = v * (1.0 / cell) + float(1 << 20)
    scaled[~finite] = 0.0
    q = scaled.astype(np.int64)
    key = (q[:, 0] << 42) | (q[:, 1] << 21) | q[:, 2]
    key[~finite] = -1
    order = np.argsort(key)
    order = order[np.count_nonzero(~finite):]  # -1 keys sort first
    sorted_key = key[order]
    runs = np.flatnonzero(np.concatenate((sorted_key[:1] == sorted_key[:1], sorted_key[1:] != sorted_key[:-1])))
    run_sizes = np.diff(np.append(runs, order.size))
    v_sorted = v[order]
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
class Partners:
    """All partners stacked and sorted by cell, so that one tree query serves them all."""

    names: list[str]
    sizes: list[int]
    order: np.ndarray  # stacked row of each sorted position
    table: np.ndarray  # (9, kept + 1) direction, distal joint, tip in cell order; last column NaN
    starts: np.ndarray  # first sorted position of each cell
    counts: np.ndarray  # members per cell
    owner: np.ndarray  # partner index of each cell
    dev: float  # max | |v|^2 - 1 | over all partners
    tree: cKDTree | None


def stack_partners(partners: Mapping[str, tuple[np.ndarray, np.ndarray]], cell: float) -> Partners:
    """Bucket and stack the partners' checked ``(distal, tip)`` positions (float64, (M, 3))."""
    names = list(partners)
    buckets: list[Cells] = []
    points: list[tuple[np.ndarray, np.ndarray]] = []
    for name in names:
        jf, ef = partners[name]
        buckets.append(bucket(unit_directions(jf, ef), cell))
        points.append((jf, ef))
    rows = np.array([jf.shape[0] for jf, _ in points], dtype=np.int64)
    kept = np.array([b.order.size for b in buckets], dtype=np.int64)
    order = np.concatenate([b.order + o for b, o in zip(buckets, np.cumsum(rows) - rows, strict=True)])
    # Component-major, so that each coordinate of a gathered block is contiguous; the last
    # column is NaN padding.
    table = np.full((9, int(kept.sum()) + 1), np.nan)
    for b, (jf, ef), o in zip(buckets, points, np.cumsum(kept) - kept, strict=True):
        for c, src in enumerate((b.v_sorted, jf, ef)):
            sel = src if src is b.v_sorted else src[b.order]
            table[3 * c:3 * c + 3, o:o + b.order.size] = sel.T
    return Partners(
        names=names,
        sizes=[int(r) for r in rows],
        order=order,
        table=table,
        starts=np.concatenate([b.starts + o for b, o in zip(buckets, np.cumsum(kept) - kept, strict=True)]),
        counts=np.concatenate([b.sizes for b in buckets]),
        owner=np.concatenate([np.full(b.starts.size, p, dtype=np.int64) for p, b in enumerate(buckets)]),
        dev=max(b.dev for b in buckets),
        tree=cKDTree(np.vstack([b.reps for b in buckets])) if order.size else None,
    )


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
    vt_s = np.hstack([rc.v_sorted.T, np.full((3, 1), np.nan)])
    lo_s = np.append(np.minimum(a1, a2)[rc.order], np.nan)
    hi_s = np.append(np.maximum(a1, a2)[rc.order], np.nan)
    hit_s = np.zeros((ref_hit.shape[0], n_kept + 1), dtype=bool)
    hit_s[:, -1] = True  # padding counts as settled
    flat_hit = hit_s.reshape(-1)
    # Members lie within ``spread`` of their representative, so this chord misses no pair.
    reach = (chord_radius(eps, rc.dev + P.dev) + 2.0 * spread(cell)) * (1.0 + 1e-9)
    found = cKDTree(rc.reps).sparse_distance_matrix(P.tree, reach, output_type="ndarray")
    gi, gj = found["i"].astype(np.int64), found["j"].astype(np.int64)
    ca, cb = size_class(rc.sizes[gi]), size_class(P.counts[gj])
    by_class = np.lexsort((cb, ca))
    bounds = np.flatnonzero(np.diff(ca[by_class] * 4096 + cb[by_class])) + 1
    pad_b = P.table.shape[1] - 1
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

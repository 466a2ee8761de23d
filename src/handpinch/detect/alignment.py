"""Distal-phalanx alignment (Algorithm 1): pulp and three-jaw chuck pinch, and its no-thumb variant.

A reference digit's configuration ``t`` and a partner's configuration ``f`` align when their distal
directions ``v = unit(tip - distal)`` are parallel, ``|1 - v_t . v_f| < eps``, and the two distal
segments, projected on the *reference* direction ``v_t``, overlap by ``L > 0`` (``overlap="open"``,
as Algorithm 1) or ``L >= 0`` (``"closed"``, as the text of Sec. 4.1). A configuration is detected
when it aligns with at least one configuration of the other digit.

The paper compares every pair, ``N x M`` tests (16.2 M x 594,000 per finger at Res 3). Here the
parallel test is found with a spatial index instead: for unit vectors
``|v_t - v_f|^2 = 2 (1 - v_t . v_f)``, so parallel pairs lie within a chord of ``sqrt(2 eps)``.
Directions are bucketed into small cells, a k-d tree over the partners' cell representatives
finds candidate cell pairs within a slightly inflated chord, and every candidate pair of
configurations then gets the exact test, with the same arithmetic as the paper's loops (the
shared :mod:`handpinch.detect.geometry`), so the masks equal a brute-force evaluation bit for bit.
Only masks are needed, so pairs whose two sides are both detected already are never evaluated.
"""

from __future__ import annotations

import math
import os
from collections import deque
from collections.abc import Callable, Mapping
from concurrent.futures import ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .. import paper
from .geometry import OVERLAPS, dot3, unit_directions

_PAIR_BYTES = 1024  # working memory per candidate pair in a dense block
_REF_BYTES = 160  # working memory per streamed reference configuration
_CAP = 32  # members per direction cell at most


@dataclass(frozen=True)
class AlignmentResult:
    """Which configurations of a reference digit and of its partners have aligned distal phalanges.

    Attributes
    ----------
    reference : str
        Name of the reference digit: ``"thumb"`` (pulp / three-jaw chuck, Table 12) or
        ``"index"`` (no-thumb pinch, Table 13).
    eps : float
        Parallel tolerance on ``|1 - v_t . v_f|``.
    overlap : str
        ``"open"`` (``L > 0``) or ``"closed"`` (``L >= 0``).
    reference_masks : dict of str to ndarray of bool, shape (N,)
        Per partner name, the reference configurations that align with some configuration of
        that partner.
    partner_masks : dict of str to ndarray of bool, shape (M,)
        Per partner name, its configurations that align with some reference configuration.
    """

    reference: str
    eps: float
    overlap: str
    reference_masks: dict[str, np.ndarray]
    partner_masks: dict[str, np.ndarray]

    @property
    def reference_mask(self) -> np.ndarray:
        """Reference configurations aligned with any partner (the thumb count of Table 12)."""
        return np.logical_or.reduce(list(self.reference_masks.values()))

    def counts(self) -> dict[str, int]:
        """Detected configurations per digit, reference first (one row of Table 12 or 13)."""
        out = {self.reference: int(self.reference_mask.sum())}
        out.update({name: int(m.sum()) for name, m in self.partner_masks.items()})
        return out


def check_points(distal: np.ndarray, tip: np.ndarray, what: str) -> tuple[np.ndarray, np.ndarray]:
    """Return ``distal`` and ``tip`` as float64 arrays of shape (n, 3), or raise ``ValueError``."""
    distal = np.asarray(distal, dtype=np.float64)
    tip = np.asarray(tip, dtype=np.float64)
    if distal.ndim != 2 or distal.shape[1] != 3 or tip.shape != distal.shape:
        raise ValueError(
            f"{what}: distal and tip must both have shape (n, 3), got {distal.shape} and {tip.shape}"
        )
    return distal, tip


def check_options(eps: float, overlap: str) -> float:
    """Validate the tolerance and the overlap rule; return ``eps`` as a float."""
    eps = float(eps)
    if not (math.isfinite(eps) and eps > 0):
        raise ValueError(f"eps must be a finite number > 0, got {eps}")
    if overlap not in OVERLAPS:
        raise ValueError(f"overlap must be one of {OVERLAPS}, got {overlap!r}")
    return eps


def _chord_radius(eps: float, dev: float = 0.0) -> float:
    """Chord within which every pair passing ``|1 - v_t . v_f| < eps`` must lie.

    ``|v_t - v_f|^2 = |v_t|^2 + |v_f|^2 - 2 v_t . v_f < 2 eps + dev``, where ``dev`` bounds how
    far ``|v_t|^2 + |v_f|^2`` is from 2 (a few ulps, unless a segment is so short that its norm
    is subnormal). ``3e-14`` covers the rounding of the dot product, and the pads the k-d tree's
    own, so the index is a conservative prefilter and the exact test decides.
    """
    return math.sqrt(2.0 * eps + dev * (1.0 + 1e-12) + 3e-14) * (1.0 + 1e-9) + 1e-12


def _cell_size(radius: float) -> float:
    """Power-of-two cell edge for bucketing directions: fine relative to the search chord.

    Keys pack 21 bits per coordinate, which bounds the cell below by ``2**-19``.
    """
    return 2.0 ** min(-2, max(-19, math.floor(math.log2(radius / 128.0))))


def _spread(cell: float) -> float:
    """Bound on the distance between two directions of one cell: the cube's diagonal.

    ``v / cell`` is exact for a power-of-two ``cell``, so cell membership is exact too.
    """
    return math.sqrt(3.0) * cell * (1.0 + 1e-12)


@dataclass(frozen=True)
class _Cells:
    """Configurations bucketed by direction cell; each cell is a run of at most ``_CAP`` in ``order``."""

    order: np.ndarray  # configuration indices sorted by cell (non-finite directions dropped)
    v_sorted: np.ndarray  # (kept, 3) directions in that order
    starts: np.ndarray  # first position of each cell in ``order``
    sizes: np.ndarray  # members per cell
    reps: np.ndarray  # (cells, 3) one member's direction per cell
    dev: float  # max | |v|^2 - 1 | over the members


def _bucket(v: np.ndarray, cell: float) -> _Cells:
    finite = np.isfinite(v[:, 0] + v[:, 1] + v[:, 2])
    dev = float(np.abs(dot3(v, v) - 1.0)[finite].max(initial=0.0))
    # |v| <= 1 and cell >= 2**-19, so q is in [2**19, 3 * 2**19] for finite v: no clipping.
    q = v * (1.0 / cell) + float(1 << 20)
    q[~finite] = 0.0
    q = q.astype(np.int64)
    key = (q[:, 0] << 42) | (q[:, 1] << 21) | q[:, 2]
    key[~finite] = -1
    order = np.argsort(key)
    order = order[np.count_nonzero(~finite):]  # -1 keys sort first
    sorted_key = key[order]
    runs = np.flatnonzero(np.concatenate((sorted_key[:1] == sorted_key[:1], sorted_key[1:] != sorted_key[:-1])))
    run_sizes = np.diff(np.append(runs, order.size))
    v_sorted = v[order]
    long = np.flatnonzero(run_sizes > _CAP)
    if long.size == 0:
        starts, sizes, reps = runs, run_sizes, v_sorted[runs]
    else:
        # Long runs are cut into cells of _CAP members, so dense blocks stay small; the pieces
        # keep their run's representative.
        pieces = np.ones(runs.size, dtype=np.int64)
        pieces[long] = -(-run_sizes[long] // _CAP)
        run_of = np.repeat(np.arange(runs.size), pieces)
        k = np.arange(run_of.size) - np.repeat(np.cumsum(pieces) - pieces, pieces)
        starts = runs[run_of] + k * _CAP
        sizes = np.minimum(_CAP, run_sizes[run_of] - k * _CAP)
        reps = v_sorted[runs[run_of]]
    return _Cells(order, v_sorted, starts, sizes, reps, dev)


def _size_class(n: np.ndarray) -> np.ndarray:
    """Round cell sizes up to 3 significant bits (1..8, 10, 12, 14, 16, 20, ...).

    Cell pairs of one class are evaluated together as dense blocks; rounding keeps the number
    of classes small at a padding cost below 25 %.
    """
    e = np.maximum(0, np.floor(np.log2(np.maximum(n, 1))).astype(np.int64) - 2)
    return -(-n // (1 << e)) * (1 << e)


@dataclass(frozen=True)
class _Partners:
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


def _stack_partners(partners: Mapping[str, tuple[np.ndarray, np.ndarray]], cell: float) -> _Partners:
    names = list(partners)
    if not names:
        raise ValueError("partners is empty: give at least one partner digit")
    buckets, points = [], []
    for name in names:
        jf, ef = check_points(*partners[name], name)
        buckets.append(_bucket(unit_directions(jf, ef), cell))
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
    return _Partners(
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


def _members(starts: np.ndarray, sizes: np.ndarray, width: int, pad: int) -> np.ndarray:
    """(P, width) sorted positions of each cell's members, padded with the index ``pad``."""
    col = np.arange(width)
    return np.where(col < sizes[:, None], starts[:, None] + col, pad)


def _test(vt_s, lo_s, hi_s, table, ia, ib, eps: float, closed: bool) -> np.ndarray:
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


def _block(distal, tip, ref_hit, P: _Partners, part_hit, cell, eps, closed, max_pairs):
    """Evaluate one block of reference configurations against every partner, in place.

    ``ref_hit`` (partners, B) and ``part_hit`` (kept + 1,) in the partners' cell order are
    updated. Data are sorted by cell, so a cell pair is a dense (A, B) block: gathers are paid
    per member, and the per-pair arithmetic is plain broadcasting. A first, cheap pass pairs each
    member with one member of every candidate cell; most detections show up there, and the full
    pass then drops the cell pairs whose members are all detected on both sides.
    """
    vt = unit_directions(distal, tip)
    a1 = dot3(vt, distal)
    a2 = dot3(vt, tip)
    rc = _bucket(vt, cell)
    if rc.starts.size == 0:
        return
    n_kept = rc.order.size
    # Sorted reference data with one NaN row at the end for padding: NaN never aligns.
    vt_s = np.hstack([rc.v_sorted.T, np.full((3, 1), np.nan)])
    lo_s = np.append(np.minimum(a1, a2)[rc.order], np.nan)
    hi_s = np.append(np.maximum(a1, a2)[rc.order], np.nan)
    hit_s = np.zeros((ref_hit.shape[0], n_kept + 1), dtype=bool)
    hit_s[:, -1] = True  # padding counts as settled
    flat_hit = hit_s.reshape(-1)
    # Members lie within ``_spread`` of their representative, so this chord misses no pair.
    reach = (_chord_radius(eps, rc.dev + P.dev) + 2.0 * _spread(cell)) * (1.0 + 1e-9)
    found = cKDTree(rc.reps).sparse_distance_matrix(P.tree, reach, output_type="ndarray")
    gi, gj = found["i"].astype(np.int64), found["j"].astype(np.int64)
    ca, cb = _size_class(rc.sizes[gi]), _size_class(P.counts[gj])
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
                ia = _members(rc.starts[gi[s]], rc.sizes[gi[s]], A, n_kept)
                ib = _members(P.starts[gj[s]], P.counts[gj[s]], B, pad_b)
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
                hit = _test(vt_s, lo_s, hi_s, P.table, ia, ib, eps, closed)
                flat_hit[np.broadcast_to(row + ia, hit.shape)[hit]] = True
                part_hit[np.broadcast_to(ib, hit.shape)[hit]] = True
    ref_hit[:, rc.order] = hit_s[:, :-1]


def detect_alignment(
    ref_distal: np.ndarray,
    ref_tip: np.ndarray,
    partners: Mapping[str, tuple[np.ndarray, np.ndarray]],
    *,
    eps: float = paper.ALIGNMENT_EPS,
    overlap: str = paper.ALIGNMENT_OVERLAP,
    reference: str = "thumb",
    progress: Callable[[int], None] | None = None,
    max_block_bytes: int = 256 * 2**20,
    workers: int = -1,
) -> AlignmentResult:
    """Detect aligned distal phalanges between a reference digit and each partner (Algorithm 1).

    Parameters
    ----------
    ref_distal, ref_tip : ndarray, shape (N, 3)
        Distal-joint and fingertip positions of the reference digit in the hand frame, one row
        per configuration.
    partners : mapping of str to (ndarray (M, 3), ndarray (M, 3))
        Partner name to its ``(distal, tip)`` positions; sizes may differ between partners.
    eps : float
        Parallel tolerance on ``|1 - v_t . v_f|``; default the paper's (``paper.ALIGNMENT_EPS``).
    overlap : {"open", "closed"}
        ``L > 0`` (Algorithm 1) or ``L >= 0`` (Sec. 4.1 text).
    reference : str
        Name of the reference digit, recorded in the result (``"thumb"`` or ``"index"``).
    progress : callable, optional
        Called with the number of reference configurations processed so far.
    max_block_bytes : int
        Rough bound on working memory per worker; the reference is streamed in blocks.
    workers : int
        Threads evaluating reference blocks in parallel; -1 uses every core.

    Returns
    -------
    AlignmentResult
        Per-partner masks, equal bit for bit to evaluating every pair as Algorithm 1 does.

    Raises
    ------
    ValueError
        If an array is not of shape (n, 3), ``partners`` is empty, ``eps`` is not a finite
        positive number, or ``overlap`` is unknown.
    """
    ref_distal, ref_tip = check_points(ref_distal, ref_tip, reference)
    eps = check_options(eps, overlap)
    cell = _cell_size(_chord_radius(eps))
    P = _stack_partners(partners, cell)
    part_hit = np.zeros(P.table.shape[1], dtype=bool)
    part_hit[-1] = True  # the padding row
    n = ref_distal.shape[0]
    ref_hit = np.zeros((len(P.names), n), dtype=bool)
    block = max(1024, int(max_block_bytes) // _REF_BYTES)
    max_pairs = max(4096, int(max_block_bytes) // _PAIR_BYTES)
    closed = overlap == "closed"
    threads = (os.cpu_count() or 1) if workers == -1 else int(workers)
    if threads < 1:
        raise ValueError(f"workers must be -1 (all cores) or >= 1, got {workers}")

    def run(start: int, stop: int) -> int:
        if P.tree is not None:
            _block(ref_distal[start:stop], ref_tip[start:stop], ref_hit[:, start:stop], P, part_hit,
                   cell, eps, closed, max_pairs)
        return stop

    # Blocks touch disjoint columns of ``ref_hit``; ``part_hit`` only ever turns True, so a
    # stale read just evaluates a pair that could have been skipped: threads cannot change
    # the masks. numpy releases the GIL in the array work, so blocks run in parallel.
    spans = [(a, min(n, a + block)) for a in range(0, n, block)]
    with ThreadPoolExecutor(max_workers=threads) as pool:
        pending: deque = deque()
        for i, (a, b) in enumerate(spans):
            pending.append(pool.submit(run, a, b))
            while len(pending) > threads or (pending and i == len(spans) - 1):
                done = pending.popleft().result()
                if progress is not None:
                    progress(done)
    stacked = np.zeros(sum(P.sizes), dtype=bool)
    stacked[P.order] = part_hit[:-1]
    ends = np.cumsum(P.sizes)
    return AlignmentResult(
        reference=reference,
        eps=eps,
        overlap=overlap,
        reference_masks={name: ref_hit[p].copy() for p, name in enumerate(P.names)},
        partner_masks={name: stacked[e - m:e] for name, m, e in zip(P.names, P.sizes, ends, strict=True)},
    )


def aligned_pairs(
    ref_distal: np.ndarray,
    ref_tip: np.ndarray,
    partner_distal: np.ndarray,
    partner_tip: np.ndarray,
    *,
    eps: float = paper.ALIGNMENT_EPS,
    overlap: str = paper.ALIGNMENT_OVERLAP,
    limit: int = 10,
) -> np.ndarray:
    """Example aligned pairs, for showing a posture: the first ``limit`` in index order.

    Parameters
    ----------
    ref_distal, ref_tip, eps, overlap
        As in :func:`detect_alignment`.
    partner_distal, partner_tip : ndarray, shape (M, 3)
        One partner's positions.
    limit : int
        Most pairs returned.

    Returns
    -------
    ndarray of int64, shape (K, 2)
        ``(reference index, partner index)`` rows, sorted, ``K <= limit``: the aligned pairs
        that come first in lexicographic order.
    """
    ref_distal, ref_tip = check_points(ref_distal, ref_tip, "reference")
    eps = check_options(eps, overlap)
    if limit < 0:
        raise ValueError(f"limit must be >= 0, got {limit}")
    cell = _cell_size(_chord_radius(eps))
    P = _stack_partners({"partner": (partner_distal, partner_tip)}, cell)
    out = np.zeros((0, 2), dtype=np.int64)
    if P.tree is None or limit == 0:
        return out
    pad_b = P.table.shape[1] - 1
    block = 1 << 16
    for start in range(0, ref_distal.shape[0], block):
        distal, tip = ref_distal[start:start + block], ref_tip[start:start + block]
        vt = unit_directions(distal, tip)
        a1, a2 = dot3(vt, distal), dot3(vt, tip)
        finite = np.isfinite(vt[:, 0] + vt[:, 1] + vt[:, 2])
        keep = np.flatnonzero(finite)
        if keep.size == 0:
            continue
        dev = float(np.abs(dot3(vt, vt) - 1.0)[finite].max())
        reach = (_chord_radius(eps, dev + P.dev) + _spread(cell)) * (1.0 + 1e-9)
        found = cKDTree(vt[keep]).sparse_distance_matrix(P.tree, reach, output_type="ndarray")
        ia = keep[found["i"].astype(np.int64)][:, None]
        gj = found["j"].astype(np.int64)
        ib = _members(P.starts[gj], P.counts[gj], _CAP, pad_b)
        vt_s = np.hstack([vt.T, np.full((3, 1), np.nan)])
        hit = _test(vt_s, np.minimum(a1, a2), np.maximum(a1, a2), P.table, ia, ib, eps, overlap == "closed")
        t = np.broadcast_to(ia, hit.shape)[hit] + start
        f = P.order[np.broadcast_to(ib, hit.shape)[hit]]
        pairs = np.unique(np.stack([t, f], axis=1), axis=0)
        out = np.vstack([out, pairs])
        if out.shape[0] >= limit:
            break
    return out[:limit]

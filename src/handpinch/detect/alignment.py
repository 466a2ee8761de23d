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
from collections.abc import Callable, Mapping
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .geometry import dot3, norm3, unit_directions

#: Overlap rules: ``open`` is Algorithm 1's ``L > 0``, ``closed`` the text's ``L >= 0``.
OVERLAPS = ("open", "closed")

# Bytes of working memory per candidate pair and per streamed reference configuration.
_PAIR_BYTES = 256
_REF_BYTES = 160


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
        masks = list(self.reference_masks.values())
        out = np.zeros_like(masks[0]) if masks else np.zeros(0, dtype=bool)
        for m in masks:
            out |= m
        return out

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


def _chord_radius(eps: float) -> float:
    """Chord within which every pair passing ``|1 - v_t . v_f| < eps`` must lie.

    ``unit_directions`` returns vectors whose squared norms and dot products are off by a few
    ulps; ``3e-14`` absorbs that, and the relative and absolute pads cover the k-d tree's own
    rounding, so the index is a conservative prefilter and the exact test decides.
    """
    return math.sqrt(2.0 * eps + 3e-14) * (1.0 + 1e-9) + 1e-12


def _cell_size(radius: float) -> float:
    """Power-of-two cell edge for bucketing directions: fine relative to the search chord.

    Keys pack 21 bits per coordinate, which bounds the cell below by ``2**-19``.
    """
    return 2.0 ** min(-2, max(-19, math.floor(math.log2(radius / 64.0))))


@dataclass(frozen=True)
class _Cells:
    """Configurations bucketed by direction cell, each bucket a contiguous run of ``order``."""

    order: np.ndarray  # configuration indices sorted by cell (non-finite directions dropped)
    starts: np.ndarray  # first position of each cell in ``order``
    sizes: np.ndarray  # configurations per cell
    reps: np.ndarray  # (cells, 3) one member's direction per cell
    spread: float  # max distance of a member's direction from its cell's representative
    cell_of: np.ndarray  # (n,) cell of each configuration, -1 where the direction is not finite


def _bucket(v: np.ndarray, cell: float) -> _Cells:
    finite = np.isfinite(v).all(axis=1)
    half = 1 << 20
    q = np.clip(np.floor(v / cell).astype(np.int64, copy=False) + half, 0, 2 * half - 1)
    key = (q[:, 0] << 42) | (q[:, 1] << 21) | q[:, 2]
    key[~finite] = -1
    order = np.argsort(key)
    order = order[np.count_nonzero(~finite):]  # -1 keys sort first
    sorted_key = key[order]
    new = np.empty(sorted_key.size, dtype=bool)
    new[:1] = True
    np.not_equal(sorted_key[1:], sorted_key[:-1], out=new[1:])
    starts = np.flatnonzero(new)
    sizes = np.diff(np.append(starts, order.size))
    reps = v[order[starts]]
    spread = float(norm3(v[order] - np.repeat(reps, sizes, axis=0)).max()) if order.size else 0.0
    cell_of = np.full(v.shape[0], -1, dtype=np.int64)
    cell_of[order] = np.repeat(np.arange(starts.size), sizes)
    return _Cells(order, starts, sizes, reps, spread, cell_of)


def _aligned(vt, lo_t, hi_t, vf, jf, ef, eps: float, closed: bool) -> np.ndarray:
    """The exact test of Algorithm 1 on paired rows; ``lo_t, hi_t`` = min, max of ``a1, a2``."""
    parallel = np.abs(1.0 - dot3(vt, vf)) < eps
    b1 = dot3(vt, jf)
    b2 = dot3(vt, ef)
    overlap = np.minimum(hi_t, np.maximum(b1, b2)) - np.maximum(lo_t, np.minimum(b1, b2))
    return parallel & ((overlap >= 0) if closed else (overlap > 0))


def _expand(sizes_a: np.ndarray, sizes_b: np.ndarray, k: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Round ``k`` of the member pairs of cell pairs with ``sizes_a x sizes_b`` members.

    Round ``k`` pairs every member of the larger cell with one member of the smaller, shifted by
    ``k``; rounds ``0 .. min - 1`` cover each product exactly once. Evaluating round by round
    detects most configurations early, so later rounds can skip pairs already settled.
    Returns ``(which cell pair, member in a, member in b)``.
    """
    big = np.maximum(sizes_a, sizes_b)
    pair = np.repeat(np.arange(big.size), big)
    s = np.arange(pair.size) - np.repeat(np.cumsum(big) - big, big)
    na, nb = sizes_a[pair], sizes_b[pair]
    a_big = na >= nb
    ia = np.where(a_big, s, (s + k) % na)
    ib = np.where(a_big, (s + k) % nb, s)
    return pair, ia, ib


@dataclass(frozen=True)
class _Partners:
    """All partners stacked into one table, so that one tree query serves them all."""

    names: list[str]
    offsets: np.ndarray  # first row of each partner in ``table``
    table: np.ndarray  # (M_total, 9): direction, distal joint, tip
    order: np.ndarray  # rows sorted by cell
    starts: np.ndarray  # first position of each cell in ``order``
    sizes: np.ndarray  # members per cell
    owner: np.ndarray  # partner index of each cell
    cell_of: np.ndarray  # cell of each row (-1: direction not finite)
    spread: float
    tree: cKDTree | None


def _stack_partners(partners: Mapping[str, tuple[np.ndarray, np.ndarray]], cell: float) -> _Partners:
    names = list(partners)
    tables, buckets = [], []
    for name in names:
        jf, ef = check_points(*partners[name], name)
        vf = unit_directions(jf, ef)
        tables.append(np.hstack([vf, jf, ef]))
        buckets.append(_bucket(vf, cell))
    sizes = np.array([t.shape[0] for t in tables], dtype=np.int64)
    offsets = np.cumsum(sizes) - sizes
    kept = np.array([b.order.size for b in buckets], dtype=np.int64)
    kept_offsets = np.cumsum(kept) - kept
    cat = lambda parts, dtype=np.int64: np.concatenate(parts) if parts else np.zeros(0, dtype)  # noqa: E731
    n_cells = np.array([b.starts.size for b in buckets], dtype=np.int64)
    cell_offsets = np.cumsum(n_cells) - n_cells
    reps = np.vstack([b.reps for b in buckets]) if buckets else np.zeros((0, 3))
    return _Partners(
        names=names,
        offsets=offsets,
        table=np.vstack(tables) if tables else np.zeros((0, 9)),
        order=cat([b.order + o for b, o in zip(buckets, offsets)]),
        starts=cat([b.starts + o for b, o in zip(buckets, kept_offsets)]),
        sizes=cat([b.sizes for b in buckets]),
        owner=cat([np.full(b.starts.size, p, dtype=np.int64) for p, b in enumerate(buckets)]),
        cell_of=cat([np.where(b.cell_of >= 0, b.cell_of + o, -1) for b, o in zip(buckets, cell_offsets)]),
        spread=max((b.spread for b in buckets), default=0.0),
        tree=cKDTree(reps) if reps.shape[0] else None,
    )


def _block(distal, tip, ref_hit, P: _Partners, part_hit, part_left, cell, radius, eps, closed, max_pairs):
    """Evaluate one block of reference configurations against every partner, in place.

    ``ref_hit`` (partners, B) and ``part_hit`` (M_total,) are updated; ``part_left`` counts the
    undetected members of each partner cell, so that settled cell pairs are dropped whole.
    """
    vt = unit_directions(distal, tip)
    a1 = dot3(vt, distal)
    a2 = dot3(vt, tip)
    lo, hi = np.minimum(a1, a2), np.maximum(a1, a2)
    rc = _bucket(vt, cell)
    if rc.starts.size == 0:
        return
    # Members lie within ``spread`` of their representative, so this chord misses no pair.
    reach = (radius + rc.spread + P.spread) * (1.0 + 1e-9)
    found = cKDTree(rc.reps).sparse_distance_matrix(P.tree, reach, output_type="ndarray")
    gi, gj = found["i"].astype(np.int64), found["j"].astype(np.int64)
    owner = P.owner[gj]
    size_a, size_b = rc.sizes[gi], P.sizes[gj]
    ref_left = np.repeat(rc.sizes[None], ref_hit.shape[0], axis=0)
    width = ref_hit.shape[1]
    active = np.arange(gi.size)
    k = 0
    while active.size:
        settled = (ref_left[owner[active], gi[active]] == 0) & (part_left[gj[active]] == 0)
        active = active[(np.minimum(size_a[active], size_b[active]) > k) & ~settled]
        big = np.cumsum(np.maximum(size_a[active], size_b[active]))
        cuts = np.searchsorted(big, np.arange(max_pairs, big[-1] if big.size else 0, max_pairs))
        for sel in np.split(active, np.unique(cuts)):
            if sel.size == 0:
                continue
            pair, ia, ib = _expand(size_a[sel], size_b[sel], k)
            which = sel[pair]
            t = rc.order[rc.starts[gi[which]] + ia]
            f = P.order[P.starts[gj[which]] + ib]
            p = owner[which]
            todo = ~(ref_hit[p, t] & part_hit[f])
            t, f, p = t[todo], f[todo], p[todo]
            row = P.table[f]
            hit = _aligned(vt[t], lo[t], hi[t], row[:, 0:3], row[:, 3:6], row[:, 6:9], eps, closed)
            t, f, p = t[hit], f[hit], p[hit]
            fresh = ~ref_hit[p, t]
            key = np.unique(p[fresh] * width + t[fresh])
            pp, tt = np.divmod(key, width)
            ref_hit[pp, tt] = True
            np.subtract.at(ref_left, (pp, rc.cell_of[tt]), 1)
            ff = np.unique(f[~part_hit[f]])
            part_hit[ff] = True
            np.subtract.at(part_left, P.cell_of[ff], 1)
        k += 1


def detect_alignment(
    ref_distal: np.ndarray,
    ref_tip: np.ndarray,
    partners: Mapping[str, tuple[np.ndarray, np.ndarray]],
    *,
    eps: float = 1e-5,
    overlap: str = "open",
    reference: str = "thumb",
    progress: Callable[[int], None] | None = None,
    max_block_bytes: int = 256 * 2**20,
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
        Parallel tolerance on ``|1 - v_t . v_f|`` (the paper uses 1e-5).
    overlap : {"open", "closed"}
        ``L > 0`` (Algorithm 1) or ``L >= 0`` (Sec. 4.1 text).
    reference : str
        Name of the reference digit, recorded in the result (``"thumb"`` or ``"index"``).
    progress : callable, optional
        Called with the number of reference configurations processed so far.
    max_block_bytes : int
        Rough bound on working memory; the reference is streamed in blocks to respect it.

    Returns
    -------
    AlignmentResult
        Per-partner masks, equal bit for bit to evaluating every pair as Algorithm 1 does.

    Raises
    ------
    ValueError
        If an array is not of shape (n, 3), ``eps`` is not a finite positive number, or
        ``overlap`` is unknown.
    """
    ref_distal, ref_tip = check_points(ref_distal, ref_tip, reference)
    eps = check_options(eps, overlap)
    radius = _chord_radius(eps)
    cell = _cell_size(radius)
    P = _stack_partners(partners, cell)
    part_hit = np.zeros(P.table.shape[0], dtype=bool)
    part_left = P.sizes.copy()
    n = ref_distal.shape[0]
    ref_hit = np.zeros((len(P.names), n), dtype=bool)
    block = max(1024, int(max_block_bytes) // _REF_BYTES)
    max_pairs = max(4096, int(max_block_bytes) // _PAIR_BYTES)
    for start in range(0, n, block):
        stop = min(n, start + block)
        if P.tree is not None:
            _block(ref_distal[start:stop], ref_tip[start:stop], ref_hit[:, start:stop], P, part_hit,
                   part_left, cell, radius, eps, overlap == "closed", max_pairs)
        if progress is not None:
            progress(stop)
    ends = np.append(P.offsets[1:], P.table.shape[0]).astype(np.int64)
    return AlignmentResult(
        reference=reference,
        eps=eps,
        overlap=overlap,
        reference_masks={name: ref_hit[p].copy() for p, name in enumerate(P.names)},
        partner_masks={name: part_hit[P.offsets[p]:ends[p]].copy() for p, name in enumerate(P.names)},
    )

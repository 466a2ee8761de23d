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
finds candidate cell pairs within a slightly inflated chord (:mod:`handpinch.detect._index`),
and of those, the cell pairs whose segments' projected intervals cannot overlap are dropped
(each cell keeps the hull of its members' intervals on their own directions, which bounds
their intervals on any direction that passes the parallel test). Every remaining pair of
configurations gets the exact test, with the same arithmetic as the paper's loops (the shared
:mod:`handpinch.detect.geometry`), so the masks equal a brute-force evaluation bit for bit.
Only masks are needed, so pairs whose two sides are both detected already are never evaluated.

Partners can be indexed one by one (:func:`index_partner`, each in a process of its own) and
joined (:meth:`AlignmentIndex.from_parts`); the index is the same as from their positions.
"""

from __future__ import annotations

import math
import os
from collections import deque
from collections.abc import Callable, Iterable, Iterator, Mapping
from concurrent.futures import Future, ThreadPoolExecutor
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from .. import paper
from ._index import (
    CAP,
    PartnerCells,
    Partners,
    cell_size,
    chord_radius,
    evaluate_block,
    members,
    pair_test,
    partner_cells,
    spread,
    stack_partners,
    table_columns,
)
from .blocks import BlockHits, Collector
from .geometry import OVERLAPS, dot3, unit_directions

__all__ = ["AlignmentIndex", "AlignmentResult", "PartnerCells", "aligned_pairs", "detect_alignment",
           "index_partner", "table_columns", "table_shape"]

_PAIR_BYTES = 1024  # working memory per candidate pair in a dense block
_REF_BYTES = 160  # working memory per streamed reference configuration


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


def index_partner(distal: np.ndarray, tip: np.ndarray, *, eps: float = paper.ALIGNMENT_EPS,
                  name: str = "partner", out: np.ndarray | None = None) -> PartnerCells:
    """One partner's index for :class:`AlignmentIndex`, built on its own.

    Partners indexed one by one (each in its own process, say) and handed to
    :class:`AlignmentIndex` give the same index as their positions would.

    Parameters
    ----------
    distal, tip : ndarray, shape (M, 3)
        The partner's distal-joint and tip positions.
    eps : float
        The parallel tolerance the index will be used with (it sets the cell size).
    name : str
        The partner's name, for error messages.
    out : ndarray, shape (9, M), optional
        The partner's columns of the joined table (:func:`table_columns`), written here instead
        of into a table of the part's own: memory shared with worker processes
        (``handpinch.parallel.shared_array``) lets a worker index a partner in place.
    """
    distal, tip = check_points(distal, tip, name)
    if out is not None and out.shape != (9, distal.shape[0]):
        raise ValueError(f"{name}: out must have shape (9, {distal.shape[0]}), got {out.shape}")
    return partner_cells(distal, tip, cell_size(chord_radius(check_options(eps, OVERLAPS[0]))), out)


def table_shape(rows: Mapping[str, int]) -> tuple[int, int]:
    """Shape of the joined table of an index over partners of ``rows`` configurations."""
    return (9, int(sum(rows.values())) + 1)


Partner = tuple[np.ndarray, np.ndarray] | PartnerCells


def _index_partners(partners: Mapping[str, Partner], cell: float) -> Partners:
    """Check every partner's positions, then index them all by direction cell."""
    if not partners:
        raise ValueError("partners is empty: give at least one partner digit")

    checked = {name: p if isinstance(p, PartnerCells) else check_points(*p, name) for name, p in partners.items()}
    rows = {name: p.rows if isinstance(p, PartnerCells) else p[0].shape[0] for name, p in checked.items()}

    def parts() -> Iterator[tuple[str, PartnerCells]]:  # one at a time: one partner's working arrays alive
        for name, p in checked.items():
            yield name, p if isinstance(p, PartnerCells) else partner_cells(*p, cell)

    return stack_partners(rows, _checked(parts(), cell))


def _checked(parts: Iterable[tuple[str, PartnerCells]], cell: float) -> Iterator[tuple[str, PartnerCells]]:
    for name, part in parts:
        if part.cell != cell:
            raise ValueError(f"{name}: indexed for another eps (cell {part.cell}, expected {cell})")
        yield name, part


class AlignmentIndex:
    """Algorithm 1 with the partners indexed once: a block detector (``handpinch.detect.blocks``).

    Parameters
    ----------
    partners : mapping of str to (ndarray (M, 3), ndarray (M, 3)) or PartnerCells
        Partner name to its ``(distal, tip)`` positions, or to its index from
        :func:`index_partner` with the same ``eps``; sizes may differ between partners.
    eps, overlap, reference : as for :func:`detect_alignment`.
    max_block_bytes : rough bound on the working memory of one ``block`` call.

    Notes
    -----
    Reference rows are the partners, in order; the one partner mask, ``"cells"``, is over the
    partners' configurations in the index's cell order. ``block`` remembers the partner
    configurations it has detected, to skip pairs whose two sides are both detected already;
    that saves work and never changes a mask.
    """

    def __init__(self, partners: Mapping[str, Partner], *,
                 eps: float = paper.ALIGNMENT_EPS, overlap: str = paper.ALIGNMENT_OVERLAP,
                 reference: str = "thumb", max_block_bytes: int = 256 * 2**20) -> None:
        self._configure(eps, overlap, reference, max_block_bytes)
        self._ready(_index_partners(partners, self.cell))

    @classmethod
    def from_parts(cls, rows: Mapping[str, int], parts: Iterable[tuple[str, PartnerCells]], *,
                   eps: float = paper.ALIGNMENT_EPS, overlap: str = paper.ALIGNMENT_OVERLAP,
                   reference: str = "thumb", max_block_bytes: int = 256 * 2**20,
                   table: np.ndarray | None = None) -> AlignmentIndex:
        """The index from partners indexed one by one (:func:`index_partner`), in any order.

        ``rows`` gives each partner's configurations, in the partners' order; each part is
        joined into the index as it comes, so only one need be held beside it. ``table``
        (shape ``table_shape(rows)``) is the joined table the parts were written into with
        ``out=table_columns(rows, table)[name]``, if they were.
        """
        self = cls.__new__(cls)
        self._configure(eps, overlap, reference, max_block_bytes)
        if not rows:
            raise ValueError("partners is empty: give at least one partner digit")
        self._ready(stack_partners(rows, _checked(parts, self.cell), table))
        return self

    def _configure(self, eps: float, overlap: str, reference: str, max_block_bytes: int) -> None:
        self.eps = check_options(eps, overlap)
        self.overlap = overlap
        self.reference = reference
        self.cell = cell_size(chord_radius(self.eps))
        self.max_pairs = max(4096, int(max_block_bytes) // _PAIR_BYTES)

    #: Blocks are whole kinematic blocks (``BlockDetector.min_block``).
    min_block: int | None = None

    def _ready(self, partners: Partners) -> None:
        self.partners = partners
        self.part_hit = np.zeros(partners.pad + 1, dtype=bool)
        self.part_hit[-1] = True  # the padding column
        self.reference_rows = len(partners.names)
        self.partner_shapes: dict[str, tuple[int, ...]] = {"cells": (partners.pad,)}

    def share_hits(self, alloc: Callable[[tuple[int, ...], type], np.ndarray]) -> None:
        """Keep the record of detected partner cells in a zeroed array from ``alloc(shape, dtype)``.

        In memory shared with the worker processes forked after this
        (``handpinch.parallel.shared_array``), a cell one process detects lets every process skip
        the pairs it would add nothing to. The masks do not depend on it: a pair is skipped only
        when both its sides are detected already, and whoever detected them reports them.
        """
        hits = alloc(self.part_hit.shape, bool)
        hits[:] = self.part_hit
        self.part_hit = hits

    def block(self, distal: np.ndarray, tip: np.ndarray) -> BlockHits:
        """Test reference configurations, (B, 3) distal-joint and tip positions."""
        distal, tip = check_points(distal, tip, self.reference)
        ref_hit = np.zeros((self.reference_rows, distal.shape[0]), dtype=bool)
        found = np.zeros(0, dtype=np.int64)
        if self.partners.tree is not None:
            found = evaluate_block(distal, tip, ref_hit, self.partners, self.part_hit, self.cell, self.eps,
                                   self.overlap == "closed", self.max_pairs)
        return BlockHits(ref_hit, {"cells": found})

    def finish(self, reference: np.ndarray, partner: dict[str, np.ndarray]) -> AlignmentResult:
        """The result from the reference masks (partners, N) and the partner mask in cell order."""
        P = self.partners
        stacked = np.zeros(P.pad + 1, dtype=bool)
        stacked[P.order[:-1]] = partner["cells"]  # padding positions land on the last entry
        ends = np.cumsum(P.sizes)
        return AlignmentResult(
            reference=self.reference,
            eps=self.eps,
            overlap=self.overlap,
            reference_masks={name: reference[p] for p, name in enumerate(P.names)},
            partner_masks={name: stacked[e - m:e] for name, m, e in zip(P.names, P.sizes, ends, strict=True)},
        )


def _stream(n: int, block: int, threads: int, run: Callable[[int, int], BlockHits], out: Collector,
            progress: Callable[[int], None] | None) -> None:
    """``out.add`` the hits of ``run(start, stop)`` on consecutive blocks of ``range(n)``, the
    blocks run in ``threads`` threads.

    At most ``threads`` blocks are pending at once, so memory stays bounded; ``progress`` gets
    the stop of each block in order.
    """
    spans = [(a, min(n, a + block)) for a in range(0, n, block)]
    with ThreadPoolExecutor(max_workers=threads) as pool:
        pending: deque[tuple[int, int, Future[BlockHits]]] = deque()
        for i, (a, b) in enumerate(spans):
            pending.append((a, b, pool.submit(run, a, b)))
            while len(pending) > threads or (pending and i == len(spans) - 1):
                start, stop, hits = pending.popleft()
                out.add(start, hits.result())
                if progress is not None:
                    progress(stop)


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
    index = AlignmentIndex(partners, eps=eps, overlap=overlap, reference=reference,
                           max_block_bytes=max_block_bytes)
    n = ref_distal.shape[0]
    block = max(1024, int(max_block_bytes) // _REF_BYTES)
    threads = (os.cpu_count() or 1) if workers == -1 else int(workers)
    if threads < 1:
        raise ValueError(f"workers must be -1 (all cores) or >= 1, got {workers}")
    out = Collector(index, n)
    # Blocks share the index's record of detected partners, which only ever turns True, so a
    # stale read just evaluates a pair that could have been skipped: threads cannot change the
    # masks. numpy releases the GIL in the array work, so blocks run in parallel.
    _stream(n, block, threads, lambda a, b: index.block(ref_distal[a:b], ref_tip[a:b]), out, progress)
    return out.result()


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
    cell = cell_size(chord_radius(eps))
    P = _index_partners({"partner": (partner_distal, partner_tip)}, cell)
    out = np.zeros((0, 2), dtype=np.int64)
    if P.tree is None or limit == 0:
        return out
    pad_b = P.pad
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
        reach = (chord_radius(eps, dev + P.dev) + spread(cell)) * (1.0 + 1e-9)
        found = cKDTree(vt[keep]).sparse_distance_matrix(P.tree, reach, output_type="ndarray")
        ia = keep[found["i"].astype(np.int64)][:, None]
        gj = found["j"].astype(np.int64)
        ib = members(P.starts[gj], P.counts[gj], CAP, pad_b)
        vt_s = np.hstack([vt.T, np.full((3, 1), np.nan)])
        hit = pair_test(vt_s, np.minimum(a1, a2), np.maximum(a1, a2), P.table, ia, ib, eps, overlap == "closed")
        t = np.broadcast_to(ia, hit.shape)[hit] + start
        f = P.order[np.broadcast_to(ib, hit.shape)[hit]]
        pairs = np.unique(np.stack([t, f], axis=1), axis=0)
        out = np.vstack([out, pairs])
        if out.shape[0] >= limit:
            break
    return out[:limit]

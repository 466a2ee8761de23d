"""The paper's measure of each pinch type: its detector over the digits' joint grids.

Each runner reads a reference digit (the thumb, or the index for no-thumb pinch) and partner
digits. The partners are sampled whole and indexed once; the reference's grid, usually much the
largest, is streamed block by block through the index (``handpinch.stream``), on ``jobs``
processes, so no grid is ever held whole on the reference side. Where a partner shares a joint
with the reference (a cross-branch coupling), pairs count only at equal values of it, and the
pair is detected one shared value at a time in memory instead (``couplings.paired``).

Units: alignment's ``eps`` is dimensionless (``|1 - v_t . v_f|``); spans and the distance
tolerance of lateral and tip pinch are in hand lengths and are converted with ``hand.span_m``
before the detectors see model-unit positions.
"""

from __future__ import annotations

from collections.abc import Callable, Mapping
from dataclasses import dataclass
from typing import TYPE_CHECKING

import numpy as np

from .couplings import paired, shared_joints
from .grid import JointGrid
from .hand import Hand
from .kinematics import DigitSamples, check_memory, memory_budget, sample_digit
from .parallel import map_blocks, shared_array
from .results import DigitResult, PinchResult
from .settings import Settings
from .stream import stream

if TYPE_CHECKING:
    from .detect.alignment import AlignmentIndex, PartnerCells

#: Called with the number of reference configurations done so far.
Advance = Callable[[int], None] | None
#: Bytes of the alignment index per partner configuration while it is built, its positions
#: included (measured on Case 4: 136-174 B at Res 3-4, plus 48 B of distal and tip positions).
INDEX_BYTES_PER_CONFIG = 250
#: Bytes per configuration of one partner indexed on its own, in a process of its own
#: (``index_partner``: its positions and working arrays; measured on Case 4 at Res 3: 236 B).
PART_BYTES_PER_CONFIG = 250
#: Bytes per configuration of the joined index (its table and order).
JOINED_BYTES_PER_CONFIG = 80
#: Fewest partner configurations in a group for indexing them in worker processes: below this
#: (Res 1 and 2 grids), forking costs more than it saves.
PARALLEL_INDEX_MIN = 1 << 18
#: Share of the memory budget the partners' index may take; the rest holds the masks, the
#: blocks in flight and the workers' working memory. Each group of partners costs a pass over
#: the reference grid (Case 4 at Res 5: two fingers per group, two passes, on 15 GB).
INDEX_SHARE = 0.45


class NotApplicable(Exception):
    """Raised by a runner that finds the hand cannot form its pinch; the message says why."""


@dataclass(frozen=True)
class Digits:
    """The digits a paper-measure runner reads: the reference first, then its partners."""

    hand: Hand
    grids: Mapping[str, JointGrid]
    names: tuple[str, ...]
    jobs: int = 1

    @property
    def reference(self) -> str:
        return self.names[0]

    @property
    def partners(self) -> tuple[str, ...]:
        return self.names[1:]

    def sample(self, name: str, grid: JointGrid | None = None, *, points: bool = False) -> DigitSamples:
        """A digit's distal joint and tip (and phalanx points) over its grid, whole."""
        d = self.hand.digit(name)
        frames = [d.distal, d.tip, *(d.points if points else ())]
        return sample_digit(self.hand, name, grid if grid is not None else self.grids[name], frames=frames)

    def coupled(self) -> bool:
        """True when a partner shares a joint with the reference (a cross-branch driver)."""
        ref = self.grids[self.reference]
        return any(shared_joints(ref, self.grids[f]) for f in self.partners)


def partner_groups(sizes: Mapping[str, int], budget: int) -> list[list[str]]:
    """Partners in groups whose alignment index fits ``INDEX_SHARE`` of ``budget``, in order.

    Every group costs one pass over the reference grid, so groups are as large as fit; a
    partner too large alone gets a group of its own (the memory guard then has the last word).
    """
    cap = INDEX_SHARE * budget / INDEX_BYTES_PER_CONFIG
    groups: list[list[str]] = []
    total = 0
    for name, n in sizes.items():
        if groups and total + n <= cap:
            groups[-1].append(name)
            total += n
        else:
            groups.append([name])
            total = n
    return groups


def build_jobs(jobs: int, sizes: Mapping[str, int], budget: int) -> int:
    """Processes that index a group of partners, one partner each: ``jobs`` where the group is
    large enough to gain and their working memory fits ``INDEX_SHARE`` of ``budget`` beside the
    joined index, else 1 (in this process)."""
    workers = min(jobs, len(sizes))
    if workers <= 1 or sum(sizes.values()) < PARALLEL_INDEX_MIN:
        return 1
    need = workers * PART_BYTES_PER_CONFIG * max(sizes.values()) + JOINED_BYTES_PER_CONFIG * sum(sizes.values())
    return workers if need <= INDEX_SHARE * budget else 1


def _alignment_index(digits: Digits, group: list[str], settings: Settings) -> AlignmentIndex:
    """The alignment index of a group of partners, each sampled and indexed in a process of its
    own where memory allows, straight into the joined table (the index is the same either way)."""
    from .detect.alignment import AlignmentIndex, index_partner, table_columns, table_shape

    opts = settings.alignment
    sizes = {f: digits.grids[f].size for f in group}
    jobs = build_jobs(digits.jobs, sizes, memory_budget())
    table = shared_array(table_shape(sizes)) if jobs > 1 else np.empty(table_shape(sizes))
    columns = table_columns(sizes, table)

    def part(name: str) -> tuple[str, PartnerCells]:
        s = digits.sample(name)
        return name, index_partner(s.distal, s.tip, eps=opts.eps, name=name, out=columns[name])

    return AlignmentIndex.from_parts(sizes, map_blocks(part, group, jobs=jobs), eps=opts.eps,
                                     overlap=opts.overlap, reference=digits.reference, table=table)


def _passes(advance: Advance, n: int, passes: int) -> Callable[[int], Callable[[int], None] | None]:
    """Progress of pass ``k`` of ``passes`` over ``n`` configurations, as one bar of ``n``."""
    def of(k: int) -> Callable[[int], None] | None:
        if advance is None:
            return None
        return lambda done: advance((k * n + done) // passes)
    return of


def alignment(pinch: str, digits: Digits, settings: Settings, advance: Advance) -> PinchResult:
    """Alignment (reference: thumb) and no-thumb pinch (reference: index), Algorithm 1."""
    from .detect.alignment import AlignmentResult, detect_alignment

    opts = settings.alignment
    reference, partners = digits.reference, digits.partners
    ref_grid = digits.grids[reference]
    if digits.coupled():
        ref = digits.sample(reference)
        samples = {f: digits.sample(f) for f in partners}
        res = paired(lambda r, p: detect_alignment(
            ref.distal[r], ref.tip[r], {f: (samples[f].distal[p[f]], samples[f].tip[p[f]]) for f in p},
            eps=opts.eps, overlap=opts.overlap, reference=reference, progress=advance, workers=digits.jobs),
            ref_grid, {f: samples[f].grid for f in partners})
        ref_masks, part_masks = dict(res.reference_masks), dict(res.partner_masks)
    else:
        groups = partner_groups({f: digits.grids[f].size for f in partners}, memory_budget())
        of = _passes(advance, ref_grid.size, len(groups))
        ref_masks, part_masks = {}, {}
        for k, group in enumerate(groups):
            size = sum(digits.grids[f].size for f in group)
            check_memory(size * INDEX_BYTES_PER_CONFIG, f"the alignment index of {', '.join(group)} "
                         f"({size:,} configurations)")
            index = _alignment_index(digits, group, settings)
            if digits.jobs > 1:
                index.share_hits(shared_array)
            found: AlignmentResult = stream(digits.hand, reference, ref_grid, index, jobs=digits.jobs,
                                            progress=of(k))
            ref_masks.update(found.reference_masks)
            part_masks.update(found.partner_masks)
    ref_mask = np.logical_or.reduce([ref_masks[f] for f in partners])
    out = {reference: DigitResult(reference, ref_grid, ref_mask, ref_grid.size,
                                  {f: ref_masks[f] for f in partners})}
    for f in partners:
        grid = digits.grids[f]
        out[f] = DigitResult(f, grid, part_masks[f], grid.size, {reference: part_masks[f]})
    return PinchResult(pinch, settings.for_pinch(pinch), out)


def lateral(digits: Digits, settings: Settings, advance: Advance) -> PinchResult:
    """Lateral pinch, Algorithm 2: the thumb's distal segment against the index phalanges."""
    from .detect.lateral import LateralIndex, detect_lateral

    opts = settings.lateral
    (_, index) = digits.names
    idx = digits.sample(index, points=True)
    points = idx.phalanx_points()
    if points.shape[1] < 2:
        raise NotApplicable(f"{index} has fewer than two phalanx points")
    spans = np.asarray(opts.spans_hl, dtype=float)
    hand, thumb_grid = digits.hand, digits.grids["thumb"]
    span_m, eps_m = hand.span_m(spans), hand.span_m(opts.eps_hl)
    if digits.coupled():
        thumb = digits.sample("thumb")
        res = paired(lambda r, p: detect_lateral(
            thumb.distal[r], thumb.tip[r], points[p[index]], spans=span_m, eps=eps_m, samples=opts.samples,
            progress=advance), thumb_grid, {index: idx.grid})
    else:
        found = LateralIndex(points, spans=span_m, eps=eps_m, samples=opts.samples)
        res = stream(hand, "thumb", thumb_grid, found, jobs=digits.jobs, progress=advance)
    out = {
        "thumb": DigitResult("thumb", thumb_grid, res.thumb_detected, thumb_grid.size,
                             {index: res.thumb_detected}, by_span=res.thumb.any(axis=1),
                             by_segment=res.thumb.any(axis=0)),
        index: DigitResult(index, idx.grid, res.index_detected, idx.size, {"thumb": res.index_detected},
                           by_span=res.index.any(axis=1), by_segment=res.index.any(axis=0)),
    }
    return PinchResult("lateral", opts, out, spans=spans)


def tip(digits: Digits, settings: Settings, advance: Advance) -> PinchResult:
    """Tip pinch, Algorithm 3: thumb tip against each fingertip, optionally on restricted grids."""
    from .detect.tip import TipIndex, detect_tip

    opts = settings.tip
    spans = np.asarray(opts.spans_hl, dtype=float)
    hand, thumb_grid = digits.hand, digits.grids["thumb"]
    fingers = list(digits.partners)
    partner_samples: dict[str, DigitSamples] = {}
    denominators = {}
    for f in fingers:
        digit = hand.digit(f)
        ranges = _suffix_ranges(digit.joints, opts.finger_ranges)
        grid = digits.grids[f]
        if ranges:
            grid = JointGrid.for_digit(digit, settings.grid.resolution, step_deg=settings.grid.step_deg,
                                       ranges=ranges)
        partner_samples[f] = digits.sample(f, grid)
        denominators[f] = digits.grids[f].size if opts.full_denominator else grid.size
    span_m, eps_m = hand.span_m(spans), hand.span_m(opts.eps_hl)
    if digits.coupled():
        thumb = digits.sample("thumb")
        res = paired(lambda r, p: detect_tip(
            thumb.distal[r], thumb.tip[r],
            {f: (partner_samples[f].distal[p[f]], partner_samples[f].tip[p[f]]) for f in p},
            spans=span_m, eps=eps_m, progress=advance),
            thumb_grid, {f: s.grid for f, s in partner_samples.items()})
    else:
        found = TipIndex({f: (s.distal, s.tip) for f, s in partner_samples.items()}, spans=span_m, eps=eps_m)
        res = stream(hand, "thumb", thumb_grid, found, jobs=digits.jobs, progress=advance)
    thumb_by_span = np.zeros((spans.size, thumb_grid.size), dtype=bool)
    for f in fingers:
        thumb_by_span |= res.thumb[f]
    out = {"thumb": DigitResult("thumb", thumb_grid, res.thumb_detected, thumb_grid.size,
                                {f: res.thumb[f].any(axis=0) for f in fingers}, by_span=thumb_by_span)}
    for f in fingers:
        s = partner_samples[f]
        out[f] = DigitResult(f, s.grid, res.finger[f].any(axis=0), denominators[f],
                             {"thumb": res.finger[f].any(axis=0)}, by_span=res.finger[f])
    return PinchResult("tip", opts, out, spans=spans)


def _suffix_ranges(joints: tuple[str, ...], ranges: Mapping[str, tuple[float, float]]) -> dict:
    out = {}
    for suffix, rng in ranges.items():
        for j in joints:
            if j == suffix or j.endswith("_" + suffix):
                out[j] = rng
    return out

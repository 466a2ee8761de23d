"""The converged measure of each pinch type on a hand: what ``handpinch.evaluate`` runs for it.

Every digit gets one sample set per evaluation (Sobol replicates of its joint box, or its own
grid), shared by every pinch, so a digit's ratios of different pinches are over the same
configurations. Each ordered pair (sample digit, partner) is one search; a digit's ratio for a
pinch is over its own samples, against each partner's continuous box, the partner's grid
(``settings.grid``) seeding the search.
"""

from __future__ import annotations

import zlib
from collections.abc import Callable
from dataclasses import dataclass, field, fields
from typing import Any

import numpy as np
from numpy.typing import ArrayLike

from ..errors import OptionError
from ..grid import JointGrid
from ..hand import Hand
from ..kinematics import sample_digit
from ..results import DigitResult, PinchResult
from ..settings import AlignmentSettings, Settings
from .alignment import search_alignment
from .chain import ChainModel, chain_model
from .samples import SampleSet, grid_samples, sobol_samples
from .search import SpanSearch

#: ``(description, total) -> (advance(n_done), close())``, as ``handpinch.evaluate``'s.
Progress = Callable[[str, int], tuple[Callable[[int], None], Callable[[], None]]] | None


@dataclass
class Workspace:
    """What the pinches of one evaluation share: chain models, grids and sample sets, made once."""

    hand: Hand
    settings: Settings
    models: dict[str, ChainModel] = field(default_factory=dict)
    grids: dict[str, JointGrid] = field(default_factory=dict)
    samples: dict[str, SampleSet] = field(default_factory=dict)
    seed_q: dict[str, np.ndarray] = field(default_factory=dict)
    points: dict[str, tuple[np.ndarray, np.ndarray]] = field(default_factory=dict)
    jobs: int = 1

    def model(self, digit: str) -> ChainModel:
        if digit not in self.models:
            self.models[digit] = chain_model(self.hand, digit)
        return self.models[digit]

    def grid(self, digit: str) -> JointGrid:
        if digit not in self.grids:
            g = self.settings.grid
            self.grids[digit] = JointGrid.for_digit(self.hand.digit(digit), g.resolution, step_deg=g.step_deg)
        return self.grids[digit]

    def sample_set(self, digit: str) -> SampleSet:
        """The digit's samples: Sobol replicates seeded by (seed, digit name), or its grid."""
        if digit not in self.samples:
            m = self.settings.measure
            if m.samples is None:
                self.samples[digit] = grid_samples(self.grid(digit))
            else:
                model = self.model(digit)
                # One stream per digit, so adding a digit or a pinch leaves the others' samples.
                seed = (int(m.seed) << 32) | zlib.crc32(digit.encode("utf-8"))
                self.samples[digit] = sobol_samples(model.lower, model.upper, int(m.samples),
                                                    seed=seed, replicates=int(m.replicates))
        return self.samples[digit]

    def seeds(self, digit: str) -> np.ndarray:
        """The digit's grid configurations, which seed the searches of its partners."""
        if digit not in self.seed_q:
            self.seed_q[digit] = grid_samples(self.grid(digit)).angles
        return self.seed_q[digit]

    def seed_points(self, digit: str) -> tuple[np.ndarray, np.ndarray]:
        """Distal-joint and tip positions over the digit's grid, composed once."""
        if digit not in self.points:
            s = sample_digit(self.hand, digit, self.grid(digit), frames=[self.hand.digit(digit).distal,
                                                                           self.hand.digit(digit).tip])
            self.points[digit] = (s.distal, s.tip)
        return self.points[digit]

    def pinned(self, sample: str, partner: str) -> tuple[np.ndarray | None, np.ndarray | None]:
        """Per-sample partner bounds pinning the joints both digits share (cross-branch drivers)."""
        a, b = self.model(sample), self.model(partner)
        shared = [j for j in b.joints if j in a.joints]
        if not shared:
            return None, None
        q = self.sample_set(sample).angles
        lo = np.tile(b.lower, (q.shape[0], 1))
        hi = np.tile(b.upper, (q.shape[0], 1))
        for j in shared:
            lo[:, b.joints.index(j)] = hi[:, b.joints.index(j)] = q[:, a.joints.index(j)]
        return lo, hi


def _digit_result(ws: Workspace, digit: str, mask: ArrayLike, possible: ArrayLike, **extra) -> DigitResult:
    s = ws.sample_set(digit)
    return DigitResult(digit, ws.grid(digit), np.asarray(mask, dtype=bool), s.size,
                       samples=None if s.kind == "grid" else s.angles, replicate=s.replicate,
                       possible=np.asarray(possible, dtype=bool), **extra)


def _bar(progress: Progress, label: str, total: int) -> tuple[Callable[[int], None] | None, Callable[[], None]]:
    if progress is None:
        return None, lambda: None
    return progress(label, total)


class _Offset:
    """Turns a search's own ``n_done`` into the pinch's running total."""

    def __init__(self, advance: Callable[[int], None] | None) -> None:
        self.advance, self.done = advance, 0

    def __call__(self, n: int) -> Callable[[int], None] | None:
        if self.advance is None:
            return None
        base = self.done
        self.done += n
        advance = self.advance
        return lambda k: advance(base + k)


def _both_ways(ws: Workspace, reference: str, partners: tuple[str, ...], label: str, progress: Progress,
               search: Callable[..., Any]) -> tuple[dict[str, Any], dict[str, Any]]:
    """``search(sample, partner, rows, lower, upper, advance)`` from the reference's samples against
    each partner, and from each partner's samples against the reference, under one progress bar.

    ``search`` answers for the samples ``rows`` (a slice) of its sample digit, each sample on its
    own, so with ``ws.jobs`` > 1 the samples are cut into blocks searched in parallel
    (``handpinch.parallel``) and the blocks' answers joined: the result is the same.
    """
    pairs = [(reference, f) for f in partners] + [(f, reference) for f in partners]
    for a, b in pairs:  # made here, once, so forked workers share them
        ws.sample_set(a), ws.model(a), ws.model(b), ws.seeds(b), ws.pinned(a, b)
    total = sum(ws.sample_set(a).size for a, _ in pairs)
    advance, close = _bar(progress, label, total)
    found: dict[tuple[str, str], Any] = {}
    try:
        if ws.jobs <= 1:
            step = _Offset(advance)
            for a, b in pairs:
                n = ws.sample_set(a).size
                found[a, b] = search(a, b, slice(0, n), *_rows(ws.pinned(a, b), slice(0, n)), step(n))
        else:
            found = _in_parallel(ws, pairs, search, advance)
    finally:
        close()
    return {b: found[reference, b] for b in partners}, {a: found[a, reference] for a in partners}


def _rows(pinned: tuple[np.ndarray | None, np.ndarray | None], rows: slice):
    return tuple(None if x is None else x[rows] for x in pinned)


def _in_parallel(ws: Workspace, pairs: list[tuple[str, str]], search: Callable[..., Any],
                 advance: Callable[[int], None] | None) -> dict[tuple[str, str], Any]:
    """Every pair's search in blocks of samples on ``ws.jobs`` processes, joined per pair."""
    from ..parallel import map_blocks

    _load_kernels(ws.model(pairs[0][0]))
    items = []
    for a, b in pairs:
        n = ws.sample_set(a).size
        per = max(_MIN_BLOCK, -(-n // (_BLOCKS_PER_JOB * ws.jobs)))
        items += [(a, b, start, min(n, start + per)) for start in range(0, n, per)]
    pinned = {(a, b): ws.pinned(a, b) for a, b in pairs}

    def task(item):
        a, b, start, stop = item
        rows = slice(start, stop)
        return item, search(a, b, rows, *_rows(pinned[a, b], rows), None)

    parts: dict[tuple[str, str], list[tuple[int, Any]]] = {pair: [] for pair in pairs}
    done = 0
    for (a, b, start, stop), part in map_blocks(task, items, jobs=ws.jobs):
        parts[a, b].append((start, part))
        done += stop - start
        if advance is not None:
            advance(done)
    return {pair: _join([p for _, p in sorted(found, key=lambda x: x[0])]) for pair, found in parts.items()}


def _load_kernels(model: ChainModel) -> None:
    """Load numba's runtime and the kernels every search runs (the chain walk, the solver) here,
    once, so that the workers forked for each pinch inherit them instead of loading them again
    (half a second for the runtime, some 50 ms a kernel, in every worker of every pool). One
    chain suffices: the walk is compiled for the argument types, which every chain shares."""
    from ._jit import load_runtime
    from .solve import box_least_squares

    load_runtime()
    model.jacobians(model.lower[None, :], (model.tip,))
    box_least_squares(lambda q, rows: (q - 0.5, np.ones((q.shape[0], 1, 1))), np.zeros((1, 1)),
                      np.zeros(1), np.ones(1), tol=1e-12)


#: Fewest samples per parallel block, and blocks per process of each pair. A search pays its
#: set-up (the partner grid's screens and index) once per block, so each pair's samples are cut
#: into one block per process and the pairs balance the load: measured on Case 4 (4,096
#: samples, alignment and tip), four blocks per process cost 1.7 x the CPU of one process, one
#: block per process the same CPU (2.05 x faster on two processes).
_MIN_BLOCK = 256
_BLOCKS_PER_JOB = 1


def _join(parts: list[Any]) -> Any:
    """One search result from the results of consecutive blocks of samples."""
    first = parts[0]
    if len(parts) == 1:
        return first
    if isinstance(first, SpanSearch):
        # Samples are the last axis of the masks and extras, the one before kB of partner_q.
        return SpanSearch(first.spans, np.concatenate([p.proven for p in parts], axis=-1),
                          np.concatenate([p.possible for p in parts], axis=-1),
                          np.concatenate([p.partner_q for p in parts], axis=-2),
                          {k: np.concatenate([p.extra[k] for p in parts], axis=-1) for k in first.extra})
    # Per-sample arrays along the first axis (AlignmentSearch).
    return type(first)(**{f.name: np.concatenate([getattr(p, f.name) for p in parts], axis=0)
                          for f in fields(first)})


def alignment(pinch: str, ws: Workspace, reference: str, partners: tuple[str, ...],
              progress: Progress) -> PinchResult:
    """Alignment (reference: the thumb) or no-thumb pinch (reference: the index)."""
    m = ws.settings.measure
    opts = ws.settings.for_pinch(pinch)
    assert isinstance(opts, AlignmentSettings)  # alignment and no-thumb pinch

    def search(a: str, b: str, rows: slice, lo, hi, advance):
        return search_alignment(ws.sample_set(a).angles[rows], ws.model(a), ws.model(b), ws.seeds(b),
                                angle_tol=m.angle_tol, seeds=m.seeds, overlap=opts.overlap, partner_lower=lo,
                                partner_upper=hi, seed_points=ws.seed_points(b), progress=advance)

    for digit in (reference, *partners):
        ws.seed_points(digit)  # made once, before any worker is forked
    label = f"{ws.hand.name} {pinch.replace('_', '-')} (converged)"
    forward, back = _both_ways(ws, reference, partners, label, progress, search)
    masks = {f: r.proven for f, r in forward.items()}
    digits = {reference: _digit_result(ws, reference, np.logical_or.reduce(list(masks.values())),
                                       np.logical_or.reduce([r.possible for r in forward.values()]),
                                       by_partner=masks, partner_q={f: r.partner_q for f, r in forward.items()})}
    for f, r in back.items():
        digits[f] = _digit_result(ws, f, r.proven, r.possible, by_partner={reference: r.proven},
                                  partner_q={reference: r.partner_q})
    return PinchResult(pinch, opts, digits, measure="converged")


def tip(ws: Workspace, fingers: tuple[str, ...], progress: Progress) -> PinchResult:
    """Tip pinch per span: the thumb against each finger, each finger against the thumb."""
    from .tip import search_tip

    opts, m, hand = ws.settings.tip, ws.settings.measure, ws.hand
    if opts.finger_ranges:
        raise OptionError("tip_ranges", "restricts the paper measure's grids only; under the converged "
                                        "measure, narrow the joint ranges in a hand spec instead")
    spans = np.asarray(opts.spans_hl, dtype=float)

    def search(a: str, b: str, rows: slice, lo, hi, advance):
        return search_tip(ws.sample_set(a).angles[rows], ws.model(a), ws.model(b), ws.seeds(b), hand.span_m(spans),
                          sample_is_thumb=a == "thumb", contact_tol=hand.span_m(m.contact_tol_hl),
                          partner_lower=lo, partner_upper=hi, progress=advance, seeds=m.seeds)

    forward, back = _both_ways(ws, "thumb", fingers, f"{hand.name} tip (converged)", progress, search)
    by_span = np.logical_or.reduce([r.proven for r in forward.values()])
    possible = np.logical_or.reduce([r.possible for r in forward.values()])
    digits = {"thumb": _digit_result(ws, "thumb", by_span.any(axis=0), possible.any(axis=0),
                                     by_partner={f: r.proven.any(axis=0) for f, r in forward.items()},
                                     by_span=by_span, possible_by_span=possible,
                                     partner_q={f: r.partner_q for f, r in forward.items()})}
    for f, r in back.items():
        digits[f] = _digit_result(ws, f, r.proven.any(axis=0), r.possible.any(axis=0),
                                  by_partner={"thumb": r.proven.any(axis=0)}, by_span=r.proven,
                                  possible_by_span=r.possible, partner_q={"thumb": r.partner_q})
    return PinchResult("tip", opts, digits, spans=spans, measure="converged")


def lateral(ws: Workspace, index: str, progress: Progress) -> PinchResult:
    """Lateral pinch per span and index phalanx: the thumb's distal segment against the index."""
    from .lateral import search_lateral

    opts, m, hand = ws.settings.lateral, ws.settings.measure, ws.hand
    spans = np.asarray(opts.spans_hl, dtype=float)

    def search(a: str, b: str, rows: slice, lo, hi, advance):
        return search_lateral(ws.sample_set(a).angles[rows], ws.model(a), ws.model(b), ws.seeds(b), hand.span_m(spans),
                              sample_is_thumb=a == "thumb", partner_lower=lo, partner_upper=hi, progress=advance,
                              contact_tol=hand.span_m(m.contact_tol_hl), starts=m.seeds)

    forward, back = _both_ways(ws, "thumb", (index,), f"{hand.name} lateral (converged)", progress, search)
    digits: dict[str, DigitResult] = {}
    for digit, partner, found in (("thumb", index, forward[index]), (index, "thumb", back[index])):
        proven, possible = found.proven, found.possible  # (S, K, N)
        first = np.argmax(proven, axis=1)  # the first phalanx proving each (span, sample)
        q = np.take_along_axis(found.partner_q, first[:, None, :, None], axis=1)[:, 0]
        mask = np.asarray(proven.any(axis=(0, 1)))
        digits[digit] = _digit_result(ws, digit, mask, np.asarray(possible.any(axis=(0, 1))),
                                      by_partner={partner: mask}, by_span=proven.any(axis=1),
                                      by_segment=proven.any(axis=0), possible_by_span=possible.any(axis=1),
                                      possible_by_segment=possible.any(axis=0), partner_q={partner: q})
    return PinchResult("lateral", opts, digits, spans=spans, measure="converged")


def run(pinch: str, ws: Workspace, digits: tuple[str, ...], progress: Progress) -> PinchResult:
    """The converged measure of ``pinch``; ``digits`` are those it reads, reference first
    (``handpinch.evaluate.RUNNERS``), and the caller has checked there are at least two."""
    reference, *partners = digits
    if pinch in ("alignment", "no_thumb"):
        return alignment(pinch, ws, reference, tuple(partners), progress)
    if pinch == "tip":
        return tip(ws, tuple(partners), progress)
    if pinch == "lateral":
        return lateral(ws, partners[0], progress)
    raise OptionError("pinch", f"no converged measure for pinch type '{pinch}'")

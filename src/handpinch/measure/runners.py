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
from dataclasses import dataclass, field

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


def alignment(pinch: str, ws: Workspace, reference: str, partners: tuple[str, ...],
              progress: Progress) -> PinchResult:
    """Alignment (reference: the thumb) or no-thumb pinch (reference: the index)."""
    m, hand = ws.settings.measure, ws.hand
    opts = ws.settings.for_pinch(pinch)
    assert isinstance(opts, AlignmentSettings)  # alignment and no-thumb pinch
    ref_n = ws.sample_set(reference).size
    total = len(partners) * ref_n + sum(ws.sample_set(f).size for f in partners)
    advance, close = _bar(progress, f"{hand.name} {pinch.replace('_', '-')} (converged)", total)
    step = _Offset(advance)
    try:
        ref_masks, ref_possible, ref_q = {}, {}, {}
        digits: dict[str, DigitResult] = {}
        for f in partners:
            lo, hi = ws.pinned(reference, f)
            found = search_alignment(ws.sample_set(reference).angles, ws.model(reference), ws.model(f),
                                     ws.seeds(f), angle_tol=m.angle_tol, seeds=m.seeds,
                                     overlap=opts.overlap, partner_lower=lo, partner_upper=hi,
                                     seed_points=ws.seed_points(f), progress=step(ref_n))
            ref_masks[f], ref_possible[f], ref_q[f] = found.proven, found.possible, found.partner_q
            lo, hi = ws.pinned(f, reference)
            back = search_alignment(ws.sample_set(f).angles, ws.model(f), ws.model(reference),
                                    ws.seeds(reference), angle_tol=m.angle_tol,
                                    seeds=m.seeds, overlap=opts.overlap, partner_lower=lo, partner_upper=hi,
                                    seed_points=ws.seed_points(reference), progress=step(ws.sample_set(f).size))
            digits[f] = _digit_result(ws, f, back.proven, back.possible, by_partner={reference: back.proven},
                                      partner_q={reference: back.partner_q})
        mask = np.logical_or.reduce(list(ref_masks.values()))
        possible = np.logical_or.reduce(list(ref_possible.values()))
        digits = {reference: _digit_result(ws, reference, mask, possible, by_partner=ref_masks,
                                           partner_q=ref_q), **digits}
    finally:
        close()
    return PinchResult(pinch, opts, digits, measure="converged")


def tip(ws: Workspace, fingers: tuple[str, ...], progress: Progress) -> PinchResult:
    """Tip pinch per span: the thumb against each finger, each finger against the thumb."""
    from .tip import search_tip

    opts, m, hand = ws.settings.tip, ws.settings.measure, ws.hand
    if opts.finger_ranges:
        raise OptionError("tip_ranges", "restricts the paper measure's grids only; under the converged "
                                        "measure, narrow the joint ranges in a hand spec instead")
    spans = np.asarray(opts.spans_hl, dtype=float)
    tol = hand.span_m(m.contact_tol_hl)
    thumb_n = ws.sample_set("thumb").size
    total = len(fingers) * thumb_n + sum(ws.sample_set(f).size for f in fingers)
    advance, close = _bar(progress, f"{hand.name} tip (converged)", total)
    step = _Offset(advance)
    try:
        per_finger, possible, thumb_q = {}, {}, {}
        digits: dict[str, DigitResult] = {}
        for f in fingers:
            lo, hi = ws.pinned("thumb", f)
            found = search_tip(ws.sample_set("thumb").angles, ws.model("thumb"), ws.model(f),
                               ws.seeds(f), hand.span_m(spans), sample_is_thumb=True,
                               contact_tol=tol, partner_lower=lo, partner_upper=hi, progress=step(thumb_n),
                               seeds=m.seeds)
            per_finger[f], possible[f], thumb_q[f] = found.proven, found.possible, found.partner_q
            lo, hi = ws.pinned(f, "thumb")
            back = search_tip(ws.sample_set(f).angles, ws.model(f), ws.model("thumb"),
                              ws.seeds("thumb"), hand.span_m(spans), sample_is_thumb=False,
                              contact_tol=tol, partner_lower=lo, partner_upper=hi,
                              progress=step(ws.sample_set(f).size), seeds=m.seeds)
            digits[f] = _digit_result(ws, f, back.proven.any(axis=0), back.possible.any(axis=0),
                                      by_partner={"thumb": back.proven.any(axis=0)}, by_span=back.proven,
                                      possible_by_span=back.possible, partner_q={"thumb": back.partner_q})
        by_span = np.logical_or.reduce(list(per_finger.values()))
        possible_by_span = np.logical_or.reduce(list(possible.values()))
        thumb = _digit_result(ws, "thumb", by_span.any(axis=0), possible_by_span.any(axis=0),
                              by_partner={f: v.any(axis=0) for f, v in per_finger.items()}, by_span=by_span,
                              possible_by_span=possible_by_span, partner_q=thumb_q)
    finally:
        close()
    return PinchResult("tip", opts, {"thumb": thumb, **digits}, spans=spans, measure="converged")


def lateral(ws: Workspace, index: str, progress: Progress) -> PinchResult:
    """Lateral pinch per span and index phalanx: the thumb's distal segment against the index."""
    from .lateral import search_lateral

    opts, m, hand = ws.settings.lateral, ws.settings.measure, ws.hand
    spans = np.asarray(opts.spans_hl, dtype=float)
    thumb_n, index_n = ws.sample_set("thumb").size, ws.sample_set(index).size
    advance, close = _bar(progress, f"{hand.name} lateral (converged)", thumb_n + index_n)
    step = _Offset(advance)
    digits: dict[str, DigitResult] = {}
    try:
        for digit, partner, is_thumb, n in (("thumb", index, True, thumb_n), (index, "thumb", False, index_n)):
            lo, hi = ws.pinned(digit, partner)
            found = search_lateral(ws.sample_set(digit).angles, ws.model(digit), ws.model(partner),
                                   ws.seeds(partner), hand.span_m(spans),
                                   sample_is_thumb=is_thumb, partner_lower=lo, partner_upper=hi,
                                   progress=step(n), contact_tol=hand.span_m(m.contact_tol_hl), starts=m.seeds)
            proven, possible = found.proven, found.possible  # (S, K, N)
            first = np.argmax(proven, axis=1)  # the first phalanx proving each (span, sample)
            q = np.take_along_axis(found.partner_q, first[:, None, :, None], axis=1)[:, 0]
            mask = np.asarray(proven.any(axis=(0, 1)))
            digits[digit] = _digit_result(ws, digit, mask, np.asarray(possible.any(axis=(0, 1))),
                                          by_partner={partner: mask},
                                          by_span=proven.any(axis=1), by_segment=proven.any(axis=0),
                                          possible_by_span=possible.any(axis=1),
                                          possible_by_segment=possible.any(axis=0), partner_q={partner: q})
    finally:
        close()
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

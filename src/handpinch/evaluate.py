"""Run the pinch detectors a user asks for on a hand and collect an Evaluation.

Each pinch type is one row of ``RUNNERS``: the digits it reads and the function that turns
their samples into its result. ``evaluate`` samples every digit it needs once, reports a pinch
the hand cannot form as not applicable, and runs the others under one progress wrapper.

Units: alignment's ``eps`` is dimensionless (``|1 - v_t . v_f|``); spans and the distance
tolerance of lateral and tip pinch are in hand lengths and are converted with ``hand.span_m``
before the detectors see model-unit positions.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, replace
from functools import partial

import numpy as np

from . import paper
from .couplings import paired
from .errors import NotFoundError, OptionError
from .grid import JointGrid
from .hand import Hand
from .kinematics import DigitSamples, sample_digit
from .results import PINCHES, DigitResult, Evaluation, PinchResult
from .settings import Settings

#: A progress factory: ``(description, total) -> (advance(n_done), close())``.
ProgressFactory = Callable[[str, int], tuple[Callable[[int], None], Callable[[], None]]]
#: Called by a detector with the number of reference configurations done so far.
Advance = Callable[[int], None] | None


def evaluate(
    hand: Hand,
    settings: Settings | None = None,
    *,
    pinches: Iterable[str] = PINCHES,
    progress: ProgressFactory | None = None,
    **overrides,
) -> Evaluation:
    """Evaluate pinch types on a hand.

    Parameters
    ----------
    hand : the hand (``handpinch.load_hand``).
    settings : options (``handpinch.settings.Settings``); default the paper's.
    pinches : any of ``alignment``, ``no_thumb``, ``lateral``, ``tip``.
    progress : optional progress factory (the CLI passes tqdm bars).
    overrides : flat options over ``settings``: ``resolution``, ``step_deg``, ``eps``,
        ``overlap``, ``lateral_eps``, ``lateral_spans``, ``lateral_samples``, ``tip_eps``,
        ``tip_spans``, ``tip_ranges``, ``tip_full_denominator`` (``settings.OPTIONS``).

    Returns
    -------
    Evaluation
        Per pinch and digit: masks, counts and ratios. A pinch the hand cannot form (no thumb,
        no index finger, too few fingers) is reported as not applicable.

    Raises
    ------
    OptionError
        An unknown option, or a value the settings refuse (the message names the option).
    NotFoundError
        An unknown pinch type.
    """
    if settings is None:
        settings = Settings()
    elif not isinstance(settings, Settings):
        raise OptionError("settings", f"must be a handpinch.settings.Settings, got {type(settings).__name__}")
    settings = settings.with_options(**overrides)
    wanted = list(dict.fromkeys(pinches))
    for p in wanted:
        if p not in RUNNERS:
            raise NotFoundError("pinch type", p, PINCHES)
    timing: dict[str, float] = {}
    t0 = time.perf_counter()
    grids = {name: JointGrid.for_digit(d, settings.grid.resolution, step_deg=settings.grid.step_deg)
             for name, d in hand.digits.items()}
    reads = {p: RUNNERS[p].digits(hand) for p in wanted}
    converged = settings.measure.kind == "converged"
    if converged:
        from .measure.runners import Workspace

        workspace = Workspace(hand, settings)
    else:
        samples = _sample_read_digits(hand, grids, reads)
    timing["kinematics"] = time.perf_counter() - t0
    results = {}
    for pinch in wanted:
        t = time.perf_counter()
        if converged:
            result = _run_converged(pinch, hand, reads[pinch], workspace, progress)
        else:
            result = _run(pinch, hand, {d: samples[d] for d in reads[pinch]}, settings, progress)
            if not result.not_applicable:
                from .measure.limits import sampling_check

                result = replace(result, sampling=sampling_check(hand, pinch, reads[pinch], settings))
        timing[pinch] = time.perf_counter() - t
        results[pinch] = replace(result, seconds=timing[pinch])
    timing["total"] = time.perf_counter() - t0
    hand_info = {
        "hand_length": hand.hand_length,
        "handedness": hand.handedness,
        "mirrored": hand.mirrored,  # a left hand's positions are those of its mirror right hand
        "digits": {name: {"joints": list(g.joints), "samples": g.size} for name, g in grids.items()},
    }
    return Evaluation(hand.name, hand_info, settings, results, timing)


def _sample_read_digits(hand: Hand, grids: Mapping[str, JointGrid],
                        reads: Mapping[str, tuple[str, ...]]) -> dict[str, DigitSamples]:
    """Sample the digits the chosen pinches read (``pinch -> digits, reference first``), each once.

    Only a pinch whose runner needs phalanx points (lateral) samples its partners' points;
    everything else needs the distal joint and the tip.
    """
    with_points = {d for p, digits in reads.items() if RUNNERS[p].phalanx_points for d in digits[1:]}
    samples = {}
    for name, grid in grids.items():
        if any(name in r for r in reads.values()):
            d = hand.digit(name)
            frames = [d.distal, d.tip, *(d.points if name in with_points else ())]
            samples[name] = sample_digit(hand, name, grid, frames=frames)
    return samples


# --------------------------------------------------------------------------- per pinch


@dataclass(frozen=True)
class PinchRunner:
    """How one pinch type is evaluated.

    Attributes
    ----------
    label : its name on progress bars.
    reference : the digit whose configurations its detector streams (the progress total).
    partners : hand -> the other digits it reads.
    requires : the reason it is not applicable, when the hand lacks the reference or every partner.
    run : ``(hand, samples, settings, advance) -> PinchResult``; ``samples`` holds the
        reference's first, then those of the partners the hand has.
    phalanx_points : it reads the partners' phalanx points, not only distal joint and tip.
    """

    label: str
    reference: str
    partners: Callable[[Hand], Iterable[str]]
    requires: str
    run: Callable[[Hand, dict[str, DigitSamples], Settings, Advance], PinchResult]
    phalanx_points: bool = False

    def digits(self, hand: Hand) -> tuple[str, ...]:
        """The digits of ``hand`` it reads, reference first; none without the reference."""
        if self.reference not in hand.digits:
            return ()
        others = (d for d in self.partners(hand) if d in hand.digits and d != self.reference)
        return (self.reference, *others)


class _NotApplicable(Exception):
    """Raised by a runner that finds the hand cannot form its pinch; the message says why."""


def _run(pinch: str, hand: Hand, samples: dict[str, DigitSamples], settings: Settings,
         progress: ProgressFactory | None) -> PinchResult:
    """One pinch under one progress bar, or its not-applicable result."""
    runner = RUNNERS[pinch]
    if runner.reference not in samples or len(samples) < 2:
        return PinchResult(pinch, settings.for_pinch(pinch), {}, not_applicable=runner.requires)
    advance, close = (None, lambda: None) if progress is None else progress(
        f"{hand.name} {runner.label}", samples[runner.reference].size)
    try:
        return runner.run(hand, samples, settings, advance)
    except _NotApplicable as why:
        return PinchResult(pinch, settings.for_pinch(pinch), {}, not_applicable=str(why))
    finally:
        close()


def _run_converged(pinch: str, hand: Hand, digits: tuple[str, ...], workspace, progress: ProgressFactory | None
                   ) -> PinchResult:
    """The converged measure of one pinch (``handpinch.measure``), or its not-applicable result."""
    from .measure.runners import run

    runner = RUNNERS[pinch]
    if len(digits) < 2:
        return PinchResult(pinch, workspace.settings.for_pinch(pinch), {}, not_applicable=runner.requires,
                           measure="converged")
    if runner.phalanx_points and len(hand.digit(digits[1]).points) < 2:
        return PinchResult(pinch, workspace.settings.for_pinch(pinch), {}, measure="converged",
                           not_applicable=f"{digits[1]} has fewer than two phalanx points")
    return run(pinch, workspace, digits, progress)


def _alignment(pinch: str, hand: Hand, samples: dict[str, DigitSamples], settings: Settings,
               advance: Advance) -> PinchResult:
    """Alignment (reference: thumb) and no-thumb pinch (reference: index), Algorithm 1."""
    from .detect.alignment import detect_alignment

    opts = settings.alignment
    reference, *partners = samples
    ref = samples[reference]
    # Digits that share a cross-branch driver pair only at equal driver values (``couplings``).
    res = paired(lambda r, p: detect_alignment(
        ref.distal[r], ref.tip[r], {f: (samples[f].distal[p[f]], samples[f].tip[p[f]]) for f in p},
        eps=opts.eps, overlap=opts.overlap, reference=reference, progress=advance),
        ref.grid, {f: samples[f].grid for f in partners})
    digits = {reference: DigitResult(reference, ref.grid, res.reference_mask, ref.size, dict(res.reference_masks))}
    for f in partners:
        digits[f] = DigitResult(f, samples[f].grid, res.partner_masks[f], samples[f].size,
                                {reference: res.partner_masks[f]})
    return PinchResult(pinch, settings.for_pinch(pinch), digits)


def _lateral(hand: Hand, samples: dict[str, DigitSamples], settings: Settings, advance: Advance) -> PinchResult:
    """Lateral pinch, Algorithm 2: the thumb's distal segment against the index phalanges."""
    from .detect.lateral import detect_lateral

    opts = settings.lateral
    (_, thumb), (index, idx) = samples.items()
    points = idx.phalanx_points()
    if points.shape[1] < 2:
        raise _NotApplicable(f"{index} has fewer than two phalanx points")
    spans = np.asarray(opts.spans_hl, dtype=float)
    res = paired(lambda r, p: detect_lateral(
        thumb.distal[r], thumb.tip[r], points[p[index]], spans=hand.span_m(spans),
        eps=hand.span_m(opts.eps_hl), samples=opts.samples, progress=advance),
        thumb.grid, {index: idx.grid})
    digits = {
        "thumb": DigitResult("thumb", thumb.grid, res.thumb_detected, thumb.size, {index: res.thumb_detected},
                             by_span=res.thumb.any(axis=1), by_segment=res.thumb.any(axis=0)),
        index: DigitResult(index, idx.grid, res.index_detected, idx.size, {"thumb": res.index_detected},
                           by_span=res.index.any(axis=1), by_segment=res.index.any(axis=0)),
    }
    return PinchResult("lateral", opts, digits, spans=spans)


def _tip(hand: Hand, samples: dict[str, DigitSamples], settings: Settings, advance: Advance) -> PinchResult:
    """Tip pinch, Algorithm 3: thumb tip against each fingertip, optionally on restricted grids."""
    from .detect.tip import detect_tip

    opts = settings.tip
    spans = np.asarray(opts.spans_hl, dtype=float)
    thumb, fingers = samples["thumb"], [f for f in samples if f != "thumb"]
    partner_samples: dict[str, DigitSamples] = {}
    denominators = {}
    for f in fingers:
        digit = hand.digit(f)
        ranges = _suffix_ranges(digit.joints, opts.finger_ranges)
        if ranges:
            grid = JointGrid.for_digit(digit, settings.grid.resolution, step_deg=settings.grid.step_deg,
                                       ranges=ranges)
            partner_samples[f] = sample_digit(hand, f, grid)
        else:
            partner_samples[f] = samples[f]
        denominators[f] = samples[f].size if opts.full_denominator else partner_samples[f].size
    res = paired(lambda r, p: detect_tip(
        thumb.distal[r], thumb.tip[r], {f: (partner_samples[f].distal[p[f]], partner_samples[f].tip[p[f]]) for f in p},
        spans=hand.span_m(spans), eps=hand.span_m(opts.eps_hl), progress=advance),
        thumb.grid, {f: s.grid for f, s in partner_samples.items()})
    thumb_by_span = np.zeros((spans.size, thumb.size), dtype=bool)
    for f in fingers:
        thumb_by_span |= res.thumb[f]
    digits = {"thumb": DigitResult("thumb", thumb.grid, res.thumb_detected, thumb.size,
                                   {f: res.thumb[f].any(axis=0) for f in fingers}, by_span=thumb_by_span)}
    for f in fingers:
        s = partner_samples[f]
        digits[f] = DigitResult(f, s.grid, res.finger[f].any(axis=0), denominators[f],
                                {"thumb": res.finger[f].any(axis=0)}, by_span=res.finger[f])
    return PinchResult("tip", opts, digits, spans=spans)


def _suffix_ranges(joints: tuple[str, ...], ranges: Mapping[str, tuple[float, float]]) -> dict:
    out = {}
    for suffix, rng in ranges.items():
        for j in joints:
            if j == suffix or j.endswith("_" + suffix):
                out[j] = rng
    return out


def _fingers(hand: Hand) -> tuple[str, ...]:
    return hand.fingers


#: Every pinch type, in the order of ``PINCHES``. Lateral and no-thumb pinch need a digit
#: named ``index``.
RUNNERS: dict[str, PinchRunner] = {
    "alignment": PinchRunner("alignment", "thumb", _fingers, "needs a thumb and at least one finger",
                             partial(_alignment, "alignment")),
    "no_thumb": PinchRunner("no-thumb", paper.NO_THUMB_REFERENCE, _fingers,
                            "needs an index finger and at least one other finger", partial(_alignment, "no_thumb")),
    "lateral": PinchRunner("lateral", "thumb", lambda hand: ("index",), "needs a thumb and a digit named index",
                           _lateral, phalanx_points=True),
    "tip": PinchRunner("tip", "thumb", _fingers, "needs a thumb and at least one finger", _tip),
}

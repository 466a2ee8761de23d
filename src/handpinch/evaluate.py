"""Run the pinch detectors a user asks for on a hand and collect an Evaluation.

Units: alignment's ``eps`` is dimensionless (``|1 - v_t . v_f|``); spans and the distance
tolerance of lateral and tip pinch are in hand lengths and are converted with ``hand.span_m``
before the detectors see model-unit positions.
"""

from __future__ import annotations

import sys
import time
from collections.abc import Callable, Iterable, Mapping
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from . import paper
from .detect.geometry import spans as span_values
from .errors import HandpinchError, NotFoundError
from .grid import JointGrid
from .hand import Hand
from .kinematics import DigitSamples, sample_digit
from .results import PINCHES, DigitResult, Evaluation, PinchResult

#: A progress factory: ``(description, total) -> (advance(n_done), close())``.
ProgressFactory = Callable[[str, int], tuple[Callable[[int], None], Callable[[], None]]]


@dataclass(frozen=True)
class Settings:
    """Options of one evaluation; the defaults are the paper's.

    Attributes
    ----------
    resolution : grid preset (``res1``..``res3``); ``step_deg`` overrides it.
    eps : alignment tolerance on ``|1 - v_t . v_f|`` (dimensionless).
    overlap : ``open`` (L > 0, Algorithm 1) or ``closed`` (L >= 0, Section 4.1 text).
    lateral_eps, tip_eps : distance tolerances in hand lengths.
    lateral_spans, tip_spans : spans in hand lengths.
    lateral_samples : points per segment in lateral pinch.
    tip_ranges : per-finger joint range overrides used only for tip pinch; maps a joint-name
        suffix (``mcp_fe`` matches ``index_mcp_fe``) to ``(lower, upper)`` in radians.
    tip_full_denominator : with ``tip_ranges``, divide by the full grid's size (the paper's
        inferred setting) instead of the restricted grid's.
    """

    resolution: str = "res1"
    step_deg: float | None = None
    eps: float = 1e-5
    overlap: str = "open"
    lateral_eps: float = paper.LATERAL_SETTINGS["eps"]
    lateral_spans: tuple[float, ...] = tuple(
        span_values(paper.LATERAL_SETTINGS["span_max"], paper.LATERAL_SETTINGS["span_step"]).tolist())
    lateral_samples: int = paper.LATERAL_SETTINGS["samples"]
    tip_eps: float = paper.TIP_SETTINGS["eps"]
    tip_spans: tuple[float, ...] = tuple(span_values(paper.TIP_SETTINGS["span_max"], paper.TIP_SETTINGS["span_step"]).tolist())
    tip_ranges: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    tip_full_denominator: bool = True

    def to_dict(self) -> dict:
        """Plain-data form for JSON."""
        return {
            "resolution": None if self.step_deg else self.resolution,
            "step_deg": self.step_deg,
            "eps": self.eps,
            "overlap": self.overlap,
            "lateral": {"eps_hl": self.lateral_eps, "spans_hl": list(self.lateral_spans),
                        "samples": self.lateral_samples},
            "tip": {"eps_hl": self.tip_eps, "spans_hl": list(self.tip_spans),
                    "finger_ranges": {k: list(v) for k, v in self.tip_ranges.items()},
                    "full_denominator": self.tip_full_denominator},
        }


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
    settings : options; keyword ``overrides`` replace single fields (``resolution="res3"``).
    pinches : any of ``alignment``, ``no_thumb``, ``lateral``, ``tip``.
    progress : optional progress factory (the CLI passes tqdm bars).

    Returns
    -------
    Evaluation
        Per pinch and digit: masks, counts and ratios. A pinch the hand cannot form (no thumb,
        no index finger, too few fingers) is reported as not applicable.
    """
    settings = settings or Settings()
    if overrides:
        settings = Settings(**{**settings.__dict__, **overrides})
    if settings.overlap not in ("open", "closed"):
        raise HandpinchError(f"overlap must be 'open' or 'closed', got {settings.overlap!r}")
    wanted = list(dict.fromkeys(pinches))
    for p in wanted:
        if p not in PINCHES:
            raise NotFoundError("pinch type", p, PINCHES)
    timing: dict[str, float] = {}
    t0 = time.perf_counter()
    grids = {
        name: JointGrid.for_digit(d, settings.resolution, step_deg=settings.step_deg)
        for name, d in hand.digits.items()
    }
    # Only lateral pinch needs the index's phalanx points; everything else needs distal and tip.
    # Sample only the digits the chosen pinches read; only lateral pinch needs the index's
    # phalanx points, everything else needs distal joint and tip.
    needed = {d for p in wanted for d in _DIGITS_READ[p](hand)}
    samples = {}
    for name, grid in grids.items():
        if name not in needed:
            continue
        d = hand.digit(name)
        frames = [d.distal, d.tip, *(d.points if (name == "index" and "lateral" in wanted) else ())]
        samples[name] = sample_digit(hand, name, grid, frames=frames)
    timing["kinematics"] = time.perf_counter() - t0
    runners = {"alignment": _alignment, "no_thumb": _no_thumb, "lateral": _lateral, "tip": _tip}
    results = {}
    for pinch in wanted:
        t = time.perf_counter()
        result = runners[pinch](hand, samples, settings, progress)
        timing[pinch] = time.perf_counter() - t
        results[pinch] = PinchResult(**{**result.__dict__, "seconds": timing[pinch]})
    timing["total"] = time.perf_counter() - t0
    hand_info = {
        "hand_length": hand.hand_length,
        "handedness": hand.handedness,
        "mirrored": hand.mirrored,  # a left hand's positions are those of its mirror right hand
        "digits": {name: {"joints": list(g.joints), "samples": g.size} for name, g in grids.items()},
    }
    return Evaluation(hand.name, hand_info, settings.to_dict(), results, timing)


# --------------------------------------------------------------------------- per pinch

#: Which digits each pinch reads. Lateral and no-thumb pinch need a digit named ``index``.
_DIGITS_READ = {
    "alignment": lambda hand: ("thumb", *hand.fingers),
    "no_thumb": lambda hand: hand.fingers if "index" in hand.digits else (),
    "lateral": lambda hand: ("thumb", "index"),
    "tip": lambda hand: ("thumb", *hand.fingers),
}


def _na(pinch: str, reason: str, settings: dict) -> PinchResult:
    return PinchResult(pinch, settings, {}, not_applicable=reason)


def _bar(progress: ProgressFactory | None, what: str, total: int):
    if progress is None:
        return None, lambda: None
    return progress(what, total)


def _alignment(hand, samples, settings, progress) -> PinchResult:
    from .detect.alignment import detect_alignment

    opts = {"eps": settings.eps, "overlap": settings.overlap}
    fingers = [f for f in hand.fingers if f in samples]
    if "thumb" not in samples or not fingers:
        return _na("alignment", "needs a thumb and at least one finger", opts)
    ref = samples["thumb"]
    advance, close = _bar(progress, f"{hand.name} alignment", ref.size)
    try:
        res = detect_alignment(ref.distal, ref.tip, {f: (samples[f].distal, samples[f].tip) for f in fingers},
                               eps=settings.eps, overlap=settings.overlap, reference="thumb", progress=advance)
    finally:
        close()
    digits = {"thumb": DigitResult("thumb", ref.grid, res.reference_mask, ref.size, dict(res.reference_masks))}
    for f in fingers:
        digits[f] = DigitResult(f, samples[f].grid, res.partner_masks[f], samples[f].size, {"thumb": res.partner_masks[f]})
    return PinchResult("alignment", opts, digits)


def _no_thumb(hand, samples, settings, progress) -> PinchResult:
    from .detect.alignment import detect_alignment

    opts = {"eps": settings.eps, "overlap": settings.overlap}
    fingers = [f for f in hand.fingers if f in samples]
    if "index" not in samples or len(fingers) < 2:
        return _na("no_thumb", "needs an index finger and at least one other finger", opts)
    reference, partners = "index", [f for f in fingers if f != "index"]
    ref = samples[reference]
    advance, close = _bar(progress, f"{hand.name} no-thumb", ref.size)
    try:
        res = detect_alignment(ref.distal, ref.tip, {f: (samples[f].distal, samples[f].tip) for f in partners},
                               eps=settings.eps, overlap=settings.overlap, reference=reference, progress=advance)
    finally:
        close()
    digits = {reference: DigitResult(reference, ref.grid, res.reference_mask, ref.size, dict(res.reference_masks))}
    for f in partners:
        digits[f] = DigitResult(f, samples[f].grid, res.partner_masks[f], samples[f].size, {reference: res.partner_masks[f]})
    return PinchResult("no_thumb", {**opts, "reference": reference}, digits)


def _lateral(hand, samples, settings, progress) -> PinchResult:
    from .detect.lateral import detect_lateral

    spans = np.asarray(settings.lateral_spans, dtype=float)
    opts = {"eps_hl": settings.lateral_eps, "samples": settings.lateral_samples}
    index = "index"
    if "thumb" not in samples or index not in samples:
        return _na("lateral", "needs a thumb and a digit named index", opts)
    thumb, idx = samples["thumb"], samples[index]
    points = idx.phalanx_points()
    if points.shape[1] < 2:
        return _na("lateral", f"{index} has fewer than two phalanx points", opts)
    advance, close = _bar(progress, f"{hand.name} lateral", thumb.size)
    try:
        res = detect_lateral(thumb.distal, thumb.tip, points, spans=hand.span_m(spans), eps=hand.span_m(settings.lateral_eps),
                             samples=settings.lateral_samples, progress=advance)
    finally:
        close()
    digits = {
        "thumb": DigitResult("thumb", thumb.grid, res.thumb_detected, thumb.size, {index: res.thumb_detected},
                             by_span=res.thumb.any(axis=1), by_segment=res.thumb.any(axis=0)),
        index: DigitResult(index, idx.grid, res.index_detected, idx.size, {"thumb": res.index_detected},
                           by_span=res.index.any(axis=1), by_segment=res.index.any(axis=0)),
    }
    return PinchResult("lateral", {**opts, "index": index}, digits, spans=spans)


def _tip(hand, samples, settings, progress) -> PinchResult:
    from .detect.tip import detect_tip

    spans = np.asarray(settings.tip_spans, dtype=float)
    opts = {"eps_hl": settings.tip_eps, "finger_ranges": {k: list(v) for k, v in settings.tip_ranges.items()},
            "full_denominator": settings.tip_full_denominator}
    fingers = [f for f in hand.fingers if f in samples]
    if "thumb" not in samples or not fingers:
        return _na("tip", "needs a thumb and at least one finger", opts)
    thumb = samples["thumb"]
    partner_samples: dict[str, DigitSamples] = {}
    denominators = {}
    for f in fingers:
        digit = hand.digit(f)
        ranges = _suffix_ranges(digit.joints, settings.tip_ranges)
        if ranges:
            grid = JointGrid.for_digit(digit, settings.resolution, step_deg=settings.step_deg, ranges=ranges)
            partner_samples[f] = sample_digit(hand, f, grid)
        else:
            partner_samples[f] = samples[f]
        denominators[f] = samples[f].size if settings.tip_full_denominator else partner_samples[f].size
    advance, close = _bar(progress, f"{hand.name} tip", thumb.size)
    try:
        res = detect_tip(thumb.distal, thumb.tip, {f: (s.distal, s.tip) for f, s in partner_samples.items()},
                         spans=hand.span_m(spans), eps=hand.span_m(settings.tip_eps), progress=advance)
    finally:
        close()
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


# --------------------------------------------------------------------------- CLI edge


def tqdm_progress(enabled: bool) -> ProgressFactory | None:
    """A progress factory drawing tqdm bars on stderr, or None when disabled or not a terminal."""
    if not enabled or not sys.stderr.isatty():
        return None
    from tqdm import tqdm

    def factory(what: str, total: int):
        bar = tqdm(total=total, desc=what, unit="cfg", unit_scale=True, file=sys.stderr, leave=False)

        def advance(done: int) -> None:
            bar.update(done - bar.n)

        return advance, bar.close

    return factory


def run_evaluate_command(args) -> int:
    """``handpinch evaluate``: evaluate, print a table, write JSON / npz."""
    from .cli import load_from_args
    from .report.tables import evaluation_table

    hand = load_from_args(args)
    if not (np.isfinite(args.eps) and args.eps > 0):
        raise HandpinchError(f"--eps must be positive and finite, got {args.eps}")
    eps = args.eps
    if args.angle_tol is not None:
        if not 0 < args.angle_tol < 90:
            raise HandpinchError(f"--angle-tol must be between 0 and 90 degrees, got {args.angle_tol}")
        eps = 1.0 - np.cos(np.radians(args.angle_tol))
    distance = args.eps if args.distance_tol is None else args.distance_tol
    if not (np.isfinite(distance) and distance > 0):
        raise HandpinchError(f"--distance-tol must be positive and finite, got {distance}")
    pinches = [p.strip() for p in args.pinch.split(",") if p.strip()]
    if not pinches:
        raise HandpinchError("--pinch names no pinch type; choose from alignment,no_thumb,lateral,tip")
    # Refuse unusable output paths before the work, not after it.
    if args.json not in (None, "-") and Path(args.json).is_dir():
        raise HandpinchError(f"--json {args.json}: is a folder; give a file name")
    if args.out and Path(args.out).exists() and not Path(args.out).is_dir():
        raise HandpinchError(f"--out {args.out}: exists and is not a folder")
    settings = Settings(resolution=args.res, step_deg=args.step, eps=float(eps),
                        lateral_eps=distance, tip_eps=distance)
    ev = evaluate(hand, settings, pinches=pinches, progress=tqdm_progress(not args.quiet))
    if args.json == "-":
        print(ev.to_json(indent=2))
    else:
        print(evaluation_table(ev))
    if args.json and args.json != "-":
        Path(args.json).write_text(ev.to_json(indent=2), encoding="utf-8")
        print(f"wrote {args.json}", file=sys.stderr)
    if args.out:
        out = Path(args.out)
        out.mkdir(parents=True, exist_ok=True)
        (out / "results.json").write_text(ev.to_json(indent=2), encoding="utf-8")
        ev.save(out / "results.npz")
        print(f"wrote {out / 'results.json'} and {out / 'results.npz'}", file=sys.stderr)
    return 0

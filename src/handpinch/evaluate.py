"""Run the pinch detectors a user asks for on a hand and collect an Evaluation.

Each pinch type is one row of ``RUNNERS``: the digits it reads and the functions that measure
it, the paper's (``handpinch.paper_measure``) and the converged one (``handpinch.measure``).
``evaluate`` reports a pinch the hand cannot form as not applicable, and runs the others under
one progress bar each. ``jobs`` spreads the work over processes; it never changes a result.
"""

from __future__ import annotations

import time
from collections.abc import Callable, Iterable
from dataclasses import dataclass, replace
from functools import partial

from . import paper, paper_measure
from .errors import NotFoundError, OptionError
from .grid import JointGrid
from .hand import Hand
from .paper_measure import Digits, NotApplicable
from .parallel import resolve_jobs
from .results import PINCHES, Evaluation, PinchResult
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
    jobs: int | None = 1,
    **overrides,
) -> Evaluation:
    """Evaluate pinch types on a hand.

    Parameters
    ----------
    hand : the hand (``handpinch.load_hand``).
    settings : options (``handpinch.settings.Settings``); default the paper's.
    pinches : any of ``alignment``, ``no_thumb``, ``lateral``, ``tip``.
    progress : optional progress factory (the CLI passes tqdm bars).
    jobs : worker processes (``handpinch.parallel``); None or 0 for every core. The results
        are identical, bit for bit, whatever the number.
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
    n_jobs = resolve_jobs(jobs)
    converged = settings.measure.kind == "converged"
    if converged:
        from .measure.runners import Workspace

        workspace = Workspace(hand, settings, jobs=n_jobs)
    timing["kinematics"] = time.perf_counter() - t0
    results = {}
    for pinch in wanted:
        t = time.perf_counter()
        if converged:
            result = _run_converged(pinch, hand, reads[pinch], workspace, progress)
        else:
            result = _run(pinch, Digits(hand, grids, reads[pinch], n_jobs), settings, progress)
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
    run : ``(digits, settings, advance) -> PinchResult`` (``handpinch.paper_measure``), the
        digits the reference first, then the partners the hand has.
    phalanx_points : it reads the partners' phalanx points, not only distal joint and tip.
    """

    label: str
    reference: str
    partners: Callable[[Hand], Iterable[str]]
    requires: str
    run: Callable[[Digits, Settings, Advance], PinchResult]
    phalanx_points: bool = False

    def digits(self, hand: Hand) -> tuple[str, ...]:
        """The digits of ``hand`` it reads, reference first; none without the reference."""
        if self.reference not in hand.digits:
            return ()
        others = (d for d in self.partners(hand) if d in hand.digits and d != self.reference)
        return (self.reference, *others)


def _run(pinch: str, digits: Digits, settings: Settings, progress: ProgressFactory | None) -> PinchResult:
    """One pinch under one progress bar, or its not-applicable result."""
    runner = RUNNERS[pinch]
    if len(digits.names) < 2:
        return PinchResult(pinch, settings.for_pinch(pinch), {}, not_applicable=runner.requires)
    advance, close = (None, lambda: None) if progress is None else progress(
        f"{digits.hand.name} {runner.label}", digits.grids[digits.reference].size)
    try:
        return runner.run(digits, settings, advance)
    except NotApplicable as why:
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


def _fingers(hand: Hand) -> tuple[str, ...]:
    return hand.fingers


#: Every pinch type, in the order of ``PINCHES``. Lateral and no-thumb pinch need a digit
#: named ``index``.
RUNNERS: dict[str, PinchRunner] = {
    "alignment": PinchRunner("alignment", "thumb", _fingers, "needs a thumb and at least one finger",
                             partial(paper_measure.alignment, "alignment")),
    "no_thumb": PinchRunner("no-thumb", paper.NO_THUMB_REFERENCE, _fingers,
                            "needs an index finger and at least one other finger",
                            partial(paper_measure.alignment, "no_thumb")),
    "lateral": PinchRunner("lateral", "thumb", lambda hand: ("index",), "needs a thumb and a digit named index",
                           paper_measure.lateral, phalanx_points=True),
    "tip": PinchRunner("tip", "thumb", _fingers, "needs a thumb and at least one finger", paper_measure.tip),
}

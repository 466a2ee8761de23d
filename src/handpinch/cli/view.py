"""``handpinch view``: the viewer from the command line.

``handpinch view HAND [HAND ...] [--results FILE.npz ...] [--static FILE.html] [--port N]``
loads the hands and draws each one's reachable fingertip clouds and the detections of every
pinch type under a legend of ratios: those of ``--results`` (given once per hand, in the order of
the hands), else of an evaluation run here (the converged measure at ``VIEW_SAMPLES`` samples per
digit unless ``--samples``/``--measure`` say otherwise; the options are ``evaluate``'s). One hand also gets one example posture per pinch type, or with ``--postures N`` the
posture browser: an animation through up to N detected pairs of ``--pinch`` (optionally one
``--partner`` and one ``--span``). Two or more hands are drawn side by side. ``--static``
writes a self-contained page and exits; otherwise the scene is served on 127.0.0.1 until
Ctrl-C, and the server process is stopped on the way out.

``handpinch view --sweep DIR --key KEY`` shows one candidate of a finished sweep instead, its
hand rebuilt from its record (``handpinch.sweep.candidate``); ``--sweep DIR`` alone lists the
best candidates with their keys.
"""

from __future__ import annotations

import argparse
import os
import sys
import tempfile
import time
from pathlib import Path
from typing import Any

from .._optional import require
from ..errors import OptionError
from ..results import Evaluation
from ..results_io import load_results
from .common import (
    check_output_file,
    evaluate_options,
    jobs_from,
    load_from_args,
    tqdm_progress,
    xacro_args,
)

#: Environment variable giving the per-cloud cap when ``--max-points`` is not given.
MAX_POINTS_ENV = "HANDPINCH_VIEW_MAX_POINTS"
#: The per-cloud cap when neither the flag nor the environment gives one (viz.DEFAULT_MAX_POINTS;
#: repeated here so that reading options needs no viewer installed).
DEFAULT_MAX_POINTS = 20_000
#: Sobol samples per digit when ``view`` evaluates a hand itself (no ``--results``) under the
#: converged measure: a view-sized set, evaluated in seconds per pinch, whose ratios carry a
#: standard error of a point or two; ``paper.CONVERGED_SAMPLES`` is the report-sized one.
VIEW_SAMPLES = 1024
#: The pinch types ``view`` evaluates itself (and ``--pinch``, if another).
VIEW_PINCHES = ("alignment", "no_thumb", "tip")
#: The ``handpinch.measure`` module holding each pinch type's converged search.
#: Options that only shape an evaluation ``view`` runs itself (attribute -> flag).
_EVALUATION_ONLY = {"samples": "--samples", "seed": "--seed", "contact_tol": "--contact-tol",
                    "angle_tol": "--angle-tol", "step": "--step"}


def max_points_from(args: argparse.Namespace) -> int:
    """The per-cloud cap: ``--max-points`` if given, else ``$HANDPINCH_VIEW_MAX_POINTS``, else 20,000.

    Raises
    ------
    OptionError
        The value is not a whole number, or is less than 1; the option is the flag or the
        environment variable the value came from.
    """
    value = getattr(args, "max_points", None)
    where = "--max-points"
    if value is None:
        value, where = os.environ.get(MAX_POINTS_ENV), MAX_POINTS_ENV
    if value is None or (isinstance(value, str) and not value.strip()):
        return DEFAULT_MAX_POINTS
    try:
        cap = int(value)
    except (TypeError, ValueError):
        raise OptionError(where, f"expected a whole number of at least 1, got {value!r}") from None
    if cap < 1:
        raise OptionError(where, f"the point cap must be at least 1, got {cap}")
    return cap


def _hands_of(args: argparse.Namespace) -> list[str]:
    hands = args.hand
    return [hands] if isinstance(hands, str) else list(hands)


def _check_options(args: argparse.Namespace) -> tuple[Path | None, list[Path], int]:
    static = check_output_file("--static", args.static)
    if not _hands_of(args) and getattr(args, "sweep", None) is None:
        raise OptionError("HAND", "give at least one hand (or --sweep DIR --key KEY for a sweep's candidate)")
    results = [Path(r) for r in (getattr(args, "results", None) or [])]
    if isinstance(getattr(args, "results", None), str):
        results = [Path(args.results)]
    for path in results:
        if not path.is_file():
            raise OptionError("--results", f"{path}: no such file (write one with 'handpinch evaluate --out DIR')")
    hands = _hands_of(args)
    for name, flag in _EVALUATION_ONLY.items():
        if results and getattr(args, name, None) is not None:
            raise OptionError(flag, "shapes the evaluation of hands given without --results; "
                                    "a results file holds its own")
    if results and len(results) != len(hands):
        raise OptionError("--results", f"give --results once per HAND, in the same order: "
                                       f"{len(hands)} hands, {len(results)} results")
    if not 0 <= args.port < 65536:
        raise OptionError("--port", f"must be in 0..65535, got {args.port}")
    postures = getattr(args, "postures", None)
    if postures is not None:
        if postures < 1:
            raise OptionError("--postures", f"must be at least 1, got {postures}")
        if len(hands) != 1:
            raise OptionError("--postures", f"the posture browser shows one hand, got {len(hands)}")
    else:
        for flag in ("partner", "span"):
            if getattr(args, flag, None) is not None:
                raise OptionError(f"--{flag}", "applies to the posture browser: give --postures N too")
    return static, results, max_points_from(args)


def _one_hand(args, hand, results, cap):
    from ..viz import hand_viewer

    kwargs = {"max_points": cap, "xacro_args": xacro_args(args.xacro_arg or [])}
    pinch = getattr(args, "pinch", None)
    if getattr(args, "postures", None) is None:
        visible = {pinch: True} if pinch and results is not None else None
        return hand_viewer(hand, results, visible=visible, **kwargs)
    if pinch is None:
        pinch = next(p for p, r in results.pinches.items() if not r.not_applicable and r.digits)
    # The browser poses the hand itself: the detected clouds start hidden, a toggle away.
    viewer = hand_viewer(hand, results, examples=None, visible={}, **kwargs)
    postures = viewer.add_postures(results, pinch, args.partner, args.span, args.postures)
    if not 0 <= args.frame < len(postures):
        raise OptionError("--frame", f"must be in 0..{len(postures) - 1} ({len(postures)} postures), got {args.frame}")
    viewer.start_frame = args.frame
    return viewer


def evaluate_hands(args: argparse.Namespace, hands: list) -> list[Evaluation]:
    """Evaluate each hand with ``evaluate``'s options (``common.evaluate_options``), the converged
    measure at ``VIEW_SAMPLES`` samples per digit unless ``--samples`` gives another number.

    The pinch types are ``VIEW_PINCHES`` and ``--pinch``.
    """
    from ..evaluate import evaluate

    if getattr(args, "measure", None) == "converged" and getattr(args, "samples", None) is None:
        args = argparse.Namespace(**{**vars(args), "samples": VIEW_SAMPLES})
    options = evaluate_options(args)
    pinches = list(dict.fromkeys([*VIEW_PINCHES, *([args.pinch] if getattr(args, "pinch", None) else [])]))
    progress = tqdm_progress(not getattr(args, "quiet", False))
    jobs = jobs_from(args)
    return [evaluate(hand, pinches=pinches, progress=progress, jobs=jobs, **options) for hand in hands]


def _check_sweep(args: argparse.Namespace) -> None:
    """``--sweep DIR [--key KEY]``: the candidate comes from the sweep's record, so options that
    name another hand, spec or results are refused."""
    if args.sweep is None:
        raise OptionError("--key", "needs --sweep DIR, the sweep's output folder")
    if not Path(args.sweep).is_dir():
        raise OptionError("--sweep", f"{args.sweep}: no such folder")
    if _hands_of(args):
        raise OptionError("--sweep", f"shows a sweep's candidate: give no HAND (got {' '.join(_hands_of(args))})")
    for flag, value in (("--results", getattr(args, "results", None)), ("--spec", args.spec),
                        ("--root", args.root), ("--xacro-arg", args.xacro_arg)):
        if value:
            raise OptionError(flag, "does not apply with --sweep: the candidate's record gives its model and spec")
    if getattr(args, "postures", None) is not None:
        raise OptionError("--postures", "needs masks; a sweep's records hold ratios only")


def _list_best(out: Path) -> int:
    """Print the sweep's best candidates (the report's ranking) with their keys."""
    from ..sweep.candidate import keys, ranking, sweep_file
    from ..sweep.report import BEST_SHOWN
    from ..sweep.table import objective_value

    goals, ranked = ranking(out)
    varied = sweep_file(out)[1]
    total = len(keys(out))
    by = f"by {goals[0].name} ({goals[0].goal})" if goals else "by index"
    print(f"{out}: {total} candidates, {len(ranked)} evaluated; the best {by}:")
    for c in ranked[:BEST_SHOWN]:
        values = "  ".join(f"{o.name}={objective_value(c.record, o):.4g}" for o in goals)
        print(f"  {c.label(varied)}  {values}")
    print(f"open one with: handpinch view --sweep {out} --key KEY [--static FILE.html]")
    return 0


def _sweep_viewer(args: argparse.Namespace, folder: Path, cap: int):
    """The viewer of the candidates ``--key`` of ``--sweep`` (side by side when there are several),
    their hands rebuilt in ``folder``."""
    from ..errors import SpecError
    from ..sweep.candidate import find_candidate, ratio_notes, rebuild, sweep_file
    from ..viz import compare_viewer, hand_viewer

    candidates = [find_candidate(args.sweep, key) for key in args.key]
    hands = [rebuild(c, folder / str(k)) for k, c in enumerate(candidates)]
    try:
        varied: tuple[str, ...] | None = sweep_file(Path(args.sweep))[1]
    except SpecError:  # the record is enough to show the hand: name all its args instead
        varied = None
    print(f"handpinch: {', '.join(c.key for c in candidates)}: the sweep's records hold ratios, not masks: "
          "drawing the hands and their reachable clouds, the ratios as notes", file=sys.stderr)
    viewer: Any
    if len(hands) == 1:
        viewer = hand_viewer(hands[0], None, max_points=cap)
        each = [viewer]
    else:
        viewer = compare_viewer(hands, None, max_points=cap)
        each = list(viewer.viewers)
    for v, c in zip(each, candidates, strict=True):
        v.note(f"sweep candidate {c.label(varied)}")
        for line in ratio_notes(c):
            v.note(line)
    return hands, viewer, [x for v in each for x in v.layers], sum(len(v.examples) for v in each)


def run(args: argparse.Namespace) -> int:
    """Build the scene from the parsed arguments, then write it (``--static``) or serve it."""
    if getattr(args, "sweep", None) is not None or getattr(args, "key", None) is not None:
        _check_sweep(args)
        if args.key is None:
            return _list_best(Path(args.sweep))
        static, _, cap = _check_options(args)
        require("meshcat", "viz")
        with tempfile.TemporaryDirectory(prefix="handpinch-view-") as tmp:
            hands, viewer, layers, examples = _sweep_viewer(args, Path(tmp), cap)
            return _show(args, viewer, hands, layers, examples, [], static, cap)
    static, results_paths, cap = _check_options(args)
    require("meshcat", "viz")
    from ..viz import compare_viewer

    results = [load_results(p) for p in results_paths]
    hands = [load_from_args(argparse.Namespace(**{**vars(args), "hand": name})) for name in _hands_of(args)]
    for hand, ev in zip(hands, results, strict=False):
        # Results that know how to check their hand say so; the viewer also compares the joint
        # names of every digit it draws (layers.TipCache).
        check_hand = getattr(ev, "check_hand", None)
        if callable(check_hand):
            check_hand(hand)
    results = results or evaluate_hands(args, hands)
    if len(hands) == 1:
        viewer = _one_hand(args, hands[0], results[0] if results else None, cap)
        layers, examples = viewer.layers, len(viewer.examples)
        frames = viewer.captions()
    else:
        viewer = compare_viewer(hands, results, max_points=cap, xacro_args=xacro_args(args.xacro_arg or []))
        layers, examples, frames = [x for v in viewer.viewers for x in v.layers], 0, []
    return _show(args, viewer, hands, layers, examples, frames, static, cap)


def _show(args, viewer, hands, layers, examples: int, frames: list, static: Path | None, cap: int) -> int:
    """Say what the scene holds, then write it (``--static``) or serve it until Ctrl-C."""
    shown = sum(x.shown for x in layers)
    names = ", ".join(h.name for h in hands)
    print(f"{names}: {len(layers)} point clouds, {shown:,} points (at most {cap:,} per cloud), "
          f"{examples} example postures" + (f", {len(frames)} frames in the posture browser" if frames else ""),
          file=sys.stderr)
    if static is not None:
        viewer.save_html(static)
        print(f"wrote {static} ({static.stat().st_size / 2**20:.1f} MB)", file=sys.stderr)
        return 0
    with viewer:
        url = viewer.serve(args.port)
        print(f"viewer at {url}  (listening on 127.0.0.1 only; Ctrl-C to stop)", flush=True)
        for k, frame in enumerate(frames):  # the live page has no caption: the frames, once
            print(f"  t = {k / viewer.fps:g} s: {frame['title']}", flush=True)
        while viewer.server is not None and viewer.server.running:
            time.sleep(0.5)
    print("handpinch: error: the viewer server stopped unexpectedly", file=sys.stderr)
    return 1

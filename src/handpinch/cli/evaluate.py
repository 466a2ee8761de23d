"""``handpinch evaluate``: detect pinch configurations, print a table, write JSON and masks."""

from __future__ import annotations

import argparse
import math
import sys
from dataclasses import dataclass

from ..errors import OptionError
from ..results import PINCHES
from ..results_io import save_results
from .common import (
    check_output_file,
    check_output_folder,
    check_step,
    load_from_args,
    positive,
    tqdm_progress,
)


@dataclass(frozen=True)
class Tolerances:
    """The detectors' tolerances read from the command line.

    Attributes
    ----------
    eps : alignment tolerance on ``|1 - v_t . v_f|`` (dimensionless).
    distance : lateral and tip distance tolerance in hand lengths.
    """

    eps: float
    distance: float


def tolerances(eps: float, angle_tol: float | None, distance_tol: float | None) -> Tolerances:
    """``--eps``, ``--angle-tol`` and ``--distance-tol`` checked and combined.

    ``--angle-tol`` replaces ``--eps`` for alignment by ``1 - cos(angle)``; the distance
    tolerance defaults to ``--eps``, the paper's single tolerance for every pinch.
    """
    base = positive("--eps", eps)
    alignment = base
    if angle_tol is not None:
        if not (math.isfinite(angle_tol) and 0 < angle_tol < 90):
            raise OptionError("--angle-tol", f"must be between 0 and 90 degrees, got {angle_tol}")
        alignment = 1.0 - math.cos(math.radians(angle_tol))
    distance = base if distance_tol is None else positive("--distance-tol", distance_tol)
    return Tolerances(alignment, distance)


def pinch_list(text: str) -> list[str]:
    """``--pinch alignment,tip`` as a list, each name checked."""
    names = [p.strip() for p in text.split(",") if p.strip()]
    if not names:
        raise OptionError("--pinch", f"names no pinch type; choose from {','.join(PINCHES)}")
    for name in names:
        if name not in PINCHES:
            raise OptionError("--pinch", f"no pinch type '{name}'; valid: {', '.join(PINCHES)}")
    return names


def run(args: argparse.Namespace) -> int:
    """Evaluate the pinches asked for; print the table (or JSON with ``--json -``); write files."""
    from ..evaluate import evaluate
    from ..report.tables import evaluation_table

    tol = tolerances(args.eps, args.angle_tol, args.distance_tol)
    pinches = pinch_list(args.pinch)
    step = check_step(args.step)
    json_path = check_output_file("--json", args.json, stdout=True)
    out = check_output_folder("--out", args.out)
    hand = load_from_args(args)
    ev = evaluate(hand, pinches=pinches, progress=tqdm_progress(not args.quiet),
                  resolution=args.res, step_deg=step, eps=tol.eps,
                  lateral_eps=tol.distance, tip_eps=tol.distance)
    print(ev.to_json(indent=2) if args.json == "-" else evaluation_table(ev))
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)  # as --out makes its folder
        json_path.write_text(ev.to_json(indent=2), encoding="utf-8")
        print(f"wrote {json_path}", file=sys.stderr)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        (out / "results.json").write_text(ev.to_json(indent=2), encoding="utf-8")
        save_results(ev, out / "results.npz")
        print(f"wrote {out / 'results.json'} and {out / 'results.npz'}", file=sys.stderr)
    return 0

"""``handpinch evaluate``: detect pinch configurations, print a table, write JSON and masks."""

from __future__ import annotations

import argparse
import sys

from ..errors import OptionError
from ..files import write_atomic
from ..results import PINCHES
from ..results_io import save_results
from .common import (
    check_output_file,
    check_output_folder,
    evaluate_options,
    jobs_from,
    load_from_args,
    tqdm_progress,
)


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

    options = evaluate_options(args)
    pinches = pinch_list(args.pinch)
    json_path = check_output_file("--json", args.json, stdout=True)
    out = check_output_folder("--out", args.out)
    hand = load_from_args(args)
    ev = evaluate(hand, pinches=pinches, progress=tqdm_progress(not args.quiet), jobs=jobs_from(args), **options)
    print(ev.to_json(indent=2) if args.json == "-" else evaluation_table(ev))
    if json_path is not None:
        json_path.parent.mkdir(parents=True, exist_ok=True)  # as --out makes its folder
        write_atomic(json_path, ev.to_json(indent=2))
        print(f"wrote {json_path}", file=sys.stderr)
    if out is not None:
        out.mkdir(parents=True, exist_ok=True)
        write_atomic(out / "results.json", ev.to_json(indent=2))
        save_results(ev, out / "results.npz")
        print(f"wrote {out / 'results.json'} and {out / 'results.npz'}", file=sys.stderr)
    return 0

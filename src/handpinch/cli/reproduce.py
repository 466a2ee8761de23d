"""``handpinch reproduce``: the paper's tables and figures again, ours beside theirs."""

from __future__ import annotations

import argparse
import sys
import time
from pathlib import Path

from .._optional import require
from .common import check_output_folder, jobs_from, tqdm_progress


def run(args: argparse.Namespace) -> int:
    """Compute, print the side-by-side tables, write the report folder."""
    out = check_output_folder("--out", args.out) or Path("report")
    require("matplotlib", "report")  # the figures come last: fail before a minute of work
    from ..report.reproduce import reproduce, summary_lines
    from ..report.writer import write_report

    def log(msg: str) -> None:
        if not args.quiet:
            print(msg, file=sys.stderr, flush=True)

    t = time.perf_counter()
    rep = reproduce(quick=args.quick, progress=tqdm_progress(not args.quiet), log=log, full=args.full, jobs=jobs_from(args))
    for table in [*rep.tables.values(), *(rep.converged.tables.values() if rep.converged else ())]:
        print(table.to_text())
        print()
    for line in summary_lines(rep):
        print(line)
    paths = write_report(rep, out)
    print(f"report written to {out / 'report.html'} ({len(paths)} files, {time.perf_counter() - t:.0f} s)")
    return 0

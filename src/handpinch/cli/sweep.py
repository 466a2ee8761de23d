"""``handpinch sweep SWEEP.yaml``: screen many candidate designs, resumably, on Dask.

Writes ``DIR/candidates/KEY.json`` as candidates finish, then ``DIR/results.parquet`` and
``DIR/report.html``. Ctrl-C stops the sweep, keeps every finished candidate and says how to
resume; running the same command again computes only what is missing.
"""

from __future__ import annotations

import argparse
import shlex
import sys
from pathlib import Path

from .._optional import MissingDependency, require
from ..errors import OptionError
from .common import check_output_folder


def add_parser(sub) -> None:
    """The ``sweep`` subcommand's arguments (registered by ``cli.parser``)."""
    p = sub.add_parser("sweep", help="screen many candidate designs on Dask (resumable)")
    p.add_argument("sweep", metavar="SWEEP.yaml", help="the sweep file (docs/sweeps.md)")
    p.add_argument("--out", metavar="DIR", help="output folder (default: the sweep file's name, here)")
    p.add_argument("--scheduler", metavar="ADDRESS",
                   help="an existing Dask scheduler (tcp://HOST:8786) instead of the embedded cluster")
    p.add_argument("--workers", type=int, metavar="N",
                   help="worker processes of the embedded cluster (default: one per core)")
    p.add_argument("--quiet", action="store_true", help="no progress bar")


def _check(args: argparse.Namespace) -> tuple[Path, int | None]:
    out = check_output_folder("--out", args.out) or Path(Path(args.sweep).stem)
    if args.workers is not None:
        if args.scheduler:
            raise OptionError("--workers", "sets the size of the embedded cluster; with --scheduler "
                              "the cluster's own workers run the sweep")
        if args.workers < 1:
            raise OptionError("--workers", f"must be at least 1, got {args.workers}")
    return out, args.workers


class _Progress:
    """A tqdm bar over completed candidates (with an ETA), or nothing."""

    def __init__(self, enabled: bool):
        self.enabled, self.bar = enabled, None

    def start(self, total: int, todo: int) -> None:
        if not self.enabled:
            return
        print(f"{total} candidates, {total - todo} already done, {todo} to compute", file=sys.stderr)
        try:
            from tqdm import tqdm
        except ImportError:
            return
        if not todo:
            return
        tty = sys.stderr.isatty()
        self.bar = tqdm(total=todo, desc="sweep", unit="candidate", file=sys.stderr, dynamic_ncols=True,
                        mininterval=0.5 if tty else 30.0)

    def record(self, record: dict) -> None:
        if self.bar is not None:
            self.bar.update(1)
            if record.get("status") != "ok":
                self.bar.write(f"candidate {record['key']} failed: {record.get('error')}", file=sys.stderr)

    def close(self) -> None:
        if self.bar is not None:
            self.bar.close()


def run(args: argparse.Namespace) -> int:
    """Run the sweep, write the table and the report, print a summary."""
    from ..sweep import plan, read_sweep, run_sweep, write_table

    spec = read_sweep(args.sweep)
    out, workers = _check(args)
    for module in ("distributed", "pandas", "pyarrow"):
        require(module, "sweep")  # fail before any work, not after it
    progress = _Progress(not args.quiet)
    try:
        outcome = run_sweep(spec, out, scheduler=args.scheduler, workers=workers,
                            on_start=progress.start, on_record=progress.record)
    finally:
        progress.close()
    planned = plan(spec)
    table = write_table(spec, planned, out)
    done = sum((out / "candidates" / f"{p.key}.json").is_file() for p in planned)
    if outcome.interrupted:
        again = " ".join(shlex.quote(a) for a in ["handpinch", "sweep", args.sweep, "--out", str(out)]
                         + (["--scheduler", args.scheduler] if args.scheduler else []))
        print(f"handpinch: interrupted: {done} of {outcome.total} candidates are kept in {out}; "
              f"to resume, run: {again}", file=sys.stderr)
        return 130
    print(f"{outcome.total} candidates: {outcome.reused} reused, {outcome.computed} computed "
          f"({outcome.failed} failed), {outcome.lost} lost, {outcome.seconds:.1f} s")
    if outcome.lost:
        print(f"handpinch: warning: {outcome.lost} candidates were lost ({outcome.first_lost_error}); "
              "run the same command again to retry them", file=sys.stderr)
    try:
        from ..sweep.report import write_report

        report = write_report(spec, planned, out)
        print(f"wrote {table} and {report}")
    except MissingDependency as exc:
        print(f"wrote {table}; report skipped: {exc}", file=sys.stderr)
    return 0

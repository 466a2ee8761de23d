"""Wall time of a sweep on the embedded Dask cluster, with W workers against one worker.

Runs ``examples/sweep_link_ratios.yaml`` (100 candidates of Case 4 at Res 1, alignment and tip
pinch) into a fresh temporary folder per run, so nothing is reused, and prints::

    sweep: N candidates, W workers: T s, S x one worker

for each worker count after the first (the first, normally 1, is the baseline), plus the median
and summed time per candidate, the peak RSS of the largest worker (from each candidate's record)
and of this process, and the machine's load average before and after each run (other work on a
shared machine slows the workers down). ``--n`` runs the
first N candidates only (a quick look; the speed-up of a short sweep understates the engine's,
as the cluster's start-up is a larger share of it).

Run: ``python benchmarks/bench_sweep.py [--workers 1,2] [--n 100] [--sweep FILE]``
"""

from __future__ import annotations

import argparse
import os
import resource
import sys
import tempfile
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
sys.path.insert(0, str(HERE.parent / "src"))

from handpinch.sweep import read_sweep, run_sweep  # noqa: E402
from handpinch.sweep.table import frame  # noqa: E402


def _subset(spec, n: int | None):
    """The sweep restricted to its first ``n`` grid points (by trimming the last parameters' values)."""
    if n is None:
        return spec
    from handpinch.sweep import design

    original = design.points

    def first(s):
        return original(s)[:n]

    design.points = first  # the engine reads candidates through design.points
    return spec


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--sweep", default=str(HERE.parent / "examples" / "sweep_link_ratios.yaml"))
    ap.add_argument("--workers", default="1,2", help="comma-separated worker counts (first = baseline)")
    ap.add_argument("--n", type=int, default=None, help="only the first N candidates")
    opts = ap.parse_args()
    spec = _subset(read_sweep(opts.sweep), opts.n)
    counts = [int(w) for w in opts.workers.split(",")]
    base = None
    for w in counts:
        with tempfile.TemporaryDirectory(prefix="bench-sweep-") as tmp:
            load = os.getloadavg()  # other work on the machine shows in the times: say how much
            t = time.perf_counter()
            outcome = run_sweep(spec, tmp, workers=w)
            seconds = time.perf_counter() - t
            from handpinch.sweep import plan

            df = frame(spec, plan(spec), Path(tmp))
        if outcome.failed or outcome.lost:
            print(f"warning: {outcome.failed} failed, {outcome.lost} lost", file=sys.stderr)
        base = seconds if base is None else base
        print(f"sweep: {outcome.total} candidates, {w} workers: {seconds:.1f} s, "
              f"{base / seconds:.2f} x one worker" + ("" if counts[0] == 1 else f" (baseline {counts[0]})"))
        print(f"  per candidate: median {df['seconds'].median():.2f} s (tip {df['seconds.tip'].median():.2f} s), "
              f"sum {df['seconds'].sum():.0f} s, CPU {df['seconds.cpu'].sum():.0f} s; peak worker RSS {df['peak_rss_mb'].max():.0f} MB; "
              f"load average before {load[0]:.1f}, after {os.getloadavg()[0]:.1f}", flush=True)
    print(f"driver peak RSS {resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024:.0f} MB")
    return 0


if __name__ == "__main__":
    sys.exit(main())

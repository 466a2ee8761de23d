"""How Case 4 alignment scales with the grid, and what a second core buys.

Each run is ``handpinch evaluate case4 --res R --pinch alignment --measure paper --quiet
--jobs J --out DIR`` in a fresh process (so nothing is cached and memory is the run's own), and
prints::

    scale: alignment case4 resR: N_thumb x N_finger, T s, peak M MB

``T`` is the command's wall time (start-up and writing included; evaluate's own total is shown
beside it), ``peak`` the largest sum over the command's processes of their proportional set
sizes (PSS: a page shared by the forked workers counts once overall), sampled every 0.2 s; the
largest single process's peak RSS is shown too. Then the fitted exponent ``b`` of
``T ~ pairs^b`` over the resolutions run, ``pairs`` being N_thumb x N_finger x 4 fingers.

``--jobs-compare`` runs Res 3 with ``--jobs 1`` and ``--jobs 2`` and prints the ratio, after
checking that the two results files hold the same masks; ``--repeat N`` does so N times (the
machine's load moves wall times) and prints every ratio and their median.

``--check-slices S`` then counts the last resolution again with the in-memory detector
(``detect_alignment``) on slices of the thumb's grid that fit in memory, one finger at a time,
and says whether the counts equal the streamed run's.

Run: ``python benchmarks/bench_scale.py [--res5] [--jobs N] [--jobs-compare [--repeat N]] [--res res1,res2] [--check-slices S]``
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import threading
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
SRC = HERE.parent / "src"
sys.path.insert(0, str(SRC))


def _tree(pid: int) -> list[int]:
    """``pid`` and its descendants."""
    out, todo = [], [pid]
    while todo:
        p = todo.pop()
        out.append(p)
        try:
            with open(f"/proc/{p}/task/{p}/children", encoding="ascii") as fh:
                todo += [int(c) for c in fh.read().split()]
        except OSError:
            pass
    return out


def _memory(pid: int) -> tuple[int, int]:
    """(sum of PSS, largest RSS) over the process tree of ``pid``, in bytes."""
    pss, rss = 0, 0
    for p in _tree(pid):
        try:
            with open(f"/proc/{p}/smaps_rollup", encoding="ascii") as fh:
                for line in fh:
                    if line.startswith("Pss:"):
                        pss += int(line.split()[1]) * 1024
                    elif line.startswith("Rss:"):
                        rss = max(rss, int(line.split()[1]) * 1024)
        except OSError:
            pass
    return pss, rss


def run(res: str, jobs: int, out: Path) -> dict:
    """One fresh ``handpinch evaluate``; its wall time, memory peaks and evaluate's timings."""
    cmd = [sys.executable, "-m", "handpinch.cli", "evaluate", "case4", "--res", res, "--pinch", "alignment",
           "--measure", "paper", "--quiet", "--jobs", str(jobs), "--out", str(out)]
    env = {**os.environ, "PYTHONPATH": str(SRC)}
    t0 = time.perf_counter()
    proc = subprocess.Popen(cmd, env=env, stdout=subprocess.DEVNULL, stderr=subprocess.PIPE)
    peaks = [0, 0]

    def sample() -> None:
        while proc.poll() is None:
            pss, rss = _memory(proc.pid)
            peaks[0], peaks[1] = max(peaks[0], pss), max(peaks[1], rss)
            time.sleep(0.2)

    watcher = threading.Thread(target=sample, daemon=True)
    watcher.start()
    _, err = proc.communicate()
    wall = time.perf_counter() - t0
    watcher.join()
    if proc.returncode != 0:
        raise SystemExit(f"{' '.join(cmd)} failed ({proc.returncode}):\n{err.decode()}")
    data = json.loads((out / "results.json").read_text(encoding="utf-8"))
    digits = data["hand"]["digits"]
    counts = {d: r["detected"] for d, r in data["results"]["alignment"].items()}
    return {"wall": wall, "pss": peaks[0], "rss": peaks[1], "evaluate": data["timing_s"]["total"],
            "thumb": digits["thumb"]["samples"], "finger": digits["index"]["samples"], "counts": counts}


def sliced_counts(res: str, slices: int) -> dict[str, int]:
    """The same counts from the in-memory detector (``detect_alignment``) on slices that fit:
    one finger at a time, the thumb's grid cut along its first joints into ``slices`` pieces,
    each sampled whole (``sample_digit``); the thumb's masks are joined, the finger's OR-ed."""
    import handpinch
    from handpinch.detect.alignment import detect_alignment
    from handpinch.grid import JointGrid
    from handpinch.kinematics import sample_digit

    hand = handpinch.load_hand("case4")
    grid = JointGrid.for_digit(hand.digit("thumb"), res)
    t = hand.digit("thumb")
    step = -(-grid.shape[0] // slices)  # samples of the first joint per slice
    inner = grid.size // grid.shape[0]
    thumb_any = np.zeros(grid.size, dtype=bool)
    counts: dict[str, int] = {}
    for f in hand.fingers:
        fg = JointGrid.for_digit(hand.digit(f), res)
        fs = sample_digit(hand, f, fg, frames=[hand.digit(f).distal, hand.digit(f).tip])
        fmask = np.zeros(fg.size, dtype=bool)
        for i in range(0, grid.shape[0], step):
            sub = JointGrid(grid.joints, (grid.values[0][i:i + step], *grid.values[1:]))
            ts = sample_digit(hand, t, sub, frames=[t.distal, t.tip])
            r = detect_alignment(ts.distal, ts.tip, {f: (fs.distal, fs.tip)})
            thumb_any[i * inner:i * inner + sub.size] |= r.reference_masks[f]
            fmask |= r.partner_masks[f]
            del ts, r
        counts[f] = int(fmask.sum())
        print(f"slices: {f} done ({-(-grid.shape[0] // step)} thumb slices)", flush=True)
    return {"thumb": int(thumb_any.sum()), **counts}


def _masks(path: Path) -> dict[str, np.ndarray]:
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files if k.endswith("/mask") or "/partner/" in k}


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--res", default="res1,res2,res3,res4", help="comma-separated resolutions")
    ap.add_argument("--res5", action="store_true", help="Res 5 too (518 M thumb configurations)")
    ap.add_argument("--jobs", type=int, default=0, help="processes per run (default 0: every core)")
    ap.add_argument("--jobs-compare", action="store_true", help="only Res 3, --jobs 1 against --jobs 2")
    ap.add_argument("--repeat", type=int, default=1, metavar="N", help="with --jobs-compare: N pairs of runs")
    ap.add_argument("--check-slices", type=int, default=0, metavar="S",
                    help="after the last resolution, recount it with the in-memory detector on S thumb slices")
    args = ap.parse_args()
    print(f"load average before: {os.getloadavg()[0]:.2f}")
    with tempfile.TemporaryDirectory() as tmp:
        if args.jobs_compare:
            ratios, same = [], True
            for k in range(args.repeat):
                one = run("res3", 1, Path(tmp, f"j1_{k}"))
                two = run("res3", 2, Path(tmp, f"j2_{k}"))
                a, b = _masks(Path(tmp, f"j1_{k}", "results.npz")), _masks(Path(tmp, f"j2_{k}", "results.npz"))
                same = same and a.keys() == b.keys() and all(np.array_equal(a[x], b[x]) for x in a)
                for j, m in ((1, one), (2, two)):
                    print(f"jobs: alignment case4 res3 --jobs {j}: {m['wall']:.1f} s (evaluate {m['evaluate']:.1f} s), "
                          f"peak {m['pss'] / 2**20:.0f} MB")
                ratios.append(one["wall"] / two["wall"])
                print(f"jobs: --jobs 2 is {ratios[-1]:.2f} x --jobs 1 "
                      f"(evaluate alone {one['evaluate'] / two['evaluate']:.2f} x); masks {'identical' if same else 'DIFFER'}; "
                      f"load average {os.getloadavg()[0]:.2f}", flush=True)
            if len(ratios) > 1:
                print(f"jobs: ratios {', '.join(f'{r:.2f}' for r in ratios)}; median {float(np.median(ratios)):.2f}")
            print(f"load average after: {os.getloadavg()[0]:.2f}")
            raise SystemExit(0 if same else 1)
        resolutions = [r for r in args.res.split(",") if r] + (["res5"] if args.res5 else [])
        points = []
        for res in resolutions:
            m = run(res, args.jobs, Path(tmp, res))
            pairs = m["thumb"] * m["finger"] * 4
            points.append((pairs, m["wall"]))
            print(f"scale: alignment case4 {res}: {m['thumb']:,} x {m['finger']:,}, {m['wall']:.1f} s, "
                  f"peak {m['pss'] / 2**20:.0f} MB (largest process {m['rss'] / 2**20:.0f} MB; "
                  f"evaluate {m['evaluate']:.1f} s)", flush=True)
            print(f"counts: {res}: " + ", ".join(f"{d} {n:,}" for d, n in m["counts"].items()), flush=True)
        if args.check_slices and resolutions:
            t0 = time.perf_counter()
            sliced = sliced_counts(resolutions[-1], args.check_slices)
            same = sliced == m["counts"]
            print(f"slices: {resolutions[-1]} in-memory on slices ({time.perf_counter() - t0:.0f} s): "
                  + ", ".join(f"{d} {n:,}" for d, n in sliced.items())
                  + f"; {'equal to' if same else 'DIFFERENT FROM'} the streamed counts", flush=True)
        if len(points) >= 2:
            x = np.log([p for p, _ in points])
            y = np.log([t for _, t in points])
            slope = float(np.polyfit(x, y, 1)[0])
            last = float((y[-1] - y[-2]) / (x[-1] - x[-2]))
            print(f"scale: time ~ pairs^{slope:.2f} over {', '.join(resolutions)} "
                  f"(last step {resolutions[-2]} -> {resolutions[-1]}: ^{last:.2f}; "
                  f"{math.exp(x[-1] - x[0]):.3g} x the pairs)")
    print(f"load average after: {os.getloadavg()[0]:.2f}")


if __name__ == "__main__":
    main()

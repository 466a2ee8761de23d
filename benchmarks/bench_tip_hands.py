"""Time ``handpinch evaluate HAND --res res1 --samples grid --pinch tip`` before and after a change.

The converged measure, each digit's Res 1 grid as its sample set, on the paper's hands and the
shared real hands; it compares what each run proved.

Run: ``python benchmarks/bench_tip_hands.py --before DIR [--jobs 1] [HAND ...]`` where DIR is the
``src`` folder of an earlier checkout (``git archive REV | tar -x -C /tmp/before``, then
``--before /tmp/before/src``; a checkout from before ``--samples grid`` existed has the grid as
its default sample set, so give it ``--before-default``). Each run is a fresh process; one line
per hand::

    tip HAND: CPU before B s, after A s (B/A x), wall before b s, after a s

then, per digit, the largest change of the proven and the possible fraction over the spans, in
percentage points. CPU time (user + system, of the child process) is the steadier figure on a
shared machine. Hands default to case1, case4 and the Shadow, Allegro and LEAP hands under
``../shared/hands`` (skipped when absent).
"""

from __future__ import annotations

import argparse
import os
import resource
import subprocess
import sys
import tempfile
import time
from pathlib import Path

import numpy as np

ROOT = Path(__file__).resolve().parent.parent
SHARED = ROOT.parent / "shared" / "hands"
HANDS = ("case1", "case4", "shadow_hand_dexurdf/shadow_hand_right.urdf",
         "allegro_hand_menagerie/right_hand.xml", "leap_hand_dexurdf/leap_hand_right.urdf")


def _run(src: Path, hand: str, jobs: int, out: Path, grid: bool = True) -> tuple[float, float]:
    """CPU and wall seconds of one evaluation in a fresh process, results written to ``out``
    (``grid``: ask for the grid sample set, which the code's default is otherwise)."""
    env = dict(os.environ, PYTHONPATH=str(src))
    before = resource.getrusage(resource.RUSAGE_CHILDREN)
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "handpinch.cli", "evaluate", hand, "--res", "res1",
                    "--pinch", "tip", "--jobs", str(jobs), "--quiet", "--out", str(out),
                    *(["--samples", "grid"] if grid else [])],
                   env=env, cwd=src.parent, check=True, stdout=subprocess.DEVNULL)
    wall = time.perf_counter() - t0
    after = resource.getrusage(resource.RUSAGE_CHILDREN)
    return (after.ru_utime - before.ru_utime) + (after.ru_stime - before.ru_stime), wall


def _moves(before: Path, after: Path) -> list[str]:
    """Per digit: the largest fall of the proven and rise of the possible fraction, in points."""
    a, b = np.load(before / "results.npz"), np.load(after / "results.npz")
    digits = sorted({k.split("/")[1] for k in a.files if k.endswith("/by_span")})
    lines = []
    for d in digits:
        fall = 100 * (a[f"tip/{d}/by_span"].mean(axis=1) - b[f"tip/{d}/by_span"].mean(axis=1)).max()
        rise = 100 * (b[f"tip/{d}/possible_by_span"].mean(axis=1)
                      - a[f"tip/{d}/possible_by_span"].mean(axis=1)).max()
        pa, pb = a[f"tip/{d}/possible_by_span"], b[f"tip/{d}/possible_by_span"]
        drop = 100 * (pa.mean(axis=1) - pb.mean(axis=1))
        same = np.array_equal(pa, pb)
        lines.append(f"  {d}: proven falls at most {max(fall, 0.0):.3f} pt, possible rises at most "
                     f"{max(rise, 0.0):.3f} pt{' (possible identical)' if same else ''}; possible "
                     f"falls per span (pt) {' '.join(f'{x:.1f}' for x in drop)}")
    return lines


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--before", type=Path, required=True, help="src folder of the earlier code")
    parser.add_argument("--jobs", type=int, default=1)
    parser.add_argument("--before-default", action="store_true",
                        help="the earlier code samples each digit's grid by default (no --samples grid)")
    parser.add_argument("hands", nargs="*", default=list(HANDS))
    args = parser.parse_args()
    with tempfile.TemporaryDirectory() as tmp:
        for hand in args.hands:
            path = hand if hand.startswith("case") else str(SHARED / hand)
            if not hand.startswith("case") and not Path(path).exists():
                print(f"tip {hand}: skipped (not found)")
                continue
            runs = {}
            for label, src in (("before", args.before.resolve()), ("after", ROOT / "src")):
                out = Path(tmp) / f"{label}-{Path(hand).stem}"
                grid = not (label == "before" and args.before_default)
                runs[label] = (*_run(src, path, args.jobs, out, grid), out)
            (cb, wb, ob), (ca, wa, oa) = runs["before"], runs["after"]
            print(f"tip {Path(hand).stem}: CPU before {cb:.1f} s, after {ca:.1f} s ({cb / ca:.2f} x), "
                  f"wall before {wb:.1f} s, after {wa:.1f} s (--jobs {args.jobs})")
            print("\n".join(_moves(ob, oa)))


if __name__ == "__main__":
    main()

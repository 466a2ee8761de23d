"""How far each sample set of the converged measure is from a larger one, and what each costs.

Usage::

    python benchmarks/bench_sample_sets.py [--res res1] [--reference 16384] [HAND ...]
    python benchmarks/bench_sample_sets.py --grids res1,res2,res3 [--case case1]

For each hand it runs ``handpinch evaluate HAND --res R`` (every pinch, the converged measure) in
fresh processes, three ways: each digit's own grid as its sample set (``--samples grid``), the
default sample set (``paper.CONVERGED_DEFAULT_SAMPLES`` Sobol samples per digit) and
``--reference`` samples. The partners' seed grid is Res R in all three. It prints one line per
ratio (pinch, digit), then per hand::

    samples HAND: grid off by G pt (T s), default N off by D pt, stderr <= E pt (T s), reference (T s)

where "off by" is the largest difference from the reference estimate over the hand's ratios, and
the default's largest difference in units of the combined standard errors. The grid's ratios carry
no error bar; an endpoint-inclusive grid weighs the joint limits more than their share of the box
(``docs/measures.md``, *Sample sets and error bars*). Hands default to the paper's Case 1 and 4 and
the robot hands under ``../shared/hands`` (skipped when absent).

``--grids`` shows that bias shrinking as the grid sample set is refined while the partner's seed
grid stays Res 1: converged alignment of the thumb against the index and of the index against
the thumb, one line per sample set::

    grids CASE SET: thumb T %, index I %  (N_thumb / N_index samples, S s)
"""

from __future__ import annotations

import argparse
import json
import math
import os
import subprocess
import sys
import tempfile
import time
from pathlib import Path

ROOT = Path(__file__).resolve().parent.parent
SRC = ROOT / "src"
SHARED = ROOT.parent / "shared" / "hands"
HANDS = ("case1", "case4", "shadow_hand_dexurdf/shadow_hand_right.urdf", "allegro_hand_menagerie/right_hand.xml",
         "inspire_hand_dexurdf/inspire_hand_right.urdf", "ability_hand_psyonic/URDF/ability_hand_right_large.urdf",
         "ability_hand_psyonic/mjcf/scene.xml", "aero_hand_open_menagerie/right_hand.xml",
         "leap_hand_dexurdf/leap_hand_right.urdf")


def _run(hand: str, res: str, samples: list[str], out: Path) -> tuple[dict, float]:
    """The results of one ``handpinch evaluate`` in a fresh process, and its wall seconds."""
    env = dict(os.environ, PYTHONPATH=str(SRC))
    t0 = time.perf_counter()
    subprocess.run([sys.executable, "-m", "handpinch.cli", "evaluate", hand, "--res", res, *samples,
                    "--quiet", "--out", str(out)], env=env, check=True, stdout=subprocess.DEVNULL)
    return json.loads((out / "results.json").read_text())["results"], time.perf_counter() - t0


def _points(x: float | None) -> float:
    return 0.0 if x is None or not math.isfinite(x) else 100.0 * x


def _grids(case: str, resolutions: list[str], sobol: tuple[int, ...]) -> None:
    """Alignment, thumb against the index and back, on Sobol and grid sample sets, seeds Res 1."""
    from handpinch import load_hand, paper
    from handpinch.grid import JointGrid
    from handpinch.measure.alignment import search_alignment
    from handpinch.measure.chain import chain_model
    from handpinch.measure.samples import grid_samples, sobol_samples
    from handpinch.results import replicate_stderr

    hand = load_hand(case)
    models = {d: chain_model(hand, d) for d in ("thumb", "index")}
    seeds = {d: grid_samples(JointGrid.for_digit(hand.digit(d), "res1")).angles for d in models}
    sets = [(f"Sobol {n}", {d: sobol_samples(m.lower, m.upper, n, seed=1) for d, m in models.items()})
            for n in sobol]
    sets += [(f"own grid {r}", {d: grid_samples(JointGrid.for_digit(hand.digit(d), r)) for d in models})
             for r in resolutions]
    for label, samples in sets:
        t0, found = time.perf_counter(), {}
        for a, b in (("thumb", "index"), ("index", "thumb")):
            s = samples[a]
            proven = search_alignment(s.angles, models[a], models[b], seeds[b],
                                      angle_tol=paper.CONVERGED_ANGLE_TOL).proven
            err = "" if s.replicate is None else f" ± {100 * replicate_stderr(proven, s.replicate):.2f}"
            found[a] = (f"{100 * proven.mean():.2f}{err} %", s.size)
        print(f"grids {case} {label}: thumb {found['thumb'][0]}, index {found['index'][0]}  "
              f"({found['thumb'][1]:,} / {found['index'][1]:,} samples, {time.perf_counter() - t0:.1f} s)",
              flush=True)


def main() -> None:
    sys.path.insert(0, str(SRC))
    from handpinch import paper

    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--res", default="res1", help="the partners' seed grid, and the grid sample set")
    parser.add_argument("--reference", type=int, default=paper.CONVERGED_SAMPLES,
                        help=f"Sobol samples of the reference estimate (default {paper.CONVERGED_SAMPLES})")
    parser.add_argument("--grids", help="comma-separated grid sample sets for the alignment table (res1,res2,...)")
    parser.add_argument("--case", default="case1", help="the paper hand of --grids (default case1)")
    parser.add_argument("hands", nargs="*", default=list(HANDS))
    args = parser.parse_args()
    default = paper.CONVERGED_DEFAULT_SAMPLES
    if args.grids:
        _grids(args.case, args.grids.split(","), (default, args.reference))
        return
    with tempfile.TemporaryDirectory() as tmp:
        for hand in args.hands:
            path = hand if hand.startswith("case") or Path(hand).exists() else str(SHARED / hand)
            if not (hand.startswith("case") or Path(path).exists()):
                print(f"samples {hand}: skipped (not found)")
                continue
            name = hand if hand.startswith("case") else f"{Path(hand).parts[0]}/{Path(hand).stem}"
            runs = {label: _run(path, args.res, flags, Path(tmp) / f"{name}-{label}")
                    for label, flags in (("grid", ["--samples", "grid"]), ("default", []),
                                         ("reference", ["--samples", str(args.reference)]))}
            (grid, tg), (dflt, td), (ref, tr) = runs["grid"], runs["default"], runs["reference"]
            off_grid = off_default = worst_z = worst_se = 0.0
            for pinch, digits in ref.items():
                for digit, r in digits.items():
                    g, d = grid[pinch][digit], dflt[pinch][digit]
                    dg = abs(_points(g["ratio"]) - _points(r["ratio"]))
                    dd = abs(_points(d["ratio"]) - _points(r["ratio"]))
                    se = math.hypot(_points(d["stderr"]), _points(r["stderr"]))
                    off_grid, off_default = max(off_grid, dg), max(off_default, dd)
                    worst_z = max(worst_z, dd / se if se > 0 else 0.0)
                    worst_se = max(worst_se, _points(d["stderr"]))
                    print(f"  {pinch:9s} {digit:7s} grid {_points(g['ratio']):6.2f}  {default} "
                          f"{_points(d['ratio']):6.2f} ± {_points(d['stderr']):.2f}  {args.reference} "
                          f"{_points(r['ratio']):6.2f} ± {_points(r['stderr']):.2f}")
            print(f"samples {name}: grid {args.res} off by {off_grid:.2f} pt ({tg:.1f} s), default {default} off "
                  f"by {off_default:.2f} pt (at most {worst_z:.1f} combined stderr), stderr <= {worst_se:.2f} pt "
                  f"({td:.1f} s), reference {args.reference} ({tr:.1f} s)", flush=True)


if __name__ == "__main__":
    main()

"""Time the converged lateral-pinch search, and the convergence of its ratios over seed grids.

Run: ``python benchmarks/bench_measure_lateral.py [--samples 4000] [--case 4] [--digit thumb|index]
[--convergence]``.

Timing: ``--samples`` Sobol thumb samples against the index's Res 1 grid, then as many index
samples against the thumb's Res 1 grid (spans 0 .. 1.0 HL, step 0.1), each in a fresh process;
"peak" is that process's peak resident set size (``getrusage``), interpreter and hand included.
Wall time on a shared machine varies with its load, so the process's CPU time is printed too.

``--convergence`` prints the thumb's lower and upper ratios at 0.2 and 0.5 HL (any phalanx
and per phalanx) against the index's Res 1 and Res 2 grids (Case 4) and Res 1 and Res 3
(Case 1): a converged measure moves little as the seed grid is refined.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import multiprocessing as mp
import resource
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
if str(HERE.parent / "src") not in sys.path:
    sys.path.insert(0, str(HERE.parent / "src"))

from handpinch.grid import JointGrid  # noqa: E402
from handpinch.load import load_hand  # noqa: E402
from handpinch.measure.chain import chain_model  # noqa: E402
from handpinch.measure.lateral import search_lateral  # noqa: E402
from handpinch.measure.samples import grid_samples, sobol_samples  # noqa: E402

SPANS_HL = np.round(np.arange(0.0, 1.0 + 1e-9, 0.1), 10)


def _run(case: int, sample_digit: str, samples: int, res: str, spans_hl: np.ndarray):
    hand = load_hand(f"case{case}")
    partner_digit = "index" if sample_digit == "thumb" else "thumb"
    sample, partner = chain_model(hand, sample_digit), chain_model(hand, partner_digit)
    q = sobol_samples(sample.lower, sample.upper, samples, seed=0).angles
    seeds = grid_samples(JointGrid.for_digit(hand.digit(partner_digit), res)).angles
    wall, cpu = time.perf_counter(), time.process_time()
    out = search_lateral(q, sample, partner, seeds, hand.span_m(spans_hl),
                         sample_is_thumb=sample_digit == "thumb")
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    peak = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0
    return wall, cpu, peak, seeds.shape[0], out.proven, out.possible


def _fresh(*args):
    with cf.ProcessPoolExecutor(1, mp_context=mp.get_context("spawn")) as pool:
        return pool.submit(_run, *args).result()


def timing(case: int, samples: int, digits: tuple[str, ...] = ("thumb", "index")) -> None:
    for digit in digits:
        partner = "index" if digit == "thumb" else "thumb"
        wall, cpu, peak, nodes, proven, possible = _fresh(case, digit, samples, "res1", SPANS_HL)
        print(f"measure: converged lateral case{case}: {wall:.1f} s, {samples} samples, peak {peak:.0f} MB"
              f"  ({digit} samples vs {partner} Res 1, {nodes} nodes; CPU {cpu:.1f} s; "
              f"ratio any span {proven.any(axis=(0, 1)).mean():.3f}, upper {possible.any(axis=(0, 1)).mean():.3f})")


def convergence(samples: int) -> None:
    spans = np.array([0.2, 0.5])
    for case, grids in ((4, ("res1", "res2")), (1, ("res1", "res3"))):
        rows = {}
        for res in grids:
            wall, _, _, nodes, proven, possible = _fresh(case, "thumb", samples, res, spans)
            rows[res] = (proven, possible)
            print(f"case{case} index {res} ({nodes} nodes): {wall:.1f} s")
        for si, d in enumerate(spans):
            for label, sel in [("any", slice(None))] + [(f"k{k}", slice(k, k + 1)) for k in range(proven.shape[1])]:
                cells = []
                for res in grids:
                    lo = rows[res][0][si, sel].any(axis=0).mean() * 100
                    hi = rows[res][1][si, sel].any(axis=0).mean() * 100
                    cells.append(f"{res} {lo:5.1f} [{hi:5.1f}]")
                a, b = (rows[r][0][si, sel].any(axis=0).mean() * 100 for r in grids)
                print(f"  case{case} span {d:.1f} HL {label:>3}: " + "  ".join(cells) + f"  diff {b - a:+.1f}")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--samples", type=int, default=4000)
    ap.add_argument("--case", type=int, default=4)
    ap.add_argument("--convergence", action="store_true")
    ap.add_argument("--digit", choices=("thumb", "index"), help="time one sample digit only")
    args = ap.parse_args()
    if args.convergence:
        convergence(args.samples)
    else:
        timing(args.case, args.samples, (args.digit,) if args.digit else ("thumb", "index"))


if __name__ == "__main__":
    main()

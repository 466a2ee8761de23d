"""Time the converged tip-pinch search, and measure its convergence in the partner's grid.

Run: ``python benchmarks/bench_measure_tip.py [--case case4] [--samples 4000] [--res res1]``
times, on one hand, thumb samples against each finger's grid and each finger's samples against
the thumb's grid, spans 0, 0.1, ..., 1.2 HL, and prints one line per direction::

    measure: converged tip caseC: T s, N samples, peak M MB (...)

Each direction runs in a fresh process. T is wall time (CPU time in the brackets: on a shared
machine it is the steadier figure); "peak" is that process's peak resident set size
(``getrusage``), so it includes the interpreter (~60 MB with numpy) and the loaded hand.

``--convergence`` instead prints, for the thumb of case1 (finger grids Res 1 and Res 3) and
case4 (Res 1 and Res 2), the proven fraction at spans 0, 0.5 and 1.0 HL per finger and with any
finger, and the largest difference between the two grids in points; it takes minutes.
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
from handpinch.measure.samples import grid_samples, sobol_samples  # noqa: E402
from handpinch.measure.tip import search_tip  # noqa: E402
from handpinch.paper import FINGERS  # noqa: E402


def _search(hand, sample_digit, partner_digit, n, res, spans_hl):
    a, b = chain_model(hand, sample_digit), chain_model(hand, partner_digit)
    samples = sobol_samples(a.lower, a.upper, n, seed=0)
    seeds = grid_samples(JointGrid.for_digit(hand.digit(partner_digit), res)).angles
    return search_tip(samples.angles, a, b, seeds, np.asarray(spans_hl) * hand.hand_length,
                      sample_is_thumb=sample_digit == "thumb", contact_tol=1e-9 * hand.hand_length)


def _timed(case: str, n: int, res: str, pairs: list[tuple[str, str]]) -> tuple[float, float, float, float]:
    """In a fresh process: wall and CPU seconds of the searches, peak RSS (MB), mean proven."""
    hand = load_hand(case)
    spans = np.round(np.arange(13) * 0.1, 10)
    t0, c0 = time.perf_counter(), time.process_time()
    proven = [_search(hand, a, b, n, res, spans).proven.mean() for a, b in pairs]
    dt, cpu = time.perf_counter() - t0, time.process_time() - c0
    return dt, cpu, resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, float(np.mean(proven))


def bench(case: str, n: int, res: str) -> None:
    context = mp.get_context("spawn")
    for label, pairs in (("thumb samples, finger grids", [("thumb", f) for f in FINGERS]),
                         ("finger samples, thumb grid", [(f, "thumb") for f in FINGERS])):
        with cf.ProcessPoolExecutor(max_workers=1, mp_context=context) as pool:
            dt, cpu, peak, proven = pool.submit(_timed, case, n, res, pairs).result()
        print(f"measure: converged tip {case}: {dt:.1f} s, {n} samples, peak {peak:.0f} MB "
              f"({label} at {res}, {len(pairs)} searches, CPU {cpu:.1f} s, "
              f"mean proven {100 * proven:.1f}%)")


def convergence(n: int) -> None:
    spans = np.array([0.0, 0.5, 1.0])
    print(f"thumb, {n} samples: proven fraction (%) at spans 0 / 0.5 / 1.0 HL")
    for case, coarse, fine in (("case1", "res1", "res3"), ("case4", "res1", "res2")):
        hand = load_hand(case)
        worst = 0.0
        for res in (coarse, fine):
            t0 = time.perf_counter()
            masks = {f: _search(hand, "thumb", f, n, res, spans).proven for f in FINGERS}
            masks["any"] = np.logical_or.reduce(list(masks.values()))
            dt = time.perf_counter() - t0
            row = "  ".join(f"{f} " + "/".join(f"{100 * x:.2f}" for x in m.mean(axis=1))
                            for f, m in masks.items())
            print(f"{case} {res} ({dt:.0f} s): {row}")
            if res == coarse:
                first = {f: m.mean(axis=1) for f, m in masks.items()}
            else:
                worst = max(float(np.max(np.abs(m.mean(axis=1) - first[f]))) for f, m in masks.items())
        print(f"{case}: largest difference {coarse} vs {fine}: {100 * worst:.2f} points")


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--case", default="case4")
    parser.add_argument("--samples", type=int, default=4000)
    parser.add_argument("--res", default="res1")
    parser.add_argument("--convergence", action="store_true")
    args = parser.parse_args()
    if args.convergence:
        convergence(args.samples)
    else:
        bench(args.case, args.samples, args.res)


if __name__ == "__main__":
    main()

"""The converged alignment search on real hands, without and with the cell exclusion.

Run: ``python benchmarks/bench_alignment_converged_hands.py HAND [HAND ...] [--pinch alignment|no_thumb]
[--stride 1]``. HAND is a model file or ``caseN``. Every pair the pinch searches (the reference
digit's Res 1 samples against each partner's box, seeded by its Res 1 grid, and back), run in a
fresh process once with the cell exclusion off (the whole-cell Lipschitz bound alone) and once
with it, CPU seconds of the searches alone, side by side as a ratio, and per digit the proven and
possible counts of both (a digit's count over its partners, as the pinch reports it). Samples are
answered independently, so ``--stride`` (every n-th sample) gives the same per-sample answers as
the full run, in less time.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import multiprocessing as mp
import sys
import time
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
if str(HERE.parent / "src") not in sys.path:
    sys.path.insert(0, str(HERE.parent / "src"))

from handpinch import paper  # noqa: E402
from handpinch.load import load_hand  # noqa: E402
from handpinch.measure import _align_cells  # noqa: E402
from handpinch.measure.alignment import search_alignment  # noqa: E402
from handpinch.measure.runners import Workspace  # noqa: E402
from handpinch.settings import Settings  # noqa: E402


def _run(hand_ref: str, pinch: str, stride: int, cells: bool):
    """Every pair of the pinch: per digit (proven, possible) masks, and the searches' CPU seconds."""
    if not cells:
        _align_cells._BALL = 0  # no sample tested: the whole-cell bound alone
    hand = load_hand(hand_ref)
    settings = Settings().with_options(resolution="res1", measure="converged", samples=None)
    ws = Workspace(hand, settings)
    m, opts = settings.measure, settings.for_pinch(pinch)
    reference = "thumb" if pinch == "alignment" else paper.NO_THUMB_REFERENCE
    partners = [f for f in hand.fingers if f != reference]
    rows = slice(0, None, stride)
    cpu = 0.0
    found = {}
    for a, b in [(reference, f) for f in partners] + [(f, reference) for f in partners]:
        lo, hi = ws.pinned(a, b)
        q = ws.sample_set(a).angles[rows]
        args = (q, ws.model(a), ws.model(b), ws.seeds(b))
        points = ws.seed_points(b)
        start = time.process_time()
        out = search_alignment(*args, angle_tol=m.angle_tol, seeds=m.seeds, overlap=opts.overlap,
                               partner_lower=None if lo is None else lo[rows],
                               partner_upper=None if hi is None else hi[rows], seed_points=points)
        cpu += time.process_time() - start
        found[a, b] = (out.proven, out.possible)
    digits = {reference: tuple(np.logical_or.reduce([found[reference, f][i] for f in partners]) for i in (0, 1))}
    digits.update({f: found[f, reference] for f in partners})
    return cpu, digits


def _fresh(*args):
    with cf.ProcessPoolExecutor(1, mp_context=mp.get_context("spawn")) as pool:
        return pool.submit(_run, *args).result()


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("hands", nargs="+")
    parser.add_argument("--pinch", choices=("alignment", "no_thumb"), default="alignment")
    parser.add_argument("--stride", type=int, default=1)
    args = parser.parse_args()
    for ref in args.hands:
        name = Path(ref).stem if "/" in ref else ref
        cpu0, before = _fresh(ref, args.pinch, args.stride, False)
        cpu1, after = _fresh(ref, args.pinch, args.stride, True)
        print(f"{name} {args.pinch} (every {args.stride}. sample): CPU {cpu0:.2f} s -> {cpu1:.2f} s, "
              f"{cpu0 / max(cpu1, 1e-9):.2f} x")
        for digit, (proven, possible) in before.items():
            p1, q1 = after[digit]
            n = proven.size
            print(f"  {digit:>7}: proven {proven.sum():6d} -> {p1.sum():6d}  possible {possible.sum():6d} -> "
                  f"{q1.sum():6d} of {n} ({100 * possible.mean():.2f} % -> {100 * q1.mean():.2f} %)"
                  f"{'' if np.array_equal(proven, p1) else '  (proven differ)'}")


if __name__ == "__main__":
    main()

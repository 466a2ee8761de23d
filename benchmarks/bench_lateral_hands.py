"""Time lateral pinch at Res 1 on the shared real hands and on the paper's Case 4.

Run: ``python benchmarks/bench_lateral_hands.py [--hands leap,shadow,case4]``.

Each hand runs in a fresh spawned process: its thumb (distal joint, tip) and index phalanx
points are sampled over the Res 1 grid (``handpinch.kinematics.sample_digit``), then
``detect_lateral`` runs with the spans and tolerance of ``handpinch evaluate`` (the paper's, in
hand lengths, converted by ``hand.span_m``). The time printed first is the detection's CPU time,
which a machine shared with other jobs does not inflate as it does the wall clock (printed
below it); "peak" is the process's peak resident set size (``ru_maxrss``), interpreter and
inputs included. Shared hands (``../shared/hands`` beside the repository, or ``$HANDPINCH_SHARED``)
are skipped when absent.

``was`` is the time of the detector that screened every candidate pair in double precision
with slabs by x alone, on this 2-core machine: for LEAP the wall time of a full ``handpinch
evaluate`` on a quiet machine (an upper bound on its CPU time; every 8th thumb configuration,
timed in CPU seconds under load and scaled by 8, gave 1,694 s), for Shadow and Case 4 the CPU
seconds of ``detect_lateral`` in a fresh process.
"""

from __future__ import annotations

import argparse
import concurrent.futures as cf
import multiprocessing as mp
import os
import resource
import time
from pathlib import Path

HERE = Path(__file__).resolve().parent
SHARED = Path(os.environ.get("HANDPINCH_SHARED", HERE.parent.parent / "shared" / "hands"))
HANDS = {
    "leap": "leap_hand_dexurdf/leap_hand_right.urdf",
    "shadow": "shadow_hand_dexurdf/shadow_hand_right.urdf",
    "case4": None,
}
#: Seconds of the earlier detector, see the module docstring.
WAS_CPU = {"leap": 1045.0, "shadow": 5.4, "case4": 19.2}


def run(name: str, source: str) -> dict:
    """Child process: sample the hand at Res 1 and time ``detect_lateral`` on it."""
    import numpy as np

    from handpinch import paper
    from handpinch.detect.lateral import detect_lateral
    from handpinch.grid import JointGrid
    from handpinch.kinematics import sample_digit
    from handpinch.load import load_hand

    hand = load_hand(source)
    thumb_d, index_d = hand.digit("thumb"), hand.digit("index")
    thumb = sample_digit(hand, "thumb", JointGrid.for_digit(thumb_d, "res1"),
                         frames=[thumb_d.distal, thumb_d.tip])
    index = sample_digit(hand, "index", JointGrid.for_digit(index_d, "res1"),
                         frames=list(index_d.points))
    points = index.phalanx_points()
    spans = hand.span_m(np.asarray(paper.LATERAL.spans_hl, dtype=float))
    wall, cpu = time.perf_counter(), time.process_time()
    result = detect_lateral(thumb.distal, thumb.tip, points, spans=spans,
                            eps=hand.span_m(paper.LATERAL.eps_hl))
    return {"wall": time.perf_counter() - wall, "cpu": time.process_time() - cpu,
            "peak": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0,
            "sizes": (thumb.size, index.size),
            "thumb": float(result.thumb_detected.mean() * 100),
            "index": float(result.index_detected.mean() * 100)}


def _child(fn, *args):
    """``fn(*args)`` in a fresh spawned process, so its peak RSS is that of this work alone."""
    with cf.ProcessPoolExecutor(max_workers=1, mp_context=mp.get_context("spawn")) as pool:
        return pool.submit(fn, *args).result()


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--hands", default=",".join(HANDS), help="comma-separated: " + ", ".join(HANDS))
    opts = parser.parse_args(argv)
    for name in opts.hands.split(","):
        if name not in HANDS:
            parser.error(f"--hands: unknown hand {name!r}; choose from {', '.join(HANDS)}")
        rel = HANDS[name]
        source = name if rel is None else str(SHARED / rel)
        if rel is not None and not Path(source).is_file():
            print(f"lateral: {name} res1: skipped, {source} not found", flush=True)
            continue
        out = _child(run, name, source)
        was = WAS_CPU[name]
        print(f"lateral: {name} res1: {out['cpu']:.1f} s (was {was:.0f} s, "
              f"{was / max(out['cpu'], 1e-9):.1f} x), peak {out['peak']:.0f} MB", flush=True)
        print(f"  {out['sizes'][0]:,} thumb x {out['sizes'][1]:,} index configurations; wall "
              f"{out['wall']:.1f} s; detected thumb {out['thumb']:.2f} %, index "
              f"{out['index']:.2f} %", flush=True)
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

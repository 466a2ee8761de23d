"""Time the distal-phalanx alignment detector on the paper's four hands, check its counts against
Tables 12 and 13 (Res 3), and check it against the brute-force loops (Res 1).

Usage: ``python benchmarks/bench_alignment.py [--quick] [--res 1,3] [--cases 1,2,3,4] [--eps 1e-5] [--no-twin]``
(``--quick``: Res 1 only, a few seconds).

Times are wall clock (CPU time of the process beside them). "peak" is the peak of numpy's
allocations during the detection, traced with tracemalloc (the inputs, allocated before, are not
counted); the process's maximum RSS is printed at the end. Inputs come from the product's
kinematics (``handpinch.load_hand("caseN")`` and ``handpinch.kinematics.sample_digit``).
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
import tracemalloc
from collections.abc import Callable
from pathlib import Path
from typing import TypeVar

import numpy as np

HERE = Path(__file__).resolve().parent
for extra in (HERE, HERE.parent / "src", HERE.parent / "tests"):
    if str(extra) not in sys.path:
        sys.path.insert(0, str(extra))

from handpinch.detect.alignment import AlignmentResult, detect_alignment  # noqa: E402
from handpinch.grid import JointGrid  # noqa: E402
from handpinch.kinematics import sample_digit  # noqa: E402
from handpinch.load import load_hand  # noqa: E402
from handpinch.paper import FINGERS, published  # noqa: E402

T = TypeVar("T")
Points = tuple[np.ndarray, np.ndarray]


def digit_points(case: int, res: int, thumb: bool = True) -> tuple[Points | None, dict[str, Points]]:
    """Thumb and finger (distal, tip) positions of a paper case, from the product's kinematics.

    ``thumb=False`` skips the thumb (no-thumb pinch never reads it), so peaks measure that pinch.
    """
    hand = load_hand(f"case{case}")
    out: dict[str, Points | None] = {"thumb": None}
    for name in (("thumb",) if thumb else ()) + FINGERS:
        d = hand.digit(name)
        # Only the two frames alignment reads: the Res 3 Case 4 thumb is 16.2 M configurations.
        s = sample_digit(hand, name, JointGrid.for_digit(d, f"res{res}"), frames=[d.distal, d.tip])
        out[name] = (s.distal, s.tip)
    return out["thumb"], {f: out[f] for f in FINGERS}


def job(label: str, thumb: Points, fingers: dict[str, Points]) -> tuple[Points, dict[str, Points], str]:
    """Reference digit, partners and reference name of ``alignment`` or ``no_thumb``."""
    if label == "alignment":
        return thumb, fingers, "thumb"
    return fingers["index"], {f: fingers[f] for f in FINGERS[1:]}, "index"


def measure(fn: Callable[[], T], trace: bool = True) -> tuple[T, float, float, int]:
    """Run ``fn``; return its result, wall seconds, CPU seconds and traced peak bytes.

    Without ``trace`` the peak is 0 and numpy's allocations are not traced, which costs nothing.
    """
    if trace:
        tracemalloc.start()
        tracemalloc.reset_peak()
    base = tracemalloc.get_traced_memory()[0] if trace else 0
    wall, cpu = time.perf_counter(), time.process_time()
    out = fn()
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    peak = tracemalloc.get_traced_memory()[1] - base if trace else 0
    if trace:
        tracemalloc.stop()
    return out, wall, cpu, peak


def measure_one(label: str, thumb: Points, fingers: dict[str, Points], eps: float, twin: bool,
                trace: bool = True) -> dict:
    """One detection (and, with ``twin``, the brute-force loops beside it) in this process.

    Returns
    -------
    dict
        ``time``, ``cpu`` (s), ``traced`` (bytes, 0 without ``trace``), ``rss`` (the process's
        peak RSS in MiB right after the detection, before any twin), ``counts``; with ``twin``
        also ``twin_time`` (s) and ``same`` (masks equal).
    """
    ref, partners, reference = job(label, thumb, fingers)
    fast, wall, cpu, peak = measure(
        lambda: detect_alignment(*ref, partners, eps=eps, reference=reference), trace
    )
    out = {"time": wall, "cpu": cpu, "traced": peak, "counts": fast.counts(),
           "rss": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024}
    if twin:
        from reference.alignment import detect_alignment_reference

        t = time.perf_counter()
        slow = detect_alignment_reference(*ref, partners, eps=eps, reference=reference)
        out["twin_time"] = time.perf_counter() - t
        out["same"] = same(fast, slow)
    return out


def run_one(label: str, case: int, res: int, eps: float = 1e-5, twin: bool = False) -> dict:
    """Child process: sample a paper case, then ``measure_one`` without tracing."""
    thumb, fingers = digit_points(case, res, thumb=(label == "alignment"))
    return measure_one(label, thumb, fingers, eps, twin, trace=False)


def same(a: AlignmentResult, b: AlignmentResult) -> bool:
    """Whether two results have the same masks, bit for bit."""
    return all(
        np.array_equal(a.reference_masks[k], b.reference_masks[k]) and np.array_equal(a.partner_masks[k], b.partner_masks[k])
        for k in b.reference_masks
    )


def compare(ours: dict[str, int], paper: dict[str, int] | None) -> str:
    """Our counts, with the paper's beside each that differs."""
    if paper is None:
        return "  ".join(f"{k} {v:,}" for k, v in ours.items())
    cells = [f"{k} {v:,}{'' if v == paper[k] else f' (paper {paper[k]:,})'}" for k, v in ours.items()]
    hits = sum(ours[k] == paper[k] for k in ours)
    return "  ".join(cells) + f"  [{hits}/{len(ours)} cells equal the paper]"


def run(case: int, res: int, eps: float, twin: bool) -> bool:
    t_fk = time.perf_counter()
    thumb, fingers = digit_points(case, res)
    t_fk = time.perf_counter() - t_fk
    print(f"sample: case{case} res{res}: thumb {thumb[0].shape[0]:,}, fingers {fingers['index'][0].shape[0]:,} "
          f"configurations each, {t_fk:.1f} s", flush=True)
    tables = published()
    ok = True
    table_of = {"alignment": "table12_alignment_detected_res3_eps1e-5",
                "no_thumb": "table13_no_thumb_detected_res3_eps1e-5"}
    for label, table in table_of.items():
        m = measure_one(label, thumb, fingers, eps, twin)
        line = (f"detect: {label} case{case} res{res}: {m['time']:.2f} s, peak {m['traced'] / 2**20:.0f} MB "
                f"(cpu {m['cpu']:.1f} s)")
        if twin:
            ok &= m["same"]
            line += (f", {m['twin_time'] / m['time']:.0f} x faster than brute force ({m['twin_time']:.1f} s), "
                     f"masks {'equal' if m['same'] else 'DIFFER'}")
        print(line, flush=True)
        paper = tables[table][str(case)] if res == 3 and eps == 1e-5 else None
        if paper is not None:
            ok &= m["counts"] == paper
        print(f"  counts: {compare(m['counts'], paper)}", flush=True)
    return ok


def main(argv: list[str] | None = None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--quick", action="store_true", help="Res 1 only")
    p.add_argument("--res", default="1,3", help="comma-separated resolutions (default 1,3)")
    p.add_argument("--cases", default="1,2,3,4", help="comma-separated paper cases (default all)")
    p.add_argument("--eps", type=float, default=1e-5, help="parallel tolerance (default 1e-5, the paper's)")
    p.add_argument("--no-twin", action="store_true", help="skip the brute-force comparison at Res 1")
    args = p.parse_args(argv)
    resolutions = [1] if args.quick else [int(r) for r in args.res.split(",")]
    ok = True
    for res in resolutions:
        for case in (int(c) for c in args.cases.split(",")):
            ok &= run(case, res, args.eps, twin=res == 1 and not args.no_twin)
    rss = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024
    print(f"process max RSS {rss:.0f} MB; {'all checks passed' if ok else 'SOME CHECKS FAILED'}")
    return 0 if ok else 1


if __name__ == "__main__":
    sys.exit(main())

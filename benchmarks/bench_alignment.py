"""Time the distal-phalanx alignment detector on the paper's four hands, check its counts against
Tables 12 and 13 (Res 3), and check it against the brute-force loops (Res 1).

Usage: ``python benchmarks/bench_alignment.py [--quick] [--res 1,3] [--cases 1,2,3,4] [--no-twin]``

Times are wall clock (CPU time of the process beside them). "peak" is the peak of numpy's
allocations during the detection, traced with tracemalloc (the inputs, allocated before, are not
counted); the process's maximum RSS is printed at the end.
"""

from __future__ import annotations

import argparse
import resource
import sys
import time
import tracemalloc
from pathlib import Path

import numpy as np

HERE = Path(__file__).resolve().parent
sys.path[:0] = [str(HERE), str(HERE.parent / "src"), str(HERE.parent / "tests")]

from handpinch.detect.alignment import AlignmentResult, detect_alignment  # noqa: E402
from handpinch.paper import published  # noqa: E402

FINGERS = ("index", "middle", "ring", "little")


def digit_points(case: int, res: int) -> tuple[tuple[np.ndarray, np.ndarray], dict, str]:
    """Thumb and finger (distal, tip) positions, from handpinch.kinematics or, failing that, DH."""
    try:
        import handpinch
        from handpinch.kinematics import sample_digit

        hand = handpinch.load_hand(f"case{case}")
        s = {d: sample_digit(hand, d, resolution=f"res{res}") for d in ("thumb", *FINGERS)}
        return (s["thumb"].distal, s["thumb"].tip), {f: (s[f].distal, s[f].tip) for f in FINGERS}, "pinocchio"
    except ImportError:
        from _paper_fk import case_points

        thumb, fingers = case_points(case, res)
        return thumb, fingers, "numpy DH"


def measure(fn):
    """Run ``fn``; return its result, wall seconds, CPU seconds and traced peak bytes."""
    tracemalloc.start()
    tracemalloc.reset_peak()
    base = tracemalloc.get_traced_memory()[0]
    wall, cpu = time.perf_counter(), time.process_time()
    out = fn()
    wall, cpu = time.perf_counter() - wall, time.process_time() - cpu
    peak = tracemalloc.get_traced_memory()[1] - base
    tracemalloc.stop()
    return out, wall, cpu, peak


def same(a: AlignmentResult, b: AlignmentResult) -> bool:
    return all(
        np.array_equal(a.reference_masks[k], b.reference_masks[k]) and np.array_equal(a.partner_masks[k], b.partner_masks[k])
        for k in b.reference_masks
    )


def compare(ours: dict[str, int], paper: dict[str, int] | None) -> str:
    if paper is None:
        return "  ".join(f"{k} {v:,}" for k, v in ours.items())
    cells = [f"{k} {v:,}{'' if v == paper[k] else f' (paper {paper[k]:,})'}" for k, v in ours.items()]
    hits = sum(ours[k] == paper[k] for k in ours)
    return "  ".join(cells) + f"  [{hits}/{len(ours)} cells equal the paper]"


def run(case: int, res: int, eps: float, twin: bool) -> bool:
    (thumb, fingers, source), t_fk = (lambda t: (digit_points(case, res), time.perf_counter() - t))(time.perf_counter())
    print(f"sample: case{case} res{res}: thumb {thumb[0].shape[0]:,}, fingers {fingers['index'][0].shape[0]:,} "
          f"configurations each, {t_fk:.1f} s ({source})", flush=True)
    tables = published()
    ok = True
    rest = {f: fingers[f] for f in FINGERS[1:]}
    jobs = {
        "alignment": (thumb, fingers, "thumb", "table12_alignment_detected_res3_eps1e-5"),
        "no_thumb": (fingers["index"], rest, "index", "table13_no_thumb_detected_res3_eps1e-5"),
    }
    for label, (ref, partners, reference, table) in jobs.items():
        res_fast, wall, cpu, peak = measure(
            lambda ref=ref, partners=partners, reference=reference: detect_alignment(*ref, partners, eps=eps, reference=reference)
        )
        line = f"detect: {label} case{case} res{res}: {wall:.2f} s, peak {peak / 2**20:.0f} MB (cpu {cpu:.1f} s)"
        if twin:
            from reference.alignment import detect_alignment_reference

            t = time.perf_counter()
            res_slow = detect_alignment_reference(*ref, partners, eps=eps, reference=reference)
            t = time.perf_counter() - t
            equal = same(res_fast, res_slow)
            ok &= equal
            line += f", {t / wall:.0f} x faster than brute force ({t:.1f} s), masks {'equal' if equal else 'DIFFER'}"
        print(line, flush=True)
        paper = tables[table][str(case)] if res == 3 and eps == 1e-5 else None
        counts = res_fast.counts()
        if paper is not None:
            ok &= counts == paper
        print(f"  counts: {compare(counts, paper)}", flush=True)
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

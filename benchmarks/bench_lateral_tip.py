"""Time the lateral- and tip-pinch detectors on the paper's hands and set our tables beside its.

Run: ``python benchmarks/bench_lateral_tip.py [--method lateral|tip|all] [--cases 1,2,3,4] [--no-twin]
[--full-twin] [--no-tables] [--block N]``; ``--method tip --cases 1`` takes a few seconds.

``--block N`` times the detector as a streaming caller runs it: the partners indexed
(``TipIndex``, ``LateralIndex``) without being told the thumb's extent, the thumb tested N
configurations at a time (``handpinch.detect.blocks.run_whole``). The time printed is the wall
clock; "cpu" beside it is the process's CPU time, which other jobs on the machine inflate less.

Inputs come from the product's kinematics (``handpinch.load_hand("caseN")`` and
``handpinch.kinematics.sample_digit``, Res 1); tip pinch samples the fingers over
``handpinch.paper.TIP_FINGER_RANGE`` and divides by the full finger grid sizes, the paper's
inferred setting.

Every measurement runs in a fresh process; "peak" is that process's peak resident set size
(``getrusage(RUSAGE_SELF).ru_maxrss``), so it includes the interpreter (~60 MB with numpy) and
the inputs. The plain loops (``tests/reference``) run on every thumb configuration for tip pinch
and for lateral Case 1; for lateral Cases 2-4 they would take minutes to an hour, so they run on
every k-th thumb configuration, their time is scaled by k, and the masks are compared on that
subset (``--full-twin`` runs them on everything).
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
for extra in (HERE, HERE.parent / "src", HERE.parent / "tests"):
    if str(extra) not in sys.path:
        sys.path.insert(0, str(extra))

from handpinch.grid import JointGrid  # noqa: E402
from handpinch.kinematics import DigitSamples, sample_digit  # noqa: E402
from handpinch.load import load_hand  # noqa: E402
from handpinch.paper import FINGERS, TIP_FINGER_RANGE  # noqa: E402

LATERAL_STRIDE = {1: 1, 2: 4, 3: 16, 4: 80}

Points = tuple[np.ndarray, np.ndarray]


def _peak_mb() -> float:
    return resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024.0


def _sample(case: int, digit: str, frames: str, res: int = 1,
            ranges: dict[str, tuple[float, float]] | None = None) -> DigitSamples:
    """One digit of a paper case over its grid: ``frames`` is "ends" (distal, tip) or "points"."""
    hand = load_hand(f"case{case}")
    d = hand.digit(digit)
    grid = JointGrid.for_digit(d, f"res{res}", ranges=ranges)
    names = [d.distal, d.tip] if frames == "ends" else list(d.points)
    return sample_digit(hand, digit, grid, frames=names)


def tip_inputs(case: int, res: int = 1, restrict_mcp: bool = True) -> tuple[Points, dict[str, Points]]:
    """``(thumb (distal, tip), {finger: (distal, tip)})`` for tip pinch in a paper case.

    With ``restrict_mcp`` the finger MCP flexion runs over ``handpinch.paper.TIP_FINGER_RANGE``
    (the inferred tip-pinch setting); the paper's denominators stay the full finger grid sizes
    either way (``full_grid_sizes``).
    """
    thumb = _sample(case, "thumb", "ends", res)
    fingers = {}
    for name in FINGERS:
        ranges = ({f"{name}_{joint}": rng for joint, rng in TIP_FINGER_RANGE.items()}
                  if restrict_mcp else None)
        s = _sample(case, name, "ends", res, ranges)
        fingers[name] = (s.distal, s.tip)
    return (thumb.distal, thumb.tip), fingers


def lateral_inputs(case: int, res: int = 1) -> tuple[Points, np.ndarray]:
    """``(thumb (distal, tip), index phalanx points (M, P, 3))`` for lateral pinch."""
    thumb = _sample(case, "thumb", "ends", res)
    return (thumb.distal, thumb.tip), _sample(case, "index", "points", res).phalanx_points()


def full_grid_sizes(case: int, res: int = 1) -> dict[str, int]:
    """Per finger, the size of its unrestricted grid: the paper's tip-pinch denominators."""
    hand = load_hand(f"case{case}")
    return {name: JointGrid.for_digit(hand.digit(name), f"res{res}").size for name in FINGERS}


def _inputs(method: str, case: int, stride: int = 1):
    if method == "tip":
        (distal, tip), fingers = tip_inputs(case)
        return (distal[::stride], tip[::stride], fingers)
    (distal, tip), index = lateral_inputs(case)
    return (distal[::stride], tip[::stride], index)


def _blocks(method: str, args: tuple, block: int):
    """The detector's index over the partners, run over the thumb ``block`` configurations at a time."""
    from handpinch.detect.blocks import run_whole
    from handpinch.detect.lateral import LateralIndex
    from handpinch.detect.tip import TipIndex

    distal, tip, partners = args
    index = TipIndex(partners) if method == "tip" else LateralIndex(partners)
    return run_whole(index, distal, tip, block=block)


def run_fast(method: str, case: int, tables: bool = True, block: int | None = None) -> dict:
    """Child process: the fast detector on the full grid (with ``block``, its index in blocks).

    Returns the detection's wall and CPU time and the process's peak RSS, taken right after it;
    with ``tables`` also the masks (and, for tip pinch, the unrestricted-range percentages) that
    ``_table`` prints.
    """
    from handpinch.detect.lateral import detect_lateral
    from handpinch.detect.tip import detect_tip

    args = _inputs(method, case)
    start, cpu = time.perf_counter(), time.process_time()
    if block is not None:
        result = _blocks(method, args, block)
    else:
        result = detect_tip(*args) if method == "tip" else detect_lateral(*args)
    elapsed = time.perf_counter() - start
    out = {"time": elapsed, "cpu": time.process_time() - cpu, "peak": _peak_mb()}
    if not tables:
        return out
    if method == "tip":
        out["full_grid"] = full_grid_sizes(case)
        out["thumb"] = {k: v for k, v in result.thumb.items()}
        out["finger"] = {k: v for k, v in result.finger.items()}
        (distal, tip), fingers = tip_inputs(case, restrict_mcp=False)
        full = detect_tip(distal, tip, fingers)
        out["unrestricted"] = {k: v.mean() * 100 for k, v in full.finger_detected.items()}
        out["unrestricted_thumb"] = full.thumb_detected.mean() * 100
    else:
        out["thumb"], out["index"] = result.thumb, result.index
    return out


def run_twin(method: str, case: int, stride: int) -> dict:
    """Child process: the plain loops (and the fast detector) on every ``stride``-th thumb."""
    from handpinch.detect.lateral import detect_lateral
    from handpinch.detect.tip import detect_tip
    from reference.lateral import detect_lateral_reference
    from reference.tip import detect_tip_reference

    args = _inputs(method, case, stride)
    start = time.perf_counter()
    twin = detect_tip_reference(*args) if method == "tip" else detect_lateral_reference(*args)
    elapsed = time.perf_counter() - start
    fast = detect_tip(*args) if method == "tip" else detect_lateral(*args)
    if method == "tip":
        same = all(
            np.array_equal(fast.thumb[k], twin.thumb[k])
            and np.array_equal(fast.finger[k], twin.finger[k])
            for k in twin.thumb
        )
    else:
        same = np.array_equal(fast.thumb, twin.thumb) and np.array_equal(fast.index, twin.index)
    return {"time": elapsed, "peak": _peak_mb(), "same": bool(same)}


def _child(fn, *args):
    """``fn(*args)`` in a fresh spawned process, so its peak RSS is that of this work alone."""
    ctx = mp.get_context("spawn")
    with cf.ProcessPoolExecutor(max_workers=1, mp_context=ctx) as pool:
        return pool.submit(fn, *args).result()


def _table(method: str, case: int, fast: dict, published: dict) -> list[str]:
    if method == "tip":
        paper = published["table15_tip_percent_res1_eps1e-5"][str(case)]
        thumb = np.logical_or.reduce([m.any(axis=0) for m in fast["thumb"].values()])
        ours = {"thumb": thumb.mean() * 100}
        for name, m in fast["finger"].items():
            ours[name] = m.any(axis=0).sum() / fast["full_grid"][name] * 100
        cells = [f"{k} {ours[k]:.2f} ({paper[k]:.2f})" for k in ours]
        extra = (f"    full MCP range, own grid as denominator: thumb "
                 f"{fast['unrestricted_thumb']:.2f}, "
                 + ", ".join(f"{k} {v:.2f}" for k, v in fast["unrestricted"].items()))
        return [f"  Table 15 case {case}, ours (paper): " + ", ".join(cells), extra]
    paper = published["table14_lateral_percent_res1_eps1e-5"][str(case)]
    thumb, index = fast["thumb"], fast["index"]
    lines = [
        f"  Table 14 case {case}, ours (paper): thumb {thumb.any(axis=(0, 1)).mean() * 100:.2f} "
        f"({paper['thumb']:.2f}), index {index.any(axis=(0, 1)).mean() * 100:.2f} "
        f"({paper['index']:.2f})",
        "    index, other readings: per segment "
        + ", ".join(f"{index[:, k].any(axis=0).mean() * 100:.2f}" for k in range(index.shape[1]))
        + f"; (config, segment) pairs {index.any(axis=0).mean() * 100:.2f}"
        + f"; mean over spans {index.any(axis=1).mean() * 100:.2f}"
        + f"; (span, segment, config) {index.mean() * 100:.2f}",
        "    per span (Fig. 11) thumb "
        + " ".join(f"{v:.1f}" for v in thumb.any(axis=1).mean(axis=1) * 100)
        + " | index " + " ".join(f"{v:.1f}" for v in index.any(axis=1).mean(axis=1) * 100),
    ]
    return lines


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--method", choices=["lateral", "tip", "all"], default="all")
    parser.add_argument("--no-twin", action="store_true", help="skip the plain loops")
    parser.add_argument("--full-twin", action="store_true",
                        help="run the plain lateral loops on every thumb configuration (slow)")
    parser.add_argument("--cases", default="1,2,3,4")
    parser.add_argument("--no-tables", action="store_true", help="time only, print no tables")
    parser.add_argument("--block", type=int, default=None,
                        help="run the detector's index over the thumb in blocks of this size")
    opts = parser.parse_args(argv)
    from handpinch.paper import published

    tables = published()
    methods = ["tip", "lateral"] if opts.method == "all" else [opts.method]
    cases = [int(c) for c in opts.cases.split(",")]
    ok = True
    for method in methods:
        total = 0.0
        for case in cases:
            fast = _child(run_fast, method, case, not opts.no_tables, opts.block)
            total += fast["time"]
            how = "" if opts.block is None else f" blocks of {opts.block}"
            line = (f"detect: {method}{how} case{case} res1: {fast['time']:.2f} s (cpu {fast['cpu']:.2f} s), "
                    f"peak {fast['peak']:.0f} MB")
            note = ""
            if not opts.no_twin:
                stride = 1 if method == "tip" or opts.full_twin else LATERAL_STRIDE[case]
                twin = _child(run_twin, method, case, stride)
                estimate = twin["time"] * stride
                line += f", {estimate / fast['time']:.1f} x faster than brute force"
                note = (f"  brute force {estimate:.1f} s"
                        + (f" (timed {twin['time']:.1f} s on every {stride}th thumb configuration, "
                           f"scaled by {stride})" if stride > 1 else "")
                        + f"; masks {'identical' if twin['same'] else 'DIFFERENT'}"
                        + (" on that subset" if stride > 1 else ""))
                ok &= twin["same"]
            print(line, flush=True)
            if note:
                print(note)
            for text in [] if opts.no_tables else _table(method, case, fast, tables):
                print(text, flush=True)
        which = "all cases" if sorted(cases) == [1, 2, 3, 4] else "cases " + ",".join(map(str, cases))
        print(f"detect: {method} {which} res1: {total:.2f} s", flush=True)
    return 0 if ok else 1


if __name__ == "__main__":
    raise SystemExit(main())

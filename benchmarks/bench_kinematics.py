"""Batched grid kinematics against per-configuration Pinocchio: time, peak memory and ratio.

Measures the paper's largest grid, the Res 3 5-DoF thumb of Case 4 (16.2 M configurations;
frames: distal joint and tip), with ``handpinch.kinematics.sample_digit``, then times a plain
loop of ``pin.framesForwardKinematics`` over random configurations of the same grid, and checks
that both give the same positions. Each repeat runs in a fresh Python process, so that the
output's memory is really allocated and the peak RSS (``getrusage(RUSAGE_SELF).ru_maxrss`` of
that process, taken right after ``sample_digit``) is that of the measured work alone plus the
interpreter, numpy, Pinocchio and the hand model.

Run: ``python benchmarks/bench_kinematics.py [--repeat 3] [--sample 20000]`` (``--repeat 1 --sample 2000``:
a few seconds, peak RSS under 1 GB).
"""

from __future__ import annotations

import argparse
import json
import os
import resource
import statistics
import subprocess
import sys
import time

import numpy as np


def measure(sample: int, seed: int) -> dict:
    """One run in this process: batched grid, then the Pinocchio loop; figures as a dict."""
    import pinocchio as pin

    from handpinch.grid import JointGrid
    from handpinch.kinematics import sample_digit
    from handpinch.load import load_hand

    hand = load_hand("case4")
    d = hand.digit("thumb")
    grid = JointGrid.for_digit(d, "res3")
    frames = [d.distal, d.tip]

    t0 = time.perf_counter()
    samples = sample_digit(hand, "thumb", grid, frames=frames)
    batch_s = time.perf_counter() - t0
    peak_kib = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss  # KiB on Linux

    # The baseline does the same work per configuration: set q, run Pinocchio, read two frames.
    model, data = hand.model, hand.model.createData()
    idx = np.random.default_rng(seed).integers(0, grid.size, sample)
    angles = grid.angles(idx)
    iq = [model.joints[model.getJointId(j)].idx_q for j in grid.joints]
    fids = [model.getFrameId(f) for f in frames]
    q = hand.q0.copy()
    got = np.empty((sample, len(frames), 3))
    t0 = time.perf_counter()
    for n in range(sample):
        q[iq] = angles[n]
        pin.framesForwardKinematics(model, data, q)
        for k, fid in enumerate(fids):
            got[n, k] = data.oMf[fid].translation
    loop_s = time.perf_counter() - t0

    # The paper hand's frame is the model's world frame, so the positions compare directly.
    assert np.array_equal(hand.world_from_hand, np.eye(4))
    batched = np.stack([samples.positions[f][idx] for f in frames], axis=1)
    return {
        "n": grid.size,
        "batch_s": batch_s,
        "peak_mib": peak_kib / 1024,
        "sample": sample,
        "loop_s": loop_s,
        "max_error": float(np.abs(batched - got).max()),
    }


def main() -> int:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--repeat", type=int, default=3, help="fresh processes (default 3)")
    parser.add_argument("--sample", type=int, default=20_000, help="Pinocchio loop size")
    parser.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    parser.add_argument("--seed", type=int, default=0, help=argparse.SUPPRESS)
    args = parser.parse_args()
    if args.child:
        print(json.dumps(measure(args.sample, args.seed)))
        return 0

    load = os.getloadavg()
    threads = os.environ.get("OPENBLAS_NUM_THREADS", "unset")
    print(
        f"machine: {os.cpu_count()} CPUs, load average {load[0]:.2f} {load[1]:.2f} {load[2]:.2f}, "
        f"OPENBLAS_NUM_THREADS={threads}"
    )
    print("grid: case4 thumb, Res 3, 5 joints, frames distal joint + tip")
    runs = []
    for r in range(args.repeat):
        cmd = [sys.executable, __file__, "--child", "--sample", str(args.sample), "--seed", str(r)]
        done = subprocess.run(cmd, capture_output=True, text=True, check=False)
        if done.returncode != 0:
            print(done.stderr, file=sys.stderr)
            return 1
        run = json.loads(done.stdout.strip().splitlines()[-1])
        run["ratio"] = (run["loop_s"] / run["sample"]) / (run["batch_s"] / run["n"])
        runs.append(run)
        print(
            f"run {r + 1}: batched {run['batch_s']:.3f} s for {run['n']:,} configurations "
            f"({run['batch_s'] / run['n'] * 1e9:.1f} ns each), peak RSS {run['peak_mib']:.0f} MiB; "
            f"Pinocchio loop {run['loop_s'] / run['sample'] * 1e6:.2f} us per configuration "
            f"over {run['sample']:,}; ratio {run['ratio']:.0f} x; "
            f"max |batched - Pinocchio| {run['max_error']:.1e}"
        )
    worst_error = max(run["max_error"] for run in runs)
    print(f"largest difference from Pinocchio over all runs: {worst_error:.1e} (limit 1e-12)")
    times = [run["batch_s"] for run in runs]
    print(
        f"batched time over {len(runs)} fresh processes: min {min(times):.3f} s, "
        f"median {statistics.median(times):.3f} s, max {max(times):.3f} s; the median run is reported"
    )
    median = sorted(runs, key=lambda run: run["batch_s"])[(len(runs) - 1) // 2]
    print(
        f"kinematics: {median['batch_s']:.2f} s for {median['n']} configurations, "
        f"{median['ratio']:.0f} x faster than per-configuration Pinocchio, "
        f"peak {median['peak_mib']:.0f} MB"
    )
    return 0 if worst_error <= 1e-12 else 1


if __name__ == "__main__":
    sys.exit(main())

"""Time every pinch detector on the paper's four hands in one run, each beside its brute-force twin.

Usage: ``python benchmarks/bench_detect.py [--quick]``. Even with ``--quick`` the lateral twins run
(several minutes on two cores); ``bench_lateral_tip.py --method tip --cases 1`` or
``bench_alignment.py --quick`` are the quick checks.

Measurements, on the product's kinematics (``handpinch.load_hand("caseN")`` and
``handpinch.kinematics.sample_digit``):

* ``alignment`` and ``no_thumb``: Res 1, all cases, with the twin (``tests/reference``) on every
  configuration; then Res 3, all cases, without the twin (skipped with ``--quick``);
* ``tip``: Res 1, all cases, the fingers over ``handpinch.paper.TIP_FINGER_RANGE``, with the twin
  on every configuration;
* ``lateral``: Res 1, all cases; the twin runs on every thumb configuration for Case 1 and, as it
  would take minutes to an hour otherwise, on every k-th thumb configuration for Cases 2-4
  (``bench_lateral_tip.LATERAL_STRIDE``): its time is scaled by k and the masks are compared on
  that subset.

Each measurement runs in a fresh process (``multiprocessing`` spawn context). ``T s`` is the
detection's wall time, inputs already sampled. ``peak M MB`` is that process's peak resident set
size (``getrusage(RUSAGE_SELF).ru_maxrss``), read right after the detection and before any twin
runs, so it includes the interpreter, numpy, the hand model and the sampled inputs. "x faster than
brute force" is the twin's time over the detector's.

Output: one line per measurement, ``detect: METHOD caseC resR: T s, peak M MB`` (and
``, R x faster than brute force`` where the twin ran), then one line per method saying whether
its masks equalled the twin's. The exit status is 0 when they all did.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
for extra in (HERE, HERE.parent / "src", HERE.parent / "tests"):
    if str(extra) not in sys.path:
        sys.path.insert(0, str(extra))

import bench_alignment  # noqa: E402
import bench_lateral_tip  # noqa: E402

CASES = (1, 2, 3, 4)
METHODS = ("alignment", "no_thumb", "lateral", "tip")


def _line(method: str, case: int, res: int, seconds: float, peak_mb: float,
          brute_seconds: float | None = None) -> str:
    line = f"detect: {method} case{case} res{res}: {seconds:.3g} s, peak {peak_mb:.0f} MB"
    if brute_seconds is not None:
        line += f", {brute_seconds / seconds:.1f} x faster than brute force"
    return line


def _alignment(method: str, case: int, res: int, twin: bool) -> tuple[str, bool | None]:
    """One alignment or no-thumb measurement in a fresh process: its line and mask equality."""
    m = bench_lateral_tip._child(bench_alignment.run_one, method, case, res, 1e-5, twin)
    line = _line(method, case, res, m["time"], m["rss"], m.get("twin_time"))
    return line, m.get("same")


def _lateral_tip(method: str, case: int) -> tuple[str, bool]:
    """One lateral or tip measurement at Res 1, then its twin, each in a fresh process."""
    fast = bench_lateral_tip._child(bench_lateral_tip.run_fast, method, case, False)
    stride = 1 if method == "tip" else bench_lateral_tip.LATERAL_STRIDE[case]
    twin = bench_lateral_tip._child(bench_lateral_tip.run_twin, method, case, stride)
    return _line(method, case, 1, fast["time"], fast["peak"], twin["time"] * stride), twin["same"]


def _coverage(method: str) -> str:
    """Which configurations the twin ran on, for the summary line."""
    if method != "lateral":
        return "res1, every configuration"
    parts = [f"case{c} every thumb configuration" if k == 1 else f"case{c} every {k}th"
             for c, k in bench_lateral_tip.LATERAL_STRIDE.items()]
    return "res1; " + ", ".join(parts) + " (brute-force time scaled by that stride)"


def main(argv: list[str] | None = None) -> int:
    """Run every measurement, print its line, then the mask comparisons; 0 if all masks equal."""
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--quick", action="store_true", help="skip the Res 3 alignment runs")
    opts = parser.parse_args(argv)
    equal: dict[str, list[bool]] = {m: [] for m in METHODS}
    plan = [(m, c, 1, True) for m in ("alignment", "no_thumb") for c in CASES]
    if not opts.quick:
        plan += [(m, c, 3, False) for m in ("alignment", "no_thumb") for c in CASES]
    for method, case, res, twin in plan:
        line, same = _alignment(method, case, res, twin)
        print(line, flush=True)
        if same is not None:
            equal[method].append(same)
    for method in ("lateral", "tip"):
        for case in CASES:
            line, same = _lateral_tip(method, case)
            print(line, flush=True)
            equal[method].append(same)
    for method, results in equal.items():
        verdict = "equal" if all(results) else "DIFFER"
        print(f"masks: {method} {verdict} to the twin in {sum(results)} of {len(results)} runs "
              f"({_coverage(method)})")
    return 0 if all(all(r) for r in equal.values()) else 1


if __name__ == "__main__":
    sys.exit(main())

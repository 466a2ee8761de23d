"""Time the converged measure and show that it converges where the paper's measure does not.

Usage::

    python benchmarks/bench_measures.py [--cases 1,4] [--pinches alignment] [--samples 20000]
                                        [--convergence-samples 4000] [--no-convergence]

For each case and pinch it runs ``handpinch.evaluate(..., measure="converged")`` in a fresh
process (so the peak RSS is the evaluation's own) and prints

    measure: converged PINCH caseC: T s, N samples, peak M MB

Then, unless ``--no-convergence``, it evaluates both measures with the partners' grid at two
resolutions (Case 1: Res 1 and Res 3; Case 4: Res 1 and Res 2) and prints every digit's ratio
side by side, with the difference between the two grids: the converged ratio moves by its
sampling noise at most, the paper's by several times.
"""

from __future__ import annotations

import argparse
import json
import subprocess
import sys
from pathlib import Path

HERE = Path(__file__).resolve().parent
SRC = HERE.parent / "src"
if str(SRC) not in sys.path:
    sys.path.insert(0, str(SRC))

#: The two partner grids compared per case (the acceptance pairs of the converged measure).
GRIDS = {"case1": ("res1", "res3"), "case2": ("res1", "res2"), "case3": ("res1", "res2"), "case4": ("res1", "res2")}
#: Spans (HL) at which span pinches are compared.
SPANS = (0.0, 0.5, 1.0)

_CHILD = r"""
import json, resource, sys, time
sys.path.insert(0, {src!r})
import handpinch
from handpinch.evaluate import evaluate
from handpinch.results import replicate_stderr
case, pinch, res, measure, samples = {args!r}
hand = handpinch.load_hand(case)
kw = dict(measure=measure, resolution=res)
if measure == "converged":
    kw["samples"] = samples
if pinch == "tip":
    kw["tip_spans"] = {spans!r}
if pinch == "lateral":
    kw["lateral_spans"] = [s for s in {spans!r} if s <= 1.0]
t = time.perf_counter()
ev = evaluate(hand, pinches=[pinch], **kw)
seconds = time.perf_counter() - t
out = {{"seconds": seconds, "peak_mb": resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / 1024, "digits": {{}}}}
p = ev.pinches[pinch]
for name, r in p.digits.items():
    row = {{"ratio": r.ratio, "stderr": r.stderr, "high": r.ratio_high, "n": r.evaluated}}
    if r.by_span is not None:
        row["by_span"] = (r.by_span.sum(axis=1) / r.evaluated).tolist()
        if r.replicate is not None:
            row["by_span_stderr"] = replicate_stderr(r.by_span, r.replicate).tolist()
    out["digits"][name] = row
print(json.dumps(out))
"""


def run(case: str, pinch: str, res: str, measure: str, samples: int) -> dict:
    """One evaluation in a fresh interpreter; its timing, peak RSS and ratios."""
    code = _CHILD.format(src=str(SRC), args=(case, pinch, res, measure, samples), spans=list(SPANS))
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=False)
    if done.returncode != 0:
        raise SystemExit(f"{case} {pinch} {res} {measure} failed:\n{done.stderr[-2000:]}")
    return json.loads(done.stdout.strip().splitlines()[-1])


def _cell(row: dict, span: int | None) -> tuple[float, float]:
    if span is None:
        return 100 * row["ratio"], 100 * (row.get("stderr") or float("nan"))
    errors = row.get("by_span_stderr") or [float("nan")] * len(row["by_span"])
    return 100 * row["by_span"][span], 100 * errors[span]


def convergence(cases: list[str], pinches: list[str], samples: int) -> None:
    """Both measures at two partner grids per case; each digit's ratio and its change."""
    for case in cases:
        a, b = GRIDS[case]
        for pinch in pinches:
            results = {(m, res): run(case, pinch, res, m, samples) for m in ("converged", "paper") for res in (a, b)}
            span_ids: list[int | None] = [None] if pinch in ("alignment", "no_thumb") else list(range(len(SPANS)))
            print(f"\n{case} {pinch}: converged ({samples} Sobol samples per digit) vs paper, partner grid {a} -> {b}")
            print(f"  {'digit':8s} {'span':>5s}  {'converged ' + a:>16s} {'converged ' + b:>16s} {'diff':>6s}"
                  f"   {'paper ' + a:>10s} {'paper ' + b:>10s} {'ratio':>6s}")
            for digit in results[("converged", a)]["digits"]:
                for s in span_ids:
                    if s is not None and pinch == "lateral" and SPANS[s] > 1.0:
                        continue
                    ca, ea = _cell(results[("converged", a)]["digits"][digit], s)
                    cb, eb = _cell(results[("converged", b)]["digits"][digit], s)
                    pa, _ = _cell(results[("paper", a)]["digits"][digit], s)
                    pb, _ = _cell(results[("paper", b)]["digits"][digit], s)
                    span = "" if s is None else f"{SPANS[s]:.1f}"
                    times = pb / pa if pa > 0 else float("inf")
                    print(f"  {digit:8s} {span:>5s}  {ca:9.2f} ± {ea:4.2f} {cb:9.2f} ± {eb:4.2f} {cb - ca:+6.2f}"
                          f"   {pa:10.2f} {pb:10.2f} {times:5.1f}x")


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("--cases", default="1,4")
    ap.add_argument("--pinches", default="alignment")
    ap.add_argument("--samples", type=int, default=20000, help="samples per digit of the timed runs")
    ap.add_argument("--convergence-samples", type=int, default=4000)
    ap.add_argument("--no-convergence", action="store_true")
    args = ap.parse_args()
    cases = [f"case{c.strip()}" for c in args.cases.split(",")]
    pinches = [p.strip() for p in args.pinches.split(",")]
    for case in cases:
        for pinch in pinches:
            r = run(case, pinch, "res1", "converged", args.samples)
            n = max(d["n"] for d in r["digits"].values())
            print(f"measure: converged {pinch} {case}: {r['seconds']:.1f} s, {n} samples, "
                  f"peak {r['peak_mb']:.0f} MB", flush=True)
    if not args.no_convergence:
        convergence(cases, pinches, args.convergence_samples)


if __name__ == "__main__":
    main()

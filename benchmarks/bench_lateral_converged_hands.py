"""Time the converged lateral search on real hands, both directions, on every ``--stride``-th sample.

Run: ``python benchmarks/bench_lateral_converged_hands.py HAND [HAND ...] [--stride 8]
[--save DIR] [--against DIR]``. HAND is a model file or ``caseN``. The thumb's Res 1 samples
against the index's continuous box (its Res 1 grid seeding), then the index's against the thumb's,
each in a fresh process, CPU seconds of the search alone (an earlier run on a denser stride is
compared on this run's samples, its CPU scaled by the sample count). Samples are answered independently, so a
strided subset gives the same per-sample answers as the full run. ``--save`` writes the proven and
possible arrays; ``--against`` reads an earlier ``--save`` and prints CPU before/after as a ratio
and the proven and possible counts per digit and span, before and after.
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

from handpinch.load import load_hand  # noqa: E402
from handpinch.measure.lateral import search_lateral  # noqa: E402
from handpinch.measure.runners import Workspace  # noqa: E402
from handpinch.settings import Settings  # noqa: E402


def _run(hand_ref: str, a: str, b: str, stride: int):
    hand = load_hand(hand_ref)
    settings = Settings().with_options(resolution="res1", measure="converged", samples=None)
    ws = Workspace(hand, settings)
    m, spans = settings.measure, np.asarray(settings.lateral.spans_hl, dtype=float)
    rows = slice(0, None, stride)
    lo, hi = ws.pinned(a, b)
    q = ws.sample_set(a).angles[rows]
    args = (q, ws.model(a), ws.model(b), ws.seeds(b), hand.span_m(spans))
    cpu = time.process_time()
    out = search_lateral(*args, sample_is_thumb=a == "thumb",
                         partner_lower=None if lo is None else lo[rows],
                         partner_upper=None if hi is None else hi[rows],
                         contact_tol=hand.span_m(m.contact_tol_hl), starts=m.seeds)
    return time.process_time() - cpu, out.proven, out.possible, spans


def _fresh(*args):
    with cf.ProcessPoolExecutor(1, mp_context=mp.get_context("spawn")) as pool:
        return pool.submit(_run, *args).result()


def _name(ref: str) -> str:
    return Path(ref).stem if "/" in ref else ref


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("hands", nargs="+")
    ap.add_argument("--stride", type=int, default=8)
    ap.add_argument("--save", type=Path)
    ap.add_argument("--against", type=Path)
    args = ap.parse_args()
    for ref in args.hands:
        hand = load_hand(ref)
        index = "index" if "index" in hand.digits else hand.fingers[0]
        for a, b in (("thumb", index), (index, "thumb")):
            cpu, proven, possible, spans = _fresh(ref, a, b, args.stride)
            tag = f"{_name(ref)}_{a}"
            if args.save:
                args.save.mkdir(parents=True, exist_ok=True)
                np.savez(args.save / f"{tag}.npz", cpu=cpu, proven=proven, possible=possible, stride=args.stride)
            line = f"{_name(ref)} {a} vs {b} ({proven.shape[2]} samples): CPU {cpu:.1f} s"
            old = None
            if args.against and (args.against / f"{tag}.npz").exists():
                old = dict(np.load(args.against / f"{tag}.npz"))
                # An earlier run on every sample is compared on this run's samples, its CPU scaled.
                step = args.stride // int(old.get("stride", 1))
                scale = old["proven"].shape[2] / old["proven"][..., ::step].shape[2]
                old["proven"], old["possible"] = old["proven"][..., ::step], old["possible"][..., ::step]
                before = float(old["cpu"]) / scale
                line += f"  before {before:.1f} s  ratio {before / cpu:.2f}x"
            print(line, flush=True)
            for si, d in enumerate(spans):
                new = (proven[si].any(axis=0).sum(), possible[si].any(axis=0).sum())
                cells = " ".join(f"k{k} {proven[si, k].sum()}/{possible[si, k].sum()}"
                                 for k in range(proven.shape[1]))
                msg = f"  span {d:.2f} HL proven/possible any {new[0]}/{new[1]}  {cells}"
                if old is not None:
                    op, oq = old["proven"][si], old["possible"][si]
                    msg += (f"  | before any {op.any(axis=0).sum()}/{oq.any(axis=0).sum()}"
                            f" moved proven {int((op != proven[si]).sum())} possible {int((oq != possible[si]).sum())}")
                print(msg, flush=True)


if __name__ == "__main__":
    main()

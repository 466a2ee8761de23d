"""``handpinch reproduce``: the paper's tables and figures computed again, ours beside theirs.

Every number here is computed from the generated URDFs; the paper's published values
(``handpinch.paper.published()``) are only ever shown beside ours, never used to compute.
"""

from __future__ import annotations

import math
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import numpy as np

from .. import paper
from ..evaluate import ProgressFactory
from ..grid import JointGrid
from ..hand import Hand
from ..load import load_hand
from ..results import Evaluation
from ..settings import Settings
from . import converged as conv
from .converged import Converged, ConvergedConfig, config_for, summary_line
from .runs import Run, Runs
from .tables import Table, comparison_table

Log = Callable[[str], None]


@dataclass
class Reproduction:
    """Everything ``handpinch reproduce`` computed.

    Attributes
    ----------
    quick : True when alignment ran at Res 1 instead of the paper's Res 3.
    tables : name -> Table (side by side with the paper).
    data : plain data for ``results.json``.
    hands, evaluations : the hands and Evaluations behind the tables (for figures).
    timing_s : per stage, the seconds its evaluations took summed over processes; ``wall``: the
        seconds of the whole computation.
    converged : the section "converged measures" (``handpinch.report.converged``), or None.
    jobs : processes each evaluation runs on (the results do not depend on it).
    """

    quick: bool
    tables: dict[str, Table] = field(default_factory=dict)
    data: dict[str, Any] = field(default_factory=dict)
    hands: dict[str, Hand] = field(default_factory=dict)
    evaluations: dict[str, dict[Any, Evaluation]] = field(default_factory=dict)
    timing_s: dict[str, float] = field(default_factory=dict)
    converged: Converged | None = None
    jobs: int = 1


def _key(case: str) -> str:
    return case.removeprefix("case")


def _paper_cases(table: dict) -> dict[str, dict[str, float]]:
    return {f"case{k}": v for k, v in table.items() if k.isdigit()}


def reproduce(quick: bool = False, progress: ProgressFactory | None = None, log: Log | None = None, *,
              full: bool = False, converged: ConvergedConfig | bool = True, jobs: int = 1) -> Reproduction:
    """Compute Tables 11-15 and the data of Figs. 6, 8 and 10-13, then the converged measures.

    Parameters
    ----------
    quick : run alignment at Res 1 (seconds) instead of Res 3 (minutes).
    progress : optional progress factory (per evaluation with one process, else one bar).
    log : optional callable receiving one line per finished evaluation.
    full : the converged section's resolution figure goes on to Res 4 (about 80 s more).
    converged : True: the section as ``config_for(quick, full)``; False: no section; a
        ``ConvergedConfig``: that configuration (e.g. fewer samples).
    jobs : processes (``handpinch.parallel``), each running whole evaluations
        (``handpinch.report.runs``); every table is the same for any.
    """
    pub = paper.published()
    rep = Reproduction(quick=quick, jobs=jobs)
    rep.hands = {case: load_hand(case) for case in paper.CASES}
    align_res = "res1" if quick else paper.ALIGNMENT_RESOLUTION
    cfg = None if converged is False else (config_for(quick, full) if converged is True else converged)

    runs = Runs()
    stages = {"tables12_13": _plan_tables12_13(rep, runs, align_res), "fig8": _plan_fig8(rep, runs, align_res),
              "tables14_15": _plan_tables14_15(rep, runs)}
    if cfg is not None:
        stages["converged"] = conv.plan(cfg, runs, align_res)
    rep.timing_s["wall"] = runs.compute(rep.hands, jobs=jobs, progress=progress, log=log)

    _table11(rep, pub)
    _tables12_13(rep, pub, runs, stages["tables12_13"])
    _fig8(rep, pub, runs, stages["fig8"], align_res)
    _tables14_15(rep, pub, runs, stages["tables14_15"])
    if cfg is not None:
        rep.converged = conv.assemble(rep, cfg, runs, stages["converged"])
    owned: set[str] = set()
    for stage, keys in stages.items():  # a run reused by a later stage counts for the first
        mine = [k for ks in keys.values() for k in ks.values() if k not in owned]
        owned.update(mine)
        rep.timing_s[stage] = runs.total(mine)
    return rep


def _plan_tables12_13(rep: Reproduction, runs: Runs, align_res: str) -> dict[str, dict[str, str]]:
    """Alignment and no-thumb at the paper's Res 3, eps 1e-5, per case."""
    keys = {}
    for case in rep.hands:
        keys[case] = runs.add(conv.paper_alignment_key(case), Run(
            case, Settings(resolution=align_res, eps=paper.ALIGNMENT_EPS), ("alignment", "no_thumb"),
            f"alignment {case} {align_res}"))
    return {"alignment": keys}


def _plan_fig8(rep: Reproduction, runs: Runs, align_res: str) -> dict[str, dict[str, str]]:
    """Fig. 8(a): Case 4 alignment per resolution; Fig. 8(b): Case 1 per eps (the tables' runs reused)."""
    by_res, by_eps = {}, {}
    for res in ("res1", "res2", "res3")[: (2 if rep.quick else 3)]:
        by_res[res] = conv.paper_alignment_key("case4") if res == align_res else runs.add(f"fig8a/{res}", Run(
            "case4", Settings(resolution=res, eps=paper.ALIGNMENT_EPS), ("alignment",), f"fig8a case4 {res}"))
    for eps in paper.FIG8B_EPS:
        by_eps[f"{eps:g}"] = conv.paper_alignment_key("case1") if eps == paper.ALIGNMENT_EPS else runs.add(f"fig8b/{eps:g}", Run(
            "case1", Settings(resolution=align_res, eps=eps), ("alignment",), f"fig8b case1 eps {eps:g}"))
    return {"res": by_res, "eps": by_eps}


def _plan_tables14_15(rep: Reproduction, runs: Runs) -> dict[str, dict[str, str]]:
    """Lateral and tip pinch at Res 1: tip with the inferred finger range and with Table 9's."""
    # The lateral and tip families default to the paper's sweeps (paper.LATERAL, paper.TIP).
    lat = Settings(resolution=paper.LATERAL.resolution)
    model_ranges = Settings(resolution=paper.TIP.resolution)
    inferred = model_ranges.with_options(tip_ranges=paper.TIP_FINGER_RANGE,
                                         tip_full_denominator=paper.TIP_FULL_DENOMINATOR)
    keys: dict[str, dict[str, str]] = {"lateral": {}, "tip": {}, "tip_model_ranges": {}}
    for case in rep.hands:
        keys["lateral"][case] = runs.add(f"lateral/{case}", Run(case, lat, ("lateral",), f"lateral {case}"))
        keys["tip"][case] = runs.add(f"tip/{case}", Run(case, inferred, ("tip",), f"tip {case}"))
        keys["tip_model_ranges"][case] = runs.add(f"tip_model_ranges/{case}", Run(
            case, model_ranges, ("tip",), f"tip {case} (Table 9 ranges)"))
    return keys


def _table11(rep: Reproduction, pub: dict[str, Any]) -> None:
    """Table 11 (and the Res 1 counts of Sections 5.4-5.5): grid sizes only."""
    t = time.perf_counter()
    sizes: dict[str, dict[str, dict[str, int]]] = {}
    for res in ("res1", "res3"):
        sizes[res] = {}
        for case, hand in rep.hands.items():
            grid = {d: JointGrid.for_digit(hand.digit(d), res).size for d in ("thumb", "index")}
            sizes[res][case] = {"thumb": grid["thumb"], "finger": grid["index"]}
    rep.data["table11"] = {"paper": _paper_cases(pub["table11_evaluated_points_res3"]), "ours": sizes["res3"]}
    rep.data["evaluated_points_res1"] = sizes["res1"]
    rep.tables["table11"] = comparison_table(
        "Table 11: evaluated configurations per digit (Res 3)",
        _paper_cases(pub["table11_evaluated_points_res3"]), sizes["res3"],
        note="Grid sizes: samples per joint with endpoints included (90 deg: 30, 60 deg: 20, 130 deg: 33).")
    rep.timing_s["table11"] = time.perf_counter() - t


def _tables12_13(rep: Reproduction, pub: dict[str, Any], runs: Runs, keys: dict[str, dict[str, str]]) -> None:
    """Tables 12 and 13: alignment and no-thumb at the paper's Res 3, eps 1e-5."""
    align = {case: runs.get(k) for case, k in keys["alignment"].items()}
    align_res = next(iter(align.values())).settings.grid.resolution
    rep.evaluations["alignment"] = align
    ours12 = {c: {d: r.detected for d, r in ev.pinches["alignment"].digits.items()} for c, ev in align.items()}
    ours13 = {c: {d: r.detected for d, r in ev.pinches["no_thumb"].digits.items()} for c, ev in align.items()}
    res_note = "Res 3" if not rep.quick else "Res 1 (--quick; the paper's values are at Res 3, so they differ)"
    p12 = _paper_cases(pub["table12_alignment_detected_res3_eps1e-5"])
    p13 = _paper_cases(pub["table13_no_thumb_detected_res3_eps1e-5"])
    rep.data["table12"] = {"resolution": align_res, "paper": p12, "ours": ours12}
    rep.data["table13"] = {"resolution": align_res, "paper": p13, "ours": ours13}
    rep.tables["table12"] = comparison_table(
        f"Table 12: detected configurations, distal phalanx alignment ({res_note}, eps 1e-5)", p12, ours12,
        note="Thumb = union over the four fingers; counts are configurations, overlap L > 0 (Algorithm 1).")
    rep.tables["table13"] = comparison_table(
        f"Table 13: detected configurations, no-thumb pinch ({res_note}, eps 1e-5)", p13, ours13,
        note="The index finger is the reference; its count is its detections against middle, ring or little.")


def _fig8(rep: Reproduction, pub: dict[str, Any], runs: Runs, keys: dict[str, dict[str, str]],
          align_res: str) -> None:
    """Fig. 8(a): Case 4 ratio vs resolution; Fig. 8(b): Case 1 ratio vs eps."""
    by_res = {res: runs.get(k) for res, k in keys["res"].items()}
    by_eps = {eps: runs.get(keys["eps"][f"{eps:g}"]) for eps in paper.FIG8B_EPS}
    rep.evaluations["fig8a"] = by_res
    rep.evaluations["fig8b"] = by_eps
    rep.data["fig8a"] = {res: _ratios(ev, "alignment") for res, ev in by_res.items()}
    rep.data["fig8b"] = {f"{eps:g}": _ratios(ev, "alignment") for eps, ev in by_eps.items()}
    rep.data["fig8b"]["paper"] = pub["fig8b_alignment_percent_res3"]
    rep.tables["fig8b"] = _fig8b_table(rep.data["fig8b"], pub["fig8b_alignment_percent_res3"], align_res)


def _tables14_15(rep: Reproduction, pub: dict[str, Any], runs: Runs, keys: dict[str, dict[str, str]]) -> None:
    """Tables 14 and 15: lateral and tip pinch at Res 1."""
    lateral, tip, tip_model = ({case: runs.get(k) for case, k in keys[name].items()}
                               for name in ("lateral", "tip", "tip_model_ranges"))
    rep.evaluations.update(lateral=lateral, tip=tip, tip_model_ranges=tip_model)
    ours14 = {c: {d: 100 * r.ratio for d, r in ev.pinches["lateral"].digits.items()} for c, ev in lateral.items()}
    ours15 = {c: {d: 100 * r.ratio for d, r in ev.pinches["tip"].digits.items()} for c, ev in tip.items()}
    ours15m = {c: {d: 100 * r.ratio for d, r in ev.pinches["tip"].digits.items()} for c, ev in tip_model.items()}
    p14 = _paper_cases(pub["table14_lateral_percent_res1_eps1e-5"])
    p15 = _paper_cases(pub["table15_tip_percent_res1_eps1e-5"])
    rep.data["table14"] = {"paper": p14, "ours": ours14}
    rep.data["table15"] = {"paper": p15, "ours": ours15, "ours_table9_ranges": ours15m}
    rep.tables["table14"] = comparison_table(
        "Table 14: lateral pinch, detected / evaluated (Res 1, eps 1e-5)", p14, ours14, percent=True,
        tolerance=0.005, note="Spans 0..1.0 HL step 0.1, 11 points per segment; the paper's index denominator is unknown.")
    rep.tables["table15"] = comparison_table(
        "Table 15: tip pinch, detected / evaluated (Res 1, eps 1e-5, inferred finger range)", p15, ours15,
        percent=True, tolerance=0.005,
        note="Finger MCP F/E restricted to [-pi/2, 0] for tip pinch (9 samples), denominator the full grid.")
    rep.tables["table15_model_ranges"] = comparison_table(
        "Table 15 with the Table 9 finger ranges (no tip-specific range)", p15, ours15m, percent=True,
        tolerance=0.005, note="The same detector on the full finger grid, for comparison.")


def _ratios(ev: Evaluation, pinch: str) -> dict[str, float]:
    digits = ev.pinches[pinch].digits
    out = {d: 100 * r.ratio for d, r in digits.items()}
    fingers = [d for d in digits if d != "thumb"]
    out["finger_mean"] = float(np.mean([out[f] for f in fingers])) if fingers else float("nan")
    return out


def _fig8b_table(ours: dict, pub: dict, res: str) -> Table:
    rows: list[list[str]] = []
    bad: set[int] = set()
    for eps_text, values in pub.items():
        if not eps_text[0].isdigit():
            continue
        mine = ours.get(f"{float(eps_text):g}", {})
        for what in ("thumb", "finger_mean"):
            o, p = mine.get(what), values[what]
            diff = None if o is None else o - p
            if diff is not None and abs(diff) > 0.005:
                bad.add(len(rows))
            rows.append([eps_text, what, f"{p:.2f}", "-" if o is None else f"{o:.2f}",
                         "-" if diff is None else f"{diff:+.2f}"])
    return Table(f"Fig. 8(b): Case 1 alignment ratio vs eps ({res})", ["eps", "digit", "paper (%)", "ours (%)", "difference"],
                 rows, "The text of Sec. 5.3 matches Case 1; its figures are slightly off its own Table 12.", frozenset(bad))


def summary_lines(rep: Reproduction) -> list[str]:
    """One line per table: how many cells match the paper."""
    lines = []
    for name, table in rep.tables.items():
        total = len(table.rows)
        lines.append(f"{name}: {total - len(table.mismatches)}/{total} cells match the paper")
    if rep.converged is not None:
        lines.append(summary_line(rep.converged))
    stages = {k: v for k, v in rep.timing_s.items() if k not in ("wall", "table11")}
    lines.append(f"time: {rep.timing_s.get('wall', math.nan):.1f} s on {rep.jobs} process(es); seconds of "
                 "evaluation per stage: " + ", ".join(f"{k} {v:.1f}" for k, v in stages.items()))
    return lines

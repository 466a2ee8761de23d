"""The converged measure beside the paper's, for ``handpinch reproduce``'s "converged measures".

The paper's measure compares a digit's joint grid against its partner's grid with eps 1e-5, so
its ratios grow as the grids are refined. The converged measure (``handpinch.measure``) asks,
for scrambled-Sobol samples of a digit's continuous joint box, whether *some* partner
configuration in the partner's continuous box forms the pinch; the partner's grid only seeds
that search. Each ratio comes with a standard error (independent scrambles) and a bracket: the
lower bound is the samples proven by a found configuration (the ratio), the upper bound those
not excluded by Lipschitz bounds over the seed grid's cells (halved where that decides).

Everything here is fixed by constants (samples, seed, replicates, resolutions) so the report is
reproducible; ``ConvergedConfig`` lets tests run the same code on a reduced configuration.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Mapping
from dataclasses import dataclass, field
from typing import Any, Protocol

import numpy as np

from .. import paper
from ..evaluate import ProgressFactory
from ..hand import Hand
from ..results import DigitResult, Evaluation, replicate_stderr
from ..settings import Settings
from .runs import Run, Runs
from .tables import Table, fmt_bounds, fmt_percent

Log = Callable[[str], None]


class Reproduction(Protocol):
    """What the section reads of ``handpinch.report.reproduce.Reproduction``."""

    hands: dict[str, Hand]
    evaluations: dict[str, dict[Any, Evaluation]]
    data: dict[str, Any]
    jobs: int

#: Sobol samples per digit of the tables: standard errors of 0.2-0.5 points on the paper's hands
#: for about 40 s of CPU over the four cases.
SAMPLES = 4096
#: Samples per digit under ``--quick``.
QUICK_SAMPLES = 1024
SEED = paper.CONVERGED_SEED
REPLICATES = paper.CONVERGED_REPLICATES
#: The partner grid seeding the tables' searches: the coarsest and cheapest. The proven ratio
#: hardly depends on it (the resolution figure shows so); the upper bound tightens with it.
SEED_RESOLUTION = "res1"
#: The resolution figure: Case 1 (the cheapest hand), partner grid Res 1 -> 3. Res 4 costs the
#: paper measure about 7 s of CPU but the converged search about 70 s (the 4.1 M-node thumb grid
#: seeds each finger), so it is left to ``handpinch reproduce --full``.
SWEEP_CASE = "case1"
SWEEP_RESOLUTIONS = ("res1", "res2", "res3")
FULL_SWEEP_RESOLUTIONS = ("res1", "res2", "res3", "res4")
QUICK_SWEEP_RESOLUTIONS = ("res1", "res2")
#: The tip table's spans (HL), and the case whose per-span curves are drawn over all of the
#: paper's spans (``paper.TIP``).
TIP_TABLE_SPANS = (0.0, 0.5, 1.0)
SPAN_CASE = "case4"
#: Samples per digit of the tip searches: a tip search costs several alignment searches (Case 4
#: over 13 spans: about 17 s of CPU at 1,024 samples), so tip pinch gets a quarter of the samples.
TIP_SAMPLES = 1024
QUICK_TIP_SAMPLES = 256


@dataclass(frozen=True)
class ConvergedConfig:
    """What the section computes.

    Attributes
    ----------
    samples, seed, replicates : the Sobol sample set of every digit (``MeasureSettings``).
    seed_resolution : partner grid seeding the tables' searches.
    cases : paper cases of the tables.
    sweep_case, sweep_resolutions : the hand and partner grids of the resolution figure.
    span_case : the hand whose tip ratio is drawn per span (all of ``paper.TIP``'s spans).
    tip_samples : Sobol samples per digit of the tip searches.
    """

    samples: int = SAMPLES
    seed: int = SEED
    replicates: int = REPLICATES
    seed_resolution: str = SEED_RESOLUTION
    cases: tuple[str, ...] = tuple(paper.CASES)
    sweep_case: str = SWEEP_CASE
    sweep_resolutions: tuple[str, ...] = SWEEP_RESOLUTIONS
    span_case: str = SPAN_CASE
    tip_samples: int = TIP_SAMPLES

    def settings(self, resolution: str, samples: int | None = None) -> Settings:
        """Converged-measure settings with the partner grid at ``resolution`` (``samples`` per digit)."""
        return Settings(resolution=resolution, measure="converged", samples=samples or self.samples,
                        seed=self.seed, replicates=self.replicates)

    def as_dict(self) -> dict[str, Any]:
        return {"samples": self.samples, "seed": self.seed, "replicates": self.replicates,
                "seed_resolution": self.seed_resolution, "cases": list(self.cases),
                "sweep_case": self.sweep_case, "sweep_resolutions": list(self.sweep_resolutions),
                "span_case": self.span_case, "tip_table_spans_hl": list(TIP_TABLE_SPANS),
                "tip_samples": self.tip_samples,
                "angle_tol": paper.CONVERGED_ANGLE_TOL, "contact_tol_hl": paper.CONVERGED_CONTACT_TOL_HL}


def config_for(quick: bool = False, full: bool = False) -> ConvergedConfig:
    """The section's configuration for ``handpinch reproduce [--quick] [--full]``."""
    if quick:
        return ConvergedConfig(samples=QUICK_SAMPLES, sweep_resolutions=QUICK_SWEEP_RESOLUTIONS,
                               tip_samples=QUICK_TIP_SAMPLES)
    return ConvergedConfig(sweep_resolutions=FULL_SWEEP_RESOLUTIONS if full else SWEEP_RESOLUTIONS)


@dataclass
class Converged:
    """The section's results: tables, plain data (``results.json["converged"]``), evaluations."""

    config: ConvergedConfig
    tables: dict[str, Table] = field(default_factory=dict)
    data: dict[str, Any] = field(default_factory=dict)
    evaluations: dict[str, dict[str, Evaluation]] = field(default_factory=dict)
    timing_s: dict[str, float] = field(default_factory=dict)


# ---------------------------------------------------------------- cells (percent)

def bounds(r: DigitResult) -> dict[str, float]:
    """A converged digit result as percent: ratio (= lower bound), standard error, bracket."""
    return {"ratio": 100 * r.ratio, "stderr": 100 * r.stderr, "low": 100 * r.ratio_low, "high": 100 * r.ratio_high}


def span_bounds(r: DigitResult) -> dict[str, list[float]]:
    """Per span (rows of ``by_span``): ratio, standard error and bracket, percent."""
    assert r.by_span is not None
    high = r.possible_by_span if r.possible_by_span is not None else r.by_span
    ratio = 100 * r.by_span.mean(axis=-1)
    return {"ratio": ratio.tolist(), "stderr": (100 * np.atleast_1d(replicate_stderr(r.by_span, r.replicate))).tolist(),
            "low": ratio.tolist(), "high": (100 * high.mean(axis=-1)).tolist()}


def finger_mean(cells: Mapping[str, Mapping[str, float]]) -> dict[str, float]:
    """Mean over the fingers; the digits' sample sets are independent, so errors add in quadrature."""
    fingers = [c for d, c in cells.items() if d != "thumb"]
    if not fingers:
        return {"ratio": math.nan, "stderr": math.nan, "low": math.nan, "high": math.nan}
    out = {k: float(np.mean([c[k] for c in fingers])) for k in ("ratio", "low", "high")}
    out["stderr"] = float(np.sqrt(np.sum([c["stderr"] ** 2 for c in fingers]))) / len(fingers)
    return out


def _fmt(cell: Mapping[str, float] | None) -> str:
    if cell is None:
        return "-"
    return fmt_bounds(cell["ratio"] / 100, cell["stderr"] / 100, cell["low"] / 100, cell["high"] / 100, digits=1)


def _paper_percent(ev: Evaluation | None, pinch: str) -> dict[str, float]:
    if ev is None or pinch not in ev.pinches:
        return {}
    return {d: 100 * r.ratio for d, r in ev.pinches[pinch].digits.items()}


# ---------------------------------------------------------------- the section

def converged_section(rep: Reproduction, config: ConvergedConfig | None = None,
                      progress: ProgressFactory | None = None, log: Log | None = None) -> Converged:
    """Compute the section from ``rep``'s hands and paper-measure evaluations.

    Parameters
    ----------
    rep : a Reproduction with ``hands`` and, where present, the paper measure's
        ``evaluations["alignment"]`` (Tables 12-13) and ``["tip_model_ranges"]`` beside which the
        converged ratios are shown (missing ones are computed or shown as ``-``).
    config : samples, seed, resolutions (``config_for``); default ``ConvergedConfig()``.
    progress, log : as ``reproduce``'s.
    """
    cfg = config or ConvergedConfig()
    runs = Runs()
    for case, ev in rep.evaluations.get("alignment", {}).items():
        runs.done[paper_alignment_key(case)] = ev
    keys = plan(cfg, runs, rep.data.get("table12", {}).get("resolution", ""))
    runs.compute(rep.hands, jobs=rep.jobs, progress=progress, log=log)
    return assemble(rep, cfg, runs, keys)


def paper_alignment_key(case: str) -> str:
    """The key (``handpinch.report.runs``) of the paper measure's alignment run of Tables 12-13."""
    return f"alignment/{case}"


def plan(cfg: ConvergedConfig, runs: Runs, paper_res: str) -> dict[str, dict[str, str]]:
    """Ask ``runs`` for the section's evaluations; returns their keys, per part and case or grid.

    ``paper_res`` is the resolution of the paper-measure alignment runs (``paper_alignment_key``),
    which the resolution figure reuses at that resolution.
    """
    keys: dict[str, dict[str, str]] = {"alignment": {}, "sweep_converged": {}, "sweep_paper": {}, "tip": {}}
    for case in cfg.cases:
        keys["alignment"][case] = runs.add(f"converged/alignment/{case}", Run(
            case, cfg.settings(cfg.seed_resolution), ("alignment", "no_thumb"),
            f"converged alignment {case} ({cfg.samples} samples)"))
    case = cfg.sweep_case
    for res in cfg.sweep_resolutions:
        if res == cfg.seed_resolution and case in keys["alignment"]:
            keys["sweep_converged"][res] = keys["alignment"][case]  # the same samples and seed grid
        else:
            keys["sweep_converged"][res] = runs.add(f"converged/sweep/{res}", Run(
                case, cfg.settings(res), ("alignment",), f"converged sweep {case} {res}"))
        if res == paper_res and runs.has(paper_alignment_key(case)):
            keys["sweep_paper"][res] = paper_alignment_key(case)
        else:
            # The paper's way: both digits' grids at this resolution, eps 1e-5.
            keys["sweep_paper"][res] = runs.add(f"converged/sweep_paper/{res}", Run(
                case, Settings(resolution=res, eps=paper.ALIGNMENT_EPS), ("alignment",),
                f"paper measure sweep {case} {res}"))
    for case in cfg.cases:
        spans = paper.TIP.spans_hl if case == cfg.span_case else TIP_TABLE_SPANS
        settings = cfg.settings(cfg.seed_resolution, cfg.tip_samples).with_options(tip_spans=spans)
        keys["tip"][case] = runs.add(f"converged/tip/{case}", Run(
            case, settings, ("tip",), f"converged tip {case} ({len(spans)} spans, {cfg.tip_samples} samples)"))
    return keys


def assemble(rep: Reproduction, cfg: ConvergedConfig, runs: Runs, keys: dict[str, dict[str, str]]) -> Converged:
    """The section's tables and data from the evaluations ``plan`` asked for, once computed."""
    out = Converged(cfg)
    out.data["settings"] = cfg.as_dict()
    evs = {part: {k: runs.get(key) for k, key in ks.items()} for part, ks in keys.items()}
    _alignment(rep, out, evs["alignment"])
    _sweep(rep, out, evs["sweep_converged"], evs["sweep_paper"])
    _tip(rep, out, evs["tip"])
    for part, ks in keys.items():
        out.timing_s[part] = runs.total(list(ks.values()))
    return out


def _alignment(rep: Reproduction, out: Converged, evs: dict[str, Evaluation]) -> None:
    """Alignment and no-thumb per case beside Tables 12-13 and our paper-measure values."""
    cfg, pub = out.config, paper.published()
    sizes = pub["table11_evaluated_points_res3"]
    paper_evs = rep.evaluations.get("alignment", {})
    paper_res = rep.data.get("table12", {}).get("resolution", "")
    out.evaluations["alignment"] = evs
    for pinch, key, title in (("alignment", "table12_alignment_detected_res3_eps1e-5", "Table 12"),
                              ("no_thumb", "table13_no_thumb_detected_res3_eps1e-5", "Table 13")):
        data: dict[str, Any] = {}
        rows: list[list[str]] = []
        for case, ev in evs.items():
            number = case.removeprefix("case")
            ours = _paper_percent(paper_evs.get(case), pinch)
            data[case] = {}
            for digit, r in ev.pinches[pinch].digits.items():
                count = pub[key].get(number, {}).get(digit)
                size = sizes.get(number, {}).get("thumb" if digit == "thumb" else "finger")
                published = 100 * count / size if count is not None and size else None
                cell = bounds(r)
                data[case][digit] = {"converged": cell, "paper_percent": published,
                                     "paper_measure_percent": ours.get(digit)}
                rows.append([case, digit, fmt_percent(published), fmt_percent(ours.get(digit)), _fmt(cell)])
        out.data[pinch] = {"paper_measure_resolution": paper_res, "cases": data}
        out.tables[pinch] = Table(
            f"Converged {pinch.replace('_', '-')} beside {title} ({cfg.samples:,} Sobol samples per digit)",
            ["case", "digit", f"paper {title} (%)", f"ours, paper measure {_res(paper_res)} (%)",
             "converged (%): ratio ± stderr [lower, upper]"], rows,
            f"Converged: fraction of the digit's joint box from which some partner configuration in its "
            f"continuous box aligns (angle < {paper.CONVERGED_ANGLE_TOL:g} rad, overlap > 0); seed "
            f"{cfg.seed}, {cfg.replicates} replicates, partner grid {_res(cfg.seed_resolution)} as seeds. "
            f"The paper measure: grid against grid, eps {paper.ALIGNMENT_EPS:g}.")


def _res(key: str) -> str:
    return f"Res {key[3:]}" if key.startswith("res") else key


def _sweep(rep: Reproduction, out: Converged, conv: dict[str, Evaluation], pap: dict[str, Evaluation]) -> None:
    """The resolution figure's data: both measures on one hand, partner grid Res 1 -> N."""
    cfg, case = out.config, out.config.sweep_case
    out.evaluations["sweep_converged"], out.evaluations["sweep_paper"] = conv, pap
    data: dict[str, Any] = {"case": case, "pinch": "alignment", "resolutions": list(cfg.sweep_resolutions),
                            "converged": {}, "paper_measure": {}}
    for res in cfg.sweep_resolutions:
        cells = {d: bounds(r) for d, r in conv[res].pinches["alignment"].digits.items()}
        data["converged"][res] = {**cells, "finger_mean": finger_mean(cells)}
        ratios = _paper_percent(pap[res], "alignment")
        fingers = [v for d, v in ratios.items() if d != "thumb"]
        data["paper_measure"][res] = {**ratios, "finger_mean": float(np.mean(fingers)) if fingers else math.nan}
    out.data["resolution_sweep"] = data


def _tip(rep: Reproduction, out: Converged, evs: dict[str, Evaluation]) -> None:
    """Converged tip pinch: a table at ``TIP_TABLE_SPANS`` for every case, curves for ``span_case``."""
    cfg = out.config
    out.evaluations["tip"] = evs
    table: dict[str, Any] = {}
    rows: list[list[str]] = []
    for case, ev in evs.items():
        p = ev.pinches["tip"]
        assert p.spans is not None
        at = [int(np.argmin(np.abs(p.spans - s))) for s in TIP_TABLE_SPANS]
        table[case] = {}
        for digit, r in p.digits.items():
            per = span_bounds(r)
            cells = [{k: per[k][i] for k in per} for i in at]
            table[case][digit] = {f"{s:g}": c for s, c in zip(TIP_TABLE_SPANS, cells, strict=True)}
            rows.append([case, digit, *(_fmt(c) for c in cells)])
    out.data["tip"] = {"spans_hl": list(TIP_TABLE_SPANS), "cases": table}
    out.tables["tip"] = Table(
        f"Converged tip pinch per span ({cfg.tip_samples:,} Sobol samples per digit)",
        ["case", "digit", *(f"{s:g} HL (%)" for s in TIP_TABLE_SPANS)], rows,
        f"Fraction of the digit's joint box from which some partner configuration puts the tips at "
        f"that span (contact tol {paper.CONVERGED_CONTACT_TOL_HL:g} HL), the Table 9 finger ranges; "
        f"ratio ± stderr [lower, upper], partner grid {_res(cfg.seed_resolution)} as seeds.")
    out.data["tip_spans"] = _span_curves(rep, evs[cfg.span_case], cfg.span_case)


def _span_curves(rep: Reproduction, ev: Evaluation, case: str) -> dict[str, Any]:
    """Per-span converged ratios of one case beside the paper measure's (Table 9 ranges)."""
    p = ev.pinches["tip"]
    assert p.spans is not None
    paper_ev = rep.evaluations.get("tip_model_ranges", {}).get(case)
    paper_spans = paper_ev.pinches["tip"].spans if paper_ev is not None else None
    data: dict[str, Any] = {"case": case, "pinch": "tip", "spans_hl": p.spans.tolist(), "converged": {},
                            "paper_measure": {}}
    for digit, r in p.digits.items():
        data["converged"][digit] = span_bounds(r)
        pr = paper_ev.pinches["tip"].digits.get(digit) if paper_ev is not None else None
        if pr is not None and pr.by_span is not None and paper_spans is not None:
            # The paper measure's grid: the fraction of the digit's configurations detected per span.
            data["paper_measure"][digit] = (100 * pr.by_span.sum(axis=-1) / pr.evaluated).tolist()
            data["paper_measure_spans_hl"] = paper_spans.tolist()
    return data


def summary_line(conv: Converged) -> str:
    """One line for the report's summary."""
    cfg = conv.config
    sweep = ", ".join(_res(r) for r in cfg.sweep_resolutions)
    return (f"converged measures: {cfg.samples:,} Sobol samples per digit (seed {cfg.seed}, {cfg.replicates} "
            f"replicates), partner grid {_res(cfg.seed_resolution)} as seeds; {_case(cfg.sweep_case)} "
            f"against partner grids {sweep} (not paper values)")


def _case(key: str) -> str:
    return f"Case {key.removeprefix('case')}"

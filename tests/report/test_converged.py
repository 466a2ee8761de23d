"""The report's section "converged measures" on a reduced configuration (seconds, not minutes)."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from handpinch import paper
from handpinch.evaluate import evaluate
from handpinch.report import figures_converged as C
from handpinch.report.converged import (
    ConvergedConfig,
    bounds,
    config_for,
    converged_section,
    finger_mean,
)
from handpinch.report.reproduce import Reproduction
from handpinch.report.writer import converged_figures, write_report

SMALL = ConvergedConfig(samples=64, replicates=4, sweep_resolutions=("res1", "res2"), tip_samples=32)


@pytest.fixture(scope="module")
def rep(paper_hands):
    """A quick-mode Reproduction with only what the section reads, and the section on SMALL."""
    r = Reproduction(quick=True, hands=dict(paper_hands))
    r.evaluations["alignment"] = {c: evaluate(h, resolution="res1", eps=paper.ALIGNMENT_EPS,
                                              pinches=("alignment", "no_thumb"))
                                  for c, h in paper_hands.items()}
    r.data["table12"] = {"resolution": "res1"}
    r.evaluations["tip_model_ranges"] = {SMALL.span_case: evaluate(paper_hands[SMALL.span_case],
                                                                   resolution="res1", pinches=("tip",))}
    r.converged = converged_section(r, SMALL)
    return r


def _cells(data):
    """Every converged cell of the tables: (case, digit, cell)."""
    for pinch in ("alignment", "no_thumb"):
        for case, digits in data[pinch]["cases"].items():
            for digit, row in digits.items():
                yield pinch, case, digit, row["converged"]


def test_every_case_and_digit(rep, paper_hands):
    data = rep.converged.data
    for pinch in ("alignment", "no_thumb"):
        assert set(data[pinch]["cases"]) == set(paper.CASES)
    for case, hand in paper_hands.items():
        assert set(data["alignment"]["cases"][case]) == set(hand.digits)
        assert set(data["no_thumb"]["cases"][case]) == set(paper.FINGERS)
        # The section's samples are the configuration's, and every digit is evaluated on all of them.
        ev = rep.converged.evaluations["alignment"][case]
        assert {r.evaluated for r in ev.pinches["alignment"].digits.values()} == {SMALL.samples}


def test_bounds_and_error_bars(rep):
    n = 0
    for _pinch, _case, _digit, cell in _cells(rep.converged.data):
        assert 0 <= cell["low"] <= cell["high"] <= 100
        assert cell["ratio"] == cell["low"]
        assert cell["stderr"] >= 0 and math.isfinite(cell["stderr"])
        n += 1
    assert n == 4 * 5 + 4 * 4


def test_paper_values_beside(rep):
    data = rep.converged.data["alignment"]
    pub = paper.published()
    for case, digits in data["cases"].items():
        k = case.removeprefix("case")
        size = pub["table11_evaluated_points_res3"][k]["thumb"]
        assert digits["thumb"]["paper_percent"] == pytest.approx(
            100 * pub["table12_alignment_detected_res3_eps1e-5"][k]["thumb"] / size)
        ours = rep.evaluations["alignment"][case].ratio("alignment", "index")
        assert digits["index"]["paper_measure_percent"] == pytest.approx(100 * ours)
    assert data["paper_measure_resolution"] == "res1"


def test_sweep_shares_samples_and_reuses(rep):
    sweep = rep.converged.data["resolution_sweep"]
    assert sweep["resolutions"] == list(SMALL.sweep_resolutions)
    evs = rep.converged.evaluations["sweep_converged"]
    # Res 1 is the tables' evaluation; the others draw the same samples, only the seed grid differs.
    assert evs["res1"] is rep.converged.evaluations["alignment"][SMALL.sweep_case]
    a, b = (evs[r].pinches["alignment"].digits["thumb"] for r in ("res1", "res2"))
    assert np.array_equal(a.samples, b.samples)
    assert rep.converged.evaluations["sweep_paper"]["res1"] is rep.evaluations["alignment"][SMALL.sweep_case]
    for res in SMALL.sweep_resolutions:
        cells = sweep["converged"][res]
        assert cells["finger_mean"]["ratio"] == pytest.approx(
            np.mean([cells[f]["ratio"] for f in paper.FINGERS]))
        for cell in cells.values():
            assert cell["low"] <= cell["high"] and cell["stderr"] >= 0
        assert set(sweep["paper_measure"][res]) == {*paper.DIGITS, "finger_mean"}


def test_finger_mean_errors_add_in_quadrature():
    cells = {"thumb": {"ratio": 90.0, "stderr": 9.0, "low": 90.0, "high": 95.0},
             "a": {"ratio": 10.0, "stderr": 3.0, "low": 10.0, "high": 20.0},
             "b": {"ratio": 20.0, "stderr": 4.0, "low": 20.0, "high": 40.0}}
    mean = finger_mean(cells)
    assert mean == {"ratio": 15.0, "stderr": 2.5, "low": 15.0, "high": 30.0}
    assert math.isnan(finger_mean({"thumb": cells["thumb"]})["ratio"])


def test_bounds_of_a_digit_result(rep):
    r = rep.converged.evaluations["alignment"]["case1"].pinches["alignment"].digits["thumb"]
    cell = bounds(r)
    assert cell["low"] == pytest.approx(100 * r.mask.mean())
    assert cell["high"] == pytest.approx(100 * r.possible.mean())


def test_tables_and_configs(rep):
    for table in rep.converged.tables.values():
        assert all(len(row) == len(table.columns) for row in table.rows)
        assert " ± " in table.rows[0][-1] and "[" in table.rows[0][-1]
    assert config_for(quick=True).samples < config_for().samples
    assert "res4" in config_for(full=True).sweep_resolutions
    assert "res4" not in config_for().sweep_resolutions


def test_tip_spans(rep):
    data = rep.converged.data
    assert set(data["tip"]["cases"]) == set(paper.CASES)
    curves = data["tip_spans"]
    for digit, per in curves["converged"].items():
        assert len(per["ratio"]) == len(curves["spans_hl"])
        assert all(lo <= hi for lo, hi in zip(per["low"], per["high"], strict=True))
        assert all(e >= 0 for e in per["stderr"])
        assert digit in curves["paper_measure"]


def test_figures_and_results_written(rep, tmp_path):
    paths = write_report(rep, tmp_path, figures=converged_figures(rep))
    names = {p.name for p in paths}
    assert C.RESOLUTION_FIGURE in names
    assert C.SPAN_FIGURE in names
    for name in (C.RESOLUTION_FIGURE, C.SPAN_FIGURE):
        if name in names:
            assert (tmp_path / "figures" / name).read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    results = json.loads((tmp_path / "results.json").read_text())
    assert results["converged"]["settings"]["samples"] == SMALL.samples
    assert "converged" not in results["tables"]
    md = (tmp_path / "report.md").read_text()
    assert "## Converged measures" in md and C.RESOLUTION_FIGURE in md.split("## Converged measures")[1]
    assert "docs/measures.md" in md


def _fake_tip(hand, settings, *, pinches, progress=None, jobs=1):
    """What the converged tip search returns, with random masks: the section's tip code path."""
    from handpinch.grid import JointGrid
    from handpinch.results import DigitResult, Evaluation, PinchResult

    assert tuple(pinches) == ("tip",) and settings.measure.kind == "converged"
    spans = np.asarray(settings.tip.spans_hl, dtype=float)
    n = settings.measure.samples
    rng = np.random.default_rng(len(spans))
    digits = {}
    for d in hand.digits:
        by_span = rng.random((spans.size, n)) < 0.3
        possible = by_span | (rng.random((spans.size, n)) < 0.3)
        digits[d] = DigitResult(d, JointGrid.for_digit(hand.digit(d), "res1"), by_span.any(axis=0), n,
                                by_span=by_span, possible_by_span=possible, possible=possible.any(axis=0),
                                replicate=(np.arange(n) % settings.measure.replicates).astype(np.int16),
                                samples=np.zeros((n, 1)))
    pr = PinchResult("tip", settings.tip, digits, spans=spans, measure="converged")
    return Evaluation(hand.name, {}, settings, {"tip": pr})


def test_tip_section_on_fake_searches(paper_hands, tmp_path):
    from handpinch.report import converged as module
    from handpinch.report.runs import Runs

    r = Reproduction(quick=True, hands=dict(paper_hands))
    case = SMALL.span_case
    r.evaluations["tip_model_ranges"] = {case: evaluate(paper_hands[case], resolution="res1", pinches=("tip",))}
    out = module.Converged(SMALL)
    runs = Runs()
    keys = module.plan(SMALL, runs, "res1")["tip"]
    module._tip(r, out, {c: _fake_tip(r.hands[c], runs.wanted[k].settings, pinches=runs.wanted[k].pinches)
                         for c, k in keys.items()})
    table = out.data["tip"]["cases"]
    assert set(table) == set(paper.CASES)
    for case_data in table.values():
        for cells in case_data.values():
            assert list(cells) == ["0", "0.5", "1"]
            for c in cells.values():
                assert 0 <= c["low"] <= c["high"] <= 100 and c["stderr"] >= 0
    curves = out.data["tip_spans"]
    assert len(curves["spans_hl"]) == len(paper.TIP.spans_hl)
    tip = out.evaluations["tip"][case].pinches["tip"].digits["thumb"]
    assert tip.evaluated == SMALL.tip_samples
    assert curves["converged"]["thumb"]["ratio"] == pytest.approx(100 * tip.by_span.mean(axis=1))
    expected = r.evaluations["tip_model_ranges"][case].pinches["tip"].digits["index"]
    assert curves["paper_measure"]["index"] == pytest.approx(100 * expected.by_span.mean(axis=1))
    assert len(out.tables["tip"].rows) == sum(len(h.digits) for h in paper_hands.values())
    r.converged = out
    fig = C.tip_spans(curves)
    fig.savefig(tmp_path / "tip.png")
    assert (tmp_path / "tip.png").stat().st_size > 10_000
    assert C.SPAN_FIGURE in converged_figures(r)

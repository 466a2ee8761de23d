"""Report figures: right panels, labelled axes with units, PNG output, no pyplot state."""

from __future__ import annotations

import subprocess
import sys

import numpy as np
import pytest
from matplotlib.figure import Figure

import handpinch
from handpinch.errors import NotFoundError
from handpinch.grid import JointGrid
from handpinch.paper import published
from handpinch.report import figures as F
from handpinch.report.figures_base import subsample
from handpinch.results import DigitResult, Evaluation, PinchResult
from handpinch.settings import LateralSettings, Settings


@pytest.fixture(scope="module")
def hands():
    return {case: handpinch.load_hand(case) for case in ("case1", "case3")}


def fake_evaluation(hand, pinch="alignment", seed=0, spans=None, digits=None, eps=1e-5, resolution="res1"):
    """An Evaluation of one pinch with random masks over the hand's real grids."""
    rng = np.random.default_rng(seed)
    names = digits or list(hand.digits)
    k = len(hand.digit("index").points) - 1
    results = {}
    for d in names:
        grid = JointGrid.for_digit(hand.digit(d), resolution)
        by_span = by_segment = None
        if spans is not None:
            by_span = rng.random((len(spans), grid.size)) < 0.1
            mask = by_span.any(axis=0)
            if pinch == "lateral":
                by_segment = rng.random((k, grid.size)) < 0.2
        else:
            mask = rng.random(grid.size) < 0.2
        results[d] = DigitResult(d, grid, mask, grid.size, {}, by_span, by_segment)
    options = {"eps": eps} if spans is None else {f"{pinch}_eps": eps, f"{pinch}_spans": list(spans)}
    settings = Settings(resolution=resolution, **options)
    pr = PinchResult(pinch, settings.for_pinch(pinch), results, spans=None if spans is None else np.asarray(spans))
    return Evaluation(hand.name, {}, settings, {pinch: pr})


def check(fig, n_axes, tmp_path, name, labelled=None):
    """Figure type, axes count, drawn axes labelled with a unit, and a PNG of ~1000 px.

    ``labelled`` lists the axes that must carry labels (default all; panels sharing a y
    axis with a labelled neighbour need not repeat it).
    """
    assert isinstance(fig, Figure)
    assert len(fig.axes) == n_axes
    for ax in fig.axes if labelled is None else [fig.axes[k] for k in labelled]:
        labels = [ax.get_xlabel(), ax.get_ylabel()] + ([ax.get_zlabel()] if hasattr(ax, "get_zlabel") else [])
        if ax.has_data():
            assert any(("HL" in s or "%" in s or "configurations" in s or "dimensionless" in s) for s in labels), labels
    path = tmp_path / f"{name}.png"
    fig.savefig(path)
    from matplotlib.image import imread

    height, width = imread(path).shape[:2]
    assert 900 <= width <= 1400 and height > 300
    return path


def test_palette_distinct_and_fixed():
    assert list(F.DIGIT_COLOURS) == ["thumb", "index", "middle", "ring", "little"]
    assert len(set(F.DIGIT_COLOURS.values())) == 5
    assert F.digit_colour("sixth", ["thumb", "sixth"]) not in F.DIGIT_COLOURS.values()
    assert 110 <= F.DPI <= 150


def test_subsample_is_deterministic_and_bounded():
    idx = np.arange(100_000)
    a, b = subsample(idx, 500), subsample(idx, 500)
    assert a.size == 500 and np.array_equal(a, b) and np.all(np.diff(a) > 0)
    assert subsample(idx[:10], 500).size == 10
    with pytest.raises(ValueError):
        subsample(idx, 0)


def test_reachable_areas(hands, tmp_path):
    fig = F.reachable_areas(hands, resolution="res1", max_points=2000)
    check(fig, len(hands), tmp_path, "reachable")
    ax = fig.axes[0]
    assert "HL" in ax.get_xlabel() and "HL" in ax.get_zlabel()
    # one cloud per digit, each at most max_points
    sizes = [len(c.get_offsets()) for c in ax.collections]
    assert len(sizes) == 5 and max(sizes) <= 2000
    assert "2,000" in fig.get_suptitle()


def test_ratio_vs_resolution(hands, tmp_path):
    h = hands["case1"]
    evs = {"res1": fake_evaluation(h, seed=1), "res2": fake_evaluation(h, seed=2)}
    paper = {"res2": {"thumb": 10.0, "index": 20.0}}
    fig = F.ratio_vs_resolution(evs, paper=paper)
    check(fig, 1, tmp_path, "fig8a")
    ax = fig.axes[0]
    assert "%" in ax.get_ylabel()
    bars = [p for c in ax.containers for p in c]
    assert len(bars) == 2 * 5
    thumb_res1 = ax.containers[0][0].get_height()
    assert thumb_res1 == pytest.approx(100 * evs["res1"].ratio("alignment", "thumb"))
    assert [t.get_text() for t in ax.get_xticklabels()] == ["Res 1", "Res 2"]


def test_ratio_vs_eps(hands, tmp_path):
    h = hands["case1"]
    evs = {e: fake_evaluation(h, seed=k, eps=e) for k, e in enumerate((1e-3, 1e-4, 1e-5))}
    paper = published()["fig8b_alignment_percent_res3"]  # carries a "note" key, skipped
    fig = F.ratio_vs_eps(evs, paper=paper)
    check(fig, 1, tmp_path, "fig8b")
    ax = fig.axes[0]
    assert ax.get_xscale() == "log" and "%" in ax.get_ylabel()
    labels = [line.get_label() for line in ax.get_lines()]
    assert {"thumb", "finger mean", "paper, thumb", "paper, finger mean"} <= set(labels)
    paper_thumb = next(line for line in ax.get_lines() if line.get_label() == "paper, thumb")
    assert sorted(paper_thumb.get_ydata()) == sorted([17.43, 12.01, 4.95])
    mean = next(line for line in ax.get_lines() if line.get_label() == "finger mean")
    expected = np.mean([100 * evs[1e-3].ratio("alignment", f) for f in h.fingers])
    assert mean.get_ydata()[0] == pytest.approx(expected)


def test_detected_regions(hands, tmp_path):
    h = hands["case1"]
    ev = fake_evaluation(h)
    fig = F.detected_regions(h, ev, max_points=500)
    check(fig, 6, tmp_path, "fig10")
    assert "HL" in fig.axes[0].get_zlabel()
    grey, coloured = fig.axes[1].collections  # index: evaluated, then detected
    assert len(grey.get_offsets()) == 500  # 594 configurations, subsampled
    with pytest.raises(NotFoundError, match="tip"):
        F.detected_regions(h, ev, pinch="tip")


def test_detected_regions_not_applicable(hands, tmp_path):
    h = hands["case1"]
    pr = PinchResult("lateral", LateralSettings(), {}, not_applicable="needs a thumb and an index finger")
    ev = Evaluation(h.name, {}, Settings(), {"lateral": pr})
    fig = F.detected_regions(h, ev, pinch="lateral")
    assert len(fig.axes) == 1
    assert "not applicable" in fig.axes[0].texts[0].get_text()
    fig.savefig(tmp_path / "na.png")


def test_detected_regions_cases(hands, tmp_path):
    evs = {name: fake_evaluation(h, seed=k) for k, (name, h) in enumerate(hands.items())}
    fig = F.detected_regions_cases(hands, evs, max_points=500)
    check(fig, 2, tmp_path, "fig10_cases")


def test_span_bars_lateral(hands, tmp_path):
    spans = np.arange(11) * 0.1
    evs = {name: fake_evaluation(h, "lateral", k, spans, digits=["thumb", "index"])
           for k, (name, h) in enumerate(hands.items())}
    fig = F.span_bars(evs, "lateral")
    check(fig, 2 * len(evs), tmp_path, "fig11")
    span_ax, seg_ax = fig.axes[0], fig.axes[1]
    assert "HL" in fig.axes[-2].get_xlabel() and "%" in span_ax.get_ylabel()
    r = evs["case1"].pinches["lateral"].digits["thumb"]
    assert span_ax.patches[0].get_height() == pytest.approx(100 * np.count_nonzero(r.by_span[0]) / r.evaluated)
    # case1's 3-DoF index has two segments, case3's 4-DoF index three
    assert [t.get_text() for t in seg_ax.get_xticklabels()] == ["proximal", "distal"]
    assert len(fig.axes[3].get_xticks()) == 3
    assert seg_ax.patches[0].get_height() == pytest.approx(100 * np.count_nonzero(r.by_segment[0]) / r.evaluated)


def test_span_bars_tip(hands, tmp_path):
    spans = np.arange(13) * 0.1
    evs = {name: fake_evaluation(h, "tip", k, spans) for k, (name, h) in enumerate(hands.items())}
    fig = F.span_bars(evs, "tip")
    check(fig, len(evs), tmp_path, "fig13")
    assert len(fig.axes[0].patches) == 13 * 5


def test_paper_comparison(tmp_path):
    paper = published()["table15_tip_percent_res1_eps1e-5"]
    ours = {f"case{k}": {d: v - 1.0 for d, v in row.items()} for k, row in paper.items()}
    del ours["case2"]["ring"]
    fig = F.paper_comparison(ours, paper, title="Table 15: tip pinch", unit="%")
    check(fig, 4, tmp_path, "table15", labelled=[0])
    ax = fig.axes[0]
    assert "%" in ax.get_ylabel()
    heights = [p.get_height() for p in ax.patches]
    assert heights[:5] == pytest.approx([paper["1"][d] - 1.0 for d in ("thumb", "index", "middle", "ring", "little")])
    assert heights[5:] == pytest.approx([paper["1"][d] for d in ("thumb", "index", "middle", "ring", "little")])
    assert any(t.get_text() == "ours n/a" for t in fig.axes[1].texts)
    counts = published()["table12_alignment_detected_res3_eps1e-5"]
    fig = F.paper_comparison(counts, counts, title="Table 12", unit="configurations")
    check(fig, 4, tmp_path, "table12")
    assert all(t.get_text() == "=" for t in fig.axes[0].texts)


def test_no_pyplot_state():
    code = ("import sys, handpinch.report.figures as F; "
            "assert 'matplotlib.pyplot' not in sys.modules, 'pyplot imported'")
    subprocess.run([sys.executable, "-c", code], check=True)

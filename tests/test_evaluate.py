"""evaluate(): options, the table of pinch runners, not-applicable pinches, JSON shape."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

import handpinch
from handpinch import paper
from handpinch.errors import HandpinchError, NotFoundError, OptionError, ResultsError
from handpinch.evaluate import RUNNERS, Settings, evaluate
from handpinch.load import build_hand
from handpinch.results import FORMAT, PINCHES
from handpinch.results_io import load_results, save_results
from handpinch.settings import AlignmentSettings, LateralSettings, NoThumbSettings, TipSettings
from handpinch.spec import HandSpec


@pytest.fixture(scope="module")
def case1():
    return handpinch.load_hand("case1")


@pytest.fixture(scope="module")
def case1_eval(case1):
    return evaluate(case1, resolution="res1")


def test_every_pinch_every_digit(case1_eval):
    assert list(case1_eval.pinches) == ["alignment", "no_thumb", "lateral", "tip"]
    assert set(case1_eval.pinches["alignment"].digits) == {"thumb", "index", "middle", "ring", "little"}
    assert set(case1_eval.pinches["no_thumb"].digits) == {"index", "middle", "ring", "little"}
    assert set(case1_eval.pinches["lateral"].digits) == {"thumb", "index"}
    for pinch in case1_eval.pinches.values():
        for r in pinch.digits.values():
            assert r.mask.dtype == bool and r.mask.shape == (r.grid.size,)
            assert 0 <= r.detected <= r.evaluated


def test_thumb_is_union_over_fingers(case1_eval):
    thumb = case1_eval.pinches["alignment"].digits["thumb"]
    union = np.zeros_like(thumb.mask)
    for m in thumb.by_partner.values():
        union |= m
    assert np.array_equal(union, thumb.mask)
    assert set(thumb.by_partner) == {"index", "middle", "ring", "little"}


def test_tip_spans_and_union(case1_eval):
    tip = case1_eval.pinches["tip"]
    assert np.allclose(tip.spans, np.arange(13) * 0.1)
    index = tip.digits["index"]
    assert index.by_span.shape == (13, index.grid.size)
    assert np.array_equal(index.by_span.any(axis=0), index.mask)


def test_json_shape(case1_eval):
    d = json.loads(case1_eval.to_json())
    assert d["hand"]["name"] == "case1"
    assert d["hand"]["digits"]["thumb"]["samples"] == 6561
    assert d["format"] == FORMAT
    assert d["settings"] == Settings().to_dict() and d["settings"]["resolution"] == "res1"
    cell = d["results"]["alignment"]["index"]
    assert cell["evaluated"] == 594 and cell["detected"] == case1_eval.pinches["alignment"].digits["index"].detected
    assert cell["ratio"] == pytest.approx(cell["detected"] / 594)
    assert "total" in d["timing_s"]


def test_eps_changes_alignment(case1):
    loose = evaluate(case1, resolution="res1", eps=1e-3, pinches=("alignment",))
    tight = evaluate(case1, resolution="res1", eps=1e-5, pinches=("alignment",))
    lm, tm = loose.pinches["alignment"].digits["thumb"].mask, tight.pinches["alignment"].digits["thumb"].mask
    assert np.all(lm | ~tm)  # tight detections are a subset of loose ones
    assert lm.sum() > tm.sum()


def test_inferred_tip_range_keeps_full_denominator(case1):
    ev = evaluate(case1, resolution="res1", pinches=("tip",), tip_ranges={"mcp_fe": (-np.pi / 2, 0.0)})
    index = ev.pinches["tip"].digits["index"]
    assert index.grid.shape == (6, 9, 9) and index.evaluated == 594
    no_full = evaluate(case1, Settings(tip_ranges={"mcp_fe": (-np.pi / 2, 0.0)}, tip_full_denominator=False),
                       pinches=("tip",))
    assert no_full.pinches["tip"].digits["index"].evaluated == 486


def test_hand_without_thumb_reports_not_applicable(case1):
    spec = HandSpec(digits={d: s for d, s in _names_spec(case1).digits.items() if d != "thumb"}, hand_length=1.0)
    hand = build_hand(case1.model, spec)
    ev = evaluate(hand, resolution="res1")
    assert ev.pinches["alignment"].not_applicable
    assert ev.pinches["lateral"].not_applicable
    assert ev.pinches["tip"].not_applicable
    assert not ev.pinches["no_thumb"].not_applicable
    assert np.isnan(ev.ratio("alignment", "thumb"))
    assert json.loads(ev.to_json())["results"]["tip"] == {"not_applicable": ev.pinches["tip"].not_applicable}


def test_unknown_pinch(case1):
    with pytest.raises(NotFoundError, match="valid: alignment"):
        evaluate(case1, pinches=("pulp",))


def test_flat_options_reach_the_detectors(case1):
    """Today's flat names set the typed settings, and each pinch's results carry its own."""
    ranges = {"mcp_fe": (-np.pi / 2, 0.0)}
    ev = evaluate(case1, step_deg=45, eps=1e-3, overlap="closed", lateral_eps=2e-3, lateral_spans=[0.3, 0.6],
                  lateral_samples=5, tip_eps=3e-3, tip_spans=(0.2, 0.4, 0.8), tip_ranges=ranges,
                  tip_full_denominator=False)
    s = ev.settings
    assert s.grid.step_deg == 45.0 and s.grid.resolution is None
    assert ev.pinches["alignment"].settings == AlignmentSettings(1e-3, "closed")
    assert ev.pinches["no_thumb"].settings == NoThumbSettings(1e-3, "closed", paper.NO_THUMB_REFERENCE)
    assert ev.pinches["lateral"].settings == LateralSettings(2e-3, (0.3, 0.6), 5)
    assert ev.pinches["tip"].settings == TipSettings(3e-3, (0.2, 0.4, 0.8), ranges, False)
    assert np.array_equal(ev.pinches["lateral"].spans, [0.3, 0.6])
    assert np.array_equal(ev.pinches["tip"].spans, [0.2, 0.4, 0.8])
    assert ev.pinches["lateral"].digits["index"].by_span.shape[0] == 2
    index = ev.pinches["tip"].digits["index"]
    assert index.evaluated == index.grid.size < ev.pinches["alignment"].digits["index"].evaluated
    # The same options as a Settings give the same masks.
    same = evaluate(case1, Settings(step_deg=45, eps=1e-3, overlap="closed"), pinches=("alignment",))
    assert np.array_equal(same.pinches["alignment"].digits["thumb"].mask, ev.pinches["alignment"].digits["thumb"].mask)


def test_bad_options_are_option_errors(case1):
    with pytest.raises(OptionError) as info:
        evaluate(case1, colour="red")
    assert info.value.option == "colour" and "lateral_eps" in info.value.message
    with pytest.raises(OptionError) as info:
        evaluate(case1, tip_eps=-1)
    assert info.value.option == "tip_eps"
    with pytest.raises(OptionError, match="overlap: must be 'open' or 'closed'"):
        evaluate(case1, overlap="half")
    with pytest.raises(OptionError, match="settings: must be a handpinch.settings.Settings"):
        evaluate(case1, {"eps": 1e-5})


def test_one_runner_per_pinch_and_one_bar_per_run(case1):
    assert list(RUNNERS) == list(PINCHES)
    bars = []

    def factory(what, total):
        bar = {"what": what, "total": total, "done": [], "closed": False}
        bars.append(bar)
        return bar["done"].append, lambda: bar.update(closed=True)

    ev = evaluate(case1, step_deg=45, progress=factory)
    sizes = {d: g["samples"] for d, g in ev.hand_info["digits"].items()}
    assert [b["what"] for b in bars] == [f"case1 {r.label}" for r in RUNNERS.values()]
    for bar, runner in zip(bars, RUNNERS.values(), strict=True):
        assert bar["total"] == sizes[runner.reference] and bar["closed"]
        assert bar["done"] and bar["done"][-1] == bar["total"]
    assert all(p.seconds > 0 for p in ev.pinches.values())


def _names_spec(hand):
    from handpinch.spec import spec_from_names

    return spec_from_names(hand.model)


def test_lateral_and_no_thumb_need_an_index(case1):
    spec = _names_spec(case1)
    digits = {d: s for d, s in spec.digits.items() if d != "index"}
    hand = build_hand(case1.model, HandSpec(digits=digits, hand_length=1.0))
    ev = evaluate(hand, resolution="res1")
    assert "index" in ev.pinches["lateral"].not_applicable
    assert "index" in ev.pinches["no_thumb"].not_applicable
    assert set(ev.pinches["tip"].digits) == {"thumb", "middle", "ring", "little"}


def test_check_hand_accepts_the_hand_it_was_computed_for(case1, case1_eval, tmp_path):
    case1_eval.check_hand(case1)
    back = load_results(save_results(case1_eval, tmp_path / "r.npz"))
    back.check_hand(case1)
    assert back.source == tmp_path / "r.npz"


def test_check_hand_message_tells_close_hand_lengths_apart(case1, case1_eval):
    from dataclasses import replace

    # Beyond the tolerance but equal to 6 digits: the message must still show two numbers.
    close = replace(case1, hand_length=1.0 + 3e-9)
    with pytest.raises(ResultsError) as info:
        case1_eval.check_hand(close)
    reason = str(info.value).rsplit("hand length ", 1)[1]
    ours, theirs = reason.split(" vs ")
    assert float(ours) == 1.0 and float(theirs) == close.hand_length and ours != theirs


def test_check_hand_refuses_another_hand(case1, case1_eval, tmp_path):
    from dataclasses import replace

    other = replace(case1, name="x", hand_length=0.19)
    with pytest.raises(ResultsError) as info:
        case1_eval.check_hand(other)
    assert "results were computed for hand 'case1' (HL 1), not for 'x' (HL 0.19)" in str(info.value)
    almost = replace(case1, hand_length=1.0 + 1e-12)  # within the relative tolerance
    case1_eval.check_hand(almost)
    # Same length, but a joint range narrower than the grid.
    index = case1.digit("index")
    upper = index.upper.copy()
    upper[0] -= 0.1
    narrow = replace(case1, digits={**case1.digits, "index": replace(index, upper=upper)})
    with pytest.raises(HandpinchError, match=f"joint '{index.joints[0]}' \\(index\\)"):
        case1_eval.check_hand(narrow)
    upper[0] += 0.1 - 1e-12  # back within the tolerance
    case1_eval.check_hand(replace(case1, digits={**case1.digits, "index": replace(index, upper=upper)}))
    # Other joint names, and a missing digit.
    renamed = replace(case1, digits={**case1.digits, "ring": replace(case1.digit("ring"), joints=("a", "b", "c"))})
    with pytest.raises(HandpinchError, match="digit 'ring' has joints \\(a, b, c\\)"):
        case1_eval.check_hand(renamed)
    fewer = replace(case1, digits={k: v for k, v in case1.digits.items() if k != "little"})
    with pytest.raises(HandpinchError, match="it has no digit 'little'"):
        case1_eval.check_hand(fewer)
    # A loaded file is named in the message.
    path = save_results(case1_eval, tmp_path / "r.npz")
    with pytest.raises(HandpinchError, match=f"^{re.escape(str(path))}: results were computed for hand 'case1'"):
        load_results(path).check_hand(other)


def test_metric_hand_gives_the_paper_counts(case1, case1_eval, tmp_path):
    """Spans and tolerances in hand lengths: a 0.19 m hand detects what the normalised one does."""
    from handpinch.build import render_xacro
    from handpinch.paper import data_dir

    urdf = tmp_path / "case1_m.urdf"
    urdf.write_text(render_xacro(data_dir("xacro") / "hand.xacro",
                                 {"finger_dof": "3", "thumb_dof": "4", "hand_length": "0.19"}))
    hand = handpinch.load_hand(urdf)
    assert hand.hand_length == pytest.approx(0.19)
    metric = evaluate(hand, resolution="res1")
    for pinch in ("alignment", "no_thumb", "lateral", "tip"):
        ours = {d: r.detected for d, r in metric.pinches[pinch].digits.items()}
        paper = {d: r.detected for d, r in case1_eval.pinches[pinch].digits.items()}
        # Lateral and tip hits are coincidences within 1e-5 HL, so rounding may move a few.
        tolerance = 0 if pinch in ("alignment", "no_thumb") else 0.01
        for d in paper:
            assert abs(ours[d] - paper[d]) <= tolerance * max(1, paper[d]), (pinch, d, ours[d], paper[d])

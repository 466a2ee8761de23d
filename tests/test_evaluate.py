"""evaluate(): settings, not-applicable pinches, JSON shape, pickle-free save/load."""

from __future__ import annotations

import json

import numpy as np
import pytest

import handpinch
from handpinch.errors import HandpinchError, NotFoundError
from handpinch.evaluate import Settings, evaluate
from handpinch.hand import build_hand
from handpinch.results import Evaluation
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
    assert d["settings"]["resolution"] == "res1" and d["settings"]["eps"] == 1e-5
    cell = d["results"]["alignment"]["index"]
    assert cell["evaluated"] == 594 and cell["detected"] == case1_eval.pinches["alignment"].digits["index"].detected
    assert cell["ratio"] == pytest.approx(cell["detected"] / 594)
    assert "total" in d["timing_s"]


def test_save_load_round_trip(case1_eval, tmp_path):
    path = case1_eval.save(tmp_path / "r.npz")
    back = Evaluation.load(path)
    assert back.to_dict()["results"] == case1_eval.to_dict()["results"]
    for name, p in case1_eval.pinches.items():
        for d, r in p.digits.items():
            assert np.array_equal(back.pinches[name].digits[d].mask, r.mask)
            assert back.pinches[name].digits[d].grid.shape == r.grid.shape
    with np.load(path, allow_pickle=False) as npz:  # readable without pickle
        assert "meta" in npz.files


def test_load_rejects_non_results(tmp_path):
    bad = tmp_path / "x.npz"
    bad.write_bytes(b"not a zip")
    with pytest.raises(HandpinchError, match="not a handpinch results file"):
        Evaluation.load(bad)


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

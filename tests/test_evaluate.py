"""evaluate(): settings, not-applicable pinches, JSON shape, pickle-free save/load."""

from __future__ import annotations

import json
import re

import numpy as np
import pytest

import handpinch
from handpinch.errors import HandpinchError, NotFoundError
from handpinch.evaluate import Settings, evaluate
from handpinch.load import build_hand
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


def _rewrite(src, dst, *, meta=None, drop=(), **replace):
    """Copy a results file, replacing its meta (a JSON text) or arrays, or dropping arrays."""
    with np.load(src, allow_pickle=False) as npz:
        arrays = {k: npz[k] for k in npz.files if k not in drop}
    if meta is not None:
        arrays["meta"] = np.array(meta)
    arrays.update({k.replace("__", "/"): v for k, v in replace.items()})
    np.savez(dst, **arrays)
    return dst


NOT_RESULTS = "not a handpinch results file (.npz written by handpinch evaluate --out)"


def test_load_rejects_malformed_files_with_our_message(case1_eval, tmp_path):
    good = case1_eval.save(tmp_path / "good.npz")
    with np.load(good, allow_pickle=False) as npz:
        meta = json.loads(str(npz["meta"]))
    no_pinches = {k: v for k, v in meta.items() if k != "pinches"}
    no_joints = json.loads(json.dumps(meta))
    del no_joints["pinches"]["alignment"]["digits"]["index"]["joints"]
    text = tmp_path / "text.npz"
    text.write_text("a,b\n1,2\n")
    npy = tmp_path / "bare.npz"
    with npy.open("wb") as f:
        np.save(f, np.zeros(3))
    cases = {
        "text file": (text, ""),
        "bare .npy": (npy, ""),
        "meta a JSON list": (_rewrite(good, tmp_path / "a.npz", meta="[1, 2]"), "'meta' must be dict"),
        "meta not JSON": (_rewrite(good, tmp_path / "b.npz", meta="{oops"), "'meta' is not valid JSON"),
        "meta without pinches": (_rewrite(good, tmp_path / "c.npz", meta=json.dumps(no_pinches)),
                                 "'meta.pinches' is missing"),
        "digit without joints": (_rewrite(good, tmp_path / "d.npz", meta=json.dumps(no_joints)),
                                 "'meta.pinches.alignment.digits.index.joints' is missing"),
        "no meta": (_rewrite(good, tmp_path / "e.npz", drop=("meta",)), "no 'meta' entry"),
        "missing mask": (_rewrite(good, tmp_path / "f.npz", drop=("alignment/index/mask",)),
                         "missing array 'alignment/index/mask'"),
        "mask not bool": (_rewrite(good, tmp_path / "g.npz", alignment__index__mask=np.zeros(594)),
                          "array 'alignment/index/mask' must be bool of shape (594,)"),
        "grid of text": (_rewrite(good, tmp_path / "h.npz", alignment__index__grid__0=np.array(["a"])),
                         "array 'alignment/index/grid/0' must be a 1-D float array"),
        "object array": (_rewrite(good, tmp_path / "i.npz", alignment__index__mask=np.array([None, 1])), ""),
    }
    for case, (path, detail) in cases.items():
        with pytest.raises(HandpinchError) as info:
            Evaluation.load(path)
        message = str(info.value)
        assert message.startswith(f"{path}: {NOT_RESULTS}"), (case, message)
        assert detail in message, (case, message)
        assert "pickle" not in message, (case, message)
    with pytest.raises(HandpinchError, match="no such results file"):
        Evaluation.load(tmp_path / "missing.npz")


def test_check_hand_accepts_the_hand_it_was_computed_for(case1, case1_eval, tmp_path):
    case1_eval.check_hand(case1)
    back = Evaluation.load(case1_eval.save(tmp_path / "r.npz"))
    back.check_hand(case1)
    assert back.source == tmp_path / "r.npz"


def test_check_hand_refuses_another_hand(case1, case1_eval, tmp_path):
    from dataclasses import replace

    other = replace(case1, name="x", hand_length=0.19)
    with pytest.raises(HandpinchError) as info:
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
    path = case1_eval.save(tmp_path / "r.npz")
    with pytest.raises(HandpinchError, match=f"^{re.escape(str(path))}: results were computed for hand 'case1'"):
        Evaluation.load(path).check_hand(other)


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

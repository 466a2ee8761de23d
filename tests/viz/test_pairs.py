"""Example postures: each is a pair the detector accepts, posed on the hand."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from viz_coarse import EPS, LATERAL_SAMPLES, LATERAL_SPANS, TIP_SPANS

from handpinch.errors import NotFoundError
from handpinch.kinematics import sample_digit
from handpinch.viz import pinch_example
from reference.alignment import detect_alignment_reference
from reference.lateral import detect_lateral_reference
from reference.tip import detect_tip_reference


def _posed_tips(hand, example):
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, example.q)
    inv = np.linalg.inv(hand.world_from_hand)
    out = {}
    for digit in (example.reference, example.partner):
        p = data.oMf[hand.frame_id(hand.digit(digit).tip)].translation
        out[digit] = inv[:3, :3] @ p + inv[:3, 3]
    return out


def test_alignment_example_is_an_aligned_pair(hand, evaluation):
    ex = pinch_example(hand, evaluation, "alignment", "middle")
    r = evaluation.pinches["alignment"]
    ts = sample_digit(hand, "thumb", r.digits["thumb"].grid)
    ms = sample_digit(hand, "middle", r.digits["middle"].grid)
    t, j = ex.reference_index, ex.partner_index
    single = detect_alignment_reference(ts.distal[[t]], ts.tip[[t]], {"middle": (ms.distal[[j]], ms.tip[[j]])},
                                        eps=EPS["alignment"])
    assert single.reference_mask[0] and single.partner_masks["middle"][0]
    tips = _posed_tips(hand, ex)  # q poses both digits
    np.testing.assert_allclose(tips["thumb"], ex.reference_tip_hand, atol=1e-9)
    np.testing.assert_allclose(tips["middle"], ex.partner_tip_hand, atol=1e-9)


def test_tip_example_is_a_pair_at_the_span(hand, evaluation):
    r = evaluation.pinches["tip"]
    finger = next(f for f in hand.fingers if r.digits[f].by_span[1].any())
    ex = pinch_example(hand, evaluation, "tip", finger, float(TIP_SPANS[1]))
    assert ex.span_hl == pytest.approx(TIP_SPANS[1]) and ex.name == f"tip_{finger}_span_{TIP_SPANS[1]:g}"
    tips = _posed_tips(hand, ex)
    assert abs(np.linalg.norm(tips["thumb"] - tips[finger]) - TIP_SPANS[1]) < EPS["tip"]
    ts = sample_digit(hand, "thumb", r.digits["thumb"].grid)
    fs = sample_digit(hand, finger, r.digits[finger].grid)
    t, j = ex.reference_index, ex.partner_index
    single = detect_tip_reference(ts.distal[[t]], ts.tip[[t]], {finger: (fs.distal[[j]], fs.tip[[j]])},
                                  spans=TIP_SPANS[1:2], eps=EPS["tip"])
    assert single.thumb[finger][0, 0] and single.finger[finger][0, 0]


def test_lateral_example_is_a_pair_at_the_span(hand, evaluation):
    r = evaluation.pinches["lateral"]
    s = int(np.argmax(r.digits["index"].by_span.sum(axis=1)))
    ex = pinch_example(hand, evaluation, "lateral", "index")  # default span: the most detections
    assert ex.span_hl == pytest.approx(LATERAL_SPANS[s])
    ts = sample_digit(hand, "thumb", r.digits["thumb"].grid)
    ix = sample_digit(hand, "index", r.digits["index"].grid)
    t, j = ex.reference_index, ex.partner_index
    single = detect_lateral_reference(ts.distal[[t]], ts.tip[[t]], ix.phalanx_points()[[j]],
                                      spans=LATERAL_SPANS[s:s + 1], eps=EPS["lateral"], samples=LATERAL_SAMPLES)
    assert single.thumb.any() and single.index.any()


def test_example_errors_name_the_valid_choices(hand, evaluation):
    with pytest.raises(NotFoundError, match="index, little, middle, ring"):
        pinch_example(hand, evaluation, "tip", "pinky")
    with pytest.raises(NotFoundError, match="0.2, 0.4, 0.6"):
        pinch_example(hand, evaluation, "tip", "index", 0.33)
    with pytest.raises(NotFoundError, match="no_thumb"):
        pinch_example(hand, evaluation, "no_thumb")

"""The posture browser's pairs: each one the detector accepts, spread over the detected set."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest
from viz_coarse import EPS, LATERAL_SAMPLES, LATERAL_SPANS, TIP_SPANS

from handpinch.errors import NotFoundError, OptionError
from handpinch.kinematics import sample_digit
from handpinch.viz import farthest_points, posture_set
from reference.alignment import detect_alignment_reference
from reference.lateral import detect_lateral_reference
from reference.tip import detect_tip_reference


def _posed_tips(hand, q, digits):
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, q)
    inv = np.linalg.inv(hand.world_from_hand)
    return {d: inv[:3, :3] @ data.oMf[hand.frame_id(hand.digit(d).tip)].translation + inv[:3, 3] for d in digits}


def test_farthest_points_start_typical_and_spread_wider_than_the_first_rows():
    rng = np.random.default_rng(3)
    # A dense clump listed first and a sparse spread after it: the first rows are all clumped.
    pts = np.concatenate([rng.normal(0, 0.01, (500, 2)), rng.uniform(-1, 1, (60, 2))])
    picked = farthest_points(pts, 12)
    assert len(set(picked.tolist())) == 12
    assert picked[0] == int(np.argmin(np.linalg.norm(pts - pts.mean(axis=0), axis=1)))

    def min_gap(rows):
        d = np.linalg.norm(pts[rows][:, None] - pts[rows][None], axis=-1)
        return d[np.triu_indices(len(rows), 1)].min()

    assert min_gap(picked) > 10 * min_gap(np.arange(12))
    assert farthest_points(np.zeros((5, 3)), 4).tolist() == [0]  # repeats are not picked twice
    assert farthest_points(pts, 0).size == 0


def test_tip_postures_are_detected_pairs_at_their_span(hand, evaluation):
    postures = posture_set(hand, evaluation, "tip", n=15)
    assert len(postures) == 15
    assert len({p.partner for p in postures}) > 1 and len({p.span_hl for p in postures}) > 1
    assert len({(p.reference_index, p.partner_index) for p in postures}) == 15
    r = evaluation.pinches["tip"]
    ts = sample_digit(hand, "thumb", r.digits["thumb"].grid)
    for p in postures:
        fs = sample_digit(hand, p.partner, r.digits[p.partner].grid)
        t, j, s = p.reference_index, p.partner_index, int(np.flatnonzero(np.isclose(TIP_SPANS, p.span_hl))[0])
        single = detect_tip_reference(ts.distal[[t]], ts.tip[[t]], {p.partner: (fs.distal[[j]], fs.tip[[j]])},
                                      spans=TIP_SPANS[s:s + 1], eps=EPS["tip"])
        assert single.thumb[p.partner][0, 0] and single.finger[p.partner][0, 0]
        tips = _posed_tips(hand, p.q, ("thumb", p.partner))  # q poses both digits at the pair
        np.testing.assert_allclose(tips["thumb"], p.contact[0], atol=1e-9)
        np.testing.assert_allclose(tips[p.partner], p.contact[1], atol=1e-9)
        np.testing.assert_allclose(p.partner_phalanx[1], p.contact[1], atol=1e-12)
        assert list(p.partner_joints) == list(r.digits[p.partner].grid.joints)
        np.testing.assert_allclose(list(p.reference_joints.values()), r.digits["thumb"].grid.angles(t))


def test_one_partner_and_span_and_the_errors(hand, evaluation):
    postures = posture_set(hand, evaluation, "tip", "middle", float(TIP_SPANS[1]), n=6)
    assert {p.partner for p in postures} == {"middle"} and {p.span_hl for p in postures} == {TIP_SPANS[1]}
    assert "middle" in postures[0].title() and "span 0.4 HL" in postures[0].title()
    with pytest.raises(NotFoundError, match="index, little, middle, ring"):
        posture_set(hand, evaluation, "tip", "pinky")
    with pytest.raises(NotFoundError, match="0.2, 0.4, 0.6"):
        posture_set(hand, evaluation, "tip", "index", 0.33)
    with pytest.raises(OptionError, match="postures"):
        posture_set(hand, evaluation, "tip", n=0)


def test_lateral_postures_touch_the_named_index_phalanx(hand, evaluation):
    postures = posture_set(hand, evaluation, "lateral", n=8)
    r = evaluation.pinches["lateral"]
    ts = sample_digit(hand, "thumb", r.digits["thumb"].grid)
    ix = sample_digit(hand, "index", r.digits["index"].grid)
    assert len({p.segment for p in postures}) > 1
    for p in postures:
        t, j, s = p.reference_index, p.partner_index, int(np.flatnonzero(np.isclose(LATERAL_SPANS, p.span_hl))[0])
        single = detect_lateral_reference(ts.distal[[t]], ts.tip[[t]], ix.phalanx_points()[[j]],
                                          spans=LATERAL_SPANS[s:s + 1], eps=EPS["lateral"], samples=LATERAL_SAMPLES)
        assert single.thumb[0, :, 0][p.segment]  # the detector names the same phalanx
        a, b = p.partner_phalanx
        np.testing.assert_allclose(a, ix.phalanx_points()[j, p.segment], atol=1e-12)
        # The contact point lies on that phalanx, at about the span from the thumb tip.
        u = np.dot(p.contact[1] - a, b - a) / np.dot(b - a, b - a)
        assert -1e-9 <= u <= 1 + 1e-9
        np.testing.assert_allclose(p.contact[1], a + u * (b - a), atol=1e-9)


def test_alignment_postures_are_aligned_pairs(hand, evaluation):
    postures = posture_set(hand, evaluation, "alignment", n=10)
    r = evaluation.pinches["alignment"]
    ts = sample_digit(hand, "thumb", r.digits["thumb"].grid)
    for p in postures:
        fs = sample_digit(hand, p.partner, r.digits[p.partner].grid)
        t, j = p.reference_index, p.partner_index
        single = detect_alignment_reference(ts.distal[[t]], ts.tip[[t]], {p.partner: (fs.distal[[j]], fs.tip[[j]])},
                                            eps=EPS["alignment"])
        assert single.reference_mask[0] and p.span_hl is None and p.segment is None
        np.testing.assert_allclose(p.reference_phalanx, [ts.distal[t], ts.tip[t]], atol=1e-12)

"""The viewer on results of the converged measure: clouds over the sample sets, postures and
examples that are the stored proofs (a sample and its partner_q), ratios with their error bars."""

from __future__ import annotations

import html
import re
import sys
from importlib.util import find_spec

import numpy as np
import pinocchio as pin
import pytest
from viz_coarse import CHROMIUM

from handpinch.cli import main as cli_main
from handpinch.evaluate import evaluate
from handpinch.kinematics import frame_positions
from handpinch.results import DigitResult, Evaluation, PinchResult
from handpinch.viz import hand_viewer, pinch_example, posture_set
from handpinch.viz.layers import detection_layers
from handpinch.viz.proven import nearest_segment, proven_pairs

pytest.importorskip("meshcat")


@pytest.fixture(scope="module")
def converged(case1):
    return evaluate(case1, pinches=["alignment"], measure="converged", samples=128, step_deg=30.0)


def _joint_values(hand, q, names):
    """The values of joints ``names`` in the full configuration ``q``, read from Pinocchio's model."""
    out = []
    for name in names:
        joint = hand.model.joints[hand.model.getJointId(name)]
        v = q[joint.idx_q:joint.idx_q + joint.nq]
        out.append(float(np.arctan2(v[1], v[0])) if joint.nq == 2 else float(v[0]))
    return np.array(out)


def _stored_pair(result, reference, partner, ref_index, part_index):
    """The pair the results store for a posture: the sample and the partner_q proving it."""
    ref, part = result.digits[reference], result.digits[partner]
    if ref_index is not None:
        assert part_index is None
        return ref.samples[ref_index], ref.partner_q[partner][ref_index]
    return part.partner_q[reference][part_index], part.samples[part_index]


def _world_to_hand(hand, p):
    inv = np.linalg.inv(hand.world_from_hand)
    return inv[:3, :3] @ p + inv[:3, 3]


def test_postures_are_the_samples_and_their_stored_partners(case1, converged):
    hand, result = case1, converged.pinches["alignment"]
    postures = posture_set(hand, converged, "alignment", n=12)
    assert len(postures) == 12 and len({p.partner for p in postures}) > 1
    assert len({(p.partner, p.reference_index, p.partner_index) for p in postures}) == 12
    sides = {p.reference_index is None for p in postures}
    assert sides == {True, False}  # the thumb's proofs and the fingers' proofs both take part
    data = hand.model.createData()
    for p in postures:
        want_ref, want_part = _stored_pair(result, "thumb", p.partner, p.reference_index, p.partner_index)
        assert np.isfinite(want_part).all() and np.isfinite(want_ref).all()
        ref_joints, part_joints = hand.digit("thumb").joints, hand.digit(p.partner).joints
        # The pose itself (the full configuration drawn) holds both stored configurations.
        np.testing.assert_allclose(_joint_values(hand, p.q, ref_joints), want_ref, atol=1e-12)
        np.testing.assert_allclose(_joint_values(hand, p.q, part_joints), want_part, atol=1e-12)
        np.testing.assert_allclose(list(p.reference_joints.values()), want_ref, atol=0)
        np.testing.assert_allclose(list(p.partner_joints.values()), want_part, atol=0)
        assert "sample #" in p.title() and "(solved)" in p.title() and p.measure == "converged"
        # Pinocchio agrees the pair is aligned: distal phalanges parallel, contact points the tips.
        pin.framesForwardKinematics(hand.model, data, p.q)
        ends = {}
        for digit in ("thumb", p.partner):
            d = hand.digit(digit)
            ends[digit] = [_world_to_hand(hand, data.oMf[hand.frame_id(f)].translation) for f in (d.distal, d.tip)]
        v = [(b - a) / np.linalg.norm(b - a) for a, b in ends.values()]
        assert 1.0 - abs(float(np.dot(v[0], v[1]))) < 1e-8
        np.testing.assert_allclose(p.contact[0], ends["thumb"][1], atol=1e-9)
        np.testing.assert_allclose(p.contact[1], ends[p.partner][1], atol=1e-9)


def test_postures_spread_over_both_fingertips(case1, converged):
    postures = posture_set(case1, converged, "alignment", partner="index", n=8)
    assert {p.partner for p in postures} == {"index"}
    tips = np.array([np.concatenate(p.contact) for p in postures]) / case1.hand_length
    result = converged.pinches["alignment"]
    ref, part = result.digits["thumb"], result.digits["index"]
    pairs = proven_pairs(result, "thumb", "index", None, ref.by_partner["index"], part.mask)
    assert pairs.size == ref.by_partner["index"].sum() + part.mask.sum()
    every = np.column_stack([
        frame_positions(case1, "thumb", pairs.ref_q, [case1.digit("thumb").tip])[case1.digit("thumb").tip],
        frame_positions(case1, "index", pairs.part_q, [case1.digit("index").tip])[case1.digit("index").tip],
    ]) / case1.hand_length

    def min_gap(x):
        d = np.linalg.norm(x[:, None] - x[None], axis=-1)
        return d[np.triu_indices(len(x), 1)].min()

    # Farthest-point picks sit further apart than the first proofs in sample order.
    assert min_gap(tips) > min_gap(every[:8])


def test_example_is_the_closest_stored_proof(case1, converged):
    result = converged.pinches["alignment"]
    e = pinch_example(case1, converged, "alignment", "middle")
    want_ref, want_part = _stored_pair(result, "thumb", "middle", e.reference_index, e.partner_index)
    np.testing.assert_allclose(_joint_values(case1, e.q, case1.digit("thumb").joints), want_ref, atol=1e-12)
    np.testing.assert_allclose(_joint_values(case1, e.q, case1.digit("middle").joints), want_part, atol=1e-12)
    ref, part = result.digits["thumb"], result.digits["middle"]
    pairs = proven_pairs(result, "thumb", "middle", None, ref.by_partner["middle"], part.mask)
    t = frame_positions(case1, "thumb", pairs.ref_q, [case1.digit("thumb").tip])[case1.digit("thumb").tip]
    f = frame_positions(case1, "middle", pairs.part_q, [case1.digit("middle").tip])[case1.digit("middle").tip]
    gap = float(np.linalg.norm(e.partner_tip_hand - e.reference_tip_hand))
    assert gap == pytest.approx(np.linalg.norm(f - t, axis=1).min(), abs=1e-12)


def test_clouds_are_over_the_sample_sets(case1, converged):
    layers = detection_layers(case1, converged, max_points=10_000, visible={"alignment": True})
    index = converged.pinches["alignment"].digits["index"]
    (cloud,) = [x for x in layers if x.path.endswith("/alignment/index/all")]
    assert cloud.total == index.detected
    tip = case1.digit("index").tip
    want = frame_positions(case1, "index", index.samples[index.mask], [tip])[tip]
    t = case1.world_from_hand
    np.testing.assert_allclose(cloud.points_world, want @ t[:3, :3].T + t[:3, 3], atol=1e-12)


def test_legend_gives_ratio_stderr_and_bounds(case1, converged):
    legend = hand_viewer(case1, converged, max_points=500).legend_html()
    thumb = converged.pinches["alignment"].digits["thumb"]
    assert 0 < thumb.ratio < thumb.ratio_high and thumb.stderr > 0  # bounds apart, an error bar
    shown = re.search(r"thumb converged <b>([\d.]+) ± ([\d.]+) % \[([\d.]+), ([\d.]+)\]</b>", html.unescape(legend))
    assert shown is not None
    ratio, err, low, high = map(float, shown.groups())
    assert ratio == pytest.approx(100 * thumb.ratio, abs=0.05) and low == ratio
    assert err == pytest.approx(100 * thumb.stderr, abs=0.05)
    assert high == pytest.approx(100 * thumb.ratio_high, abs=0.05)
    assert "converged measure: 128 Sobol samples per digit" in legend
    assert "paper" not in legend.replace("paper measure", "")  # no paper ratio: never confused


def _spanned(result: PinchResult, spans: np.ndarray) -> PinchResult:
    """The alignment proofs laid out as a per-span result (tip pinch's shapes), each proof kept at
    one span only, so the viewer's span handling can be checked against what is stored."""
    thumb, index = result.digits["thumb"], result.digits["index"]
    s_of = np.arange(thumb.evaluated) % len(spans)

    def per_span(q, mask):
        out = np.full((len(spans), *q.shape), np.nan)
        by_span = np.zeros((len(spans), q.shape[0]), dtype=bool)
        for s in range(len(spans)):
            keep = mask & (s_of[: q.shape[0]] == s)
            out[s, keep], by_span[s] = q[keep], keep
        return out, by_span

    tq, tb = per_span(thumb.partner_q["index"], thumb.by_partner["index"])
    iq, ib = per_span(index.partner_q["thumb"], index.mask)
    digits = {"thumb": DigitResult("thumb", thumb.grid, tb.any(axis=0), thumb.evaluated, {"index": tb.any(axis=0)},
                                   by_span=tb, samples=thumb.samples, replicate=thumb.replicate,
                                   partner_q={"index": tq}),
              "index": DigitResult("index", index.grid, ib.any(axis=0), index.evaluated, {"thumb": ib.any(axis=0)},
                                   by_span=ib, samples=index.samples, replicate=index.replicate,
                                   partner_q={"thumb": iq})}
    return PinchResult("tip", {"eps_hl": 1e-5}, digits, spans=spans, measure="converged")


def test_span_postures_take_partner_q_of_their_span(case1, converged):
    spans = np.array([0.2, 0.4])
    tip = _spanned(converged.pinches["alignment"], spans)
    ev = Evaluation(case1.name, converged.hand_info, converged.settings, {"tip": tip})
    postures = posture_set(case1, ev, "tip", n=10)
    assert {p.span_hl for p in postures} == {0.2, 0.4}
    for p in postures:
        s = int(np.flatnonzero(spans == p.span_hl)[0])
        ref, part = tip.digits["thumb"], tip.digits["index"]
        if p.reference_index is not None:
            want = ref.samples[p.reference_index], ref.partner_q["index"][s, p.reference_index]
        else:
            want = part.partner_q["thumb"][s, p.partner_index], part.samples[p.partner_index]
        np.testing.assert_allclose(list(p.reference_joints.values()), want[0], atol=0)
        np.testing.assert_allclose(list(p.partner_joints.values()), want[1], atol=0)
    e = pinch_example(case1, ev, "tip", "index", 0.4)
    assert e.span_hl == 0.4 and e.measure == "converged"


def test_nearest_segment_is_the_one_at_the_span():
    points = np.array([[0.0, 0, 0], [1.0, 0, 0], [2.0, 0, 0], [3.0, 0, 0]])
    tip = np.array([1.5, 0.3, 0.0])  # 0.3 from segment 1, farther from the others
    assert nearest_segment(tip, points, 0.3) == 1
    assert nearest_segment(np.array([0.0, -0.5, 0.0]), points, 0.5) == 0


def test_view_without_results_evaluates_the_hand(tmp_path, capsys):
    out = tmp_path / "case1.html"
    assert cli_main(["view", "case1", "--samples", "64", "--max-points", "500", "--static", str(out)]) == 0
    err = capsys.readouterr().err
    page = out.read_text(encoding="utf-8")
    legend = html.unescape(page)
    assert re.search(r"thumb converged <b>[\d.]+ ± [\d.]+ % \[[\d.]+, [\d.]+\]</b> \(\d+ of 64\)", legend)
    assert "converged measure: 64 Sobol samples per digit" in legend
    assert "/handpinch/detections/alignment/" in page and "/handpinch/postures/alignment_" in page
    if find_spec("handpinch.measure.tip") is None:  # a pinch without its search: left out, said once
        assert err.count("tip pinch left out") == 1
    else:
        assert "/handpinch/detections/tip/" in page
    # Self-contained: nothing is loaded from elsewhere.
    assert re.findall(r"""(?:src|href)\s*=\s*["']?(?:https?:)?//""", page) == []
    if CHROMIUM is not None:
        from test_browser import _chromium, _page_requests

        netlog = tmp_path / "net.json"
        img = _chromium(out.resolve().as_uri(), tmp_path / "shot.png", netlog)
        assert _page_requests(netlog) == [] and img.std() > 0.05


def test_view_samples_default_and_refusals(tmp_path, capsys, monkeypatch):
    from handpinch.cli import view

    seen = []
    monkeypatch.setattr(sys.modules["handpinch.evaluate"], "evaluate",
                        lambda hand, **kw: seen.append(kw) or evaluate(hand, pinches=["no_thumb"], measure="converged",
                                                                         samples=16, step_deg=30.0))
    assert cli_main(["view", "case1", "--quiet", "--static", str(tmp_path / "a.html")]) == 0
    assert seen[-1]["samples"] == view.VIEW_SAMPLES and seen[-1]["measure"] == "converged"
    assert "alignment" in seen[-1]["pinches"]
    assert cli_main(["view", "case1", "--measure", "paper", "--samples", "64", "--static", str(tmp_path / "b.html")]) == 2
    assert "--samples: applies to --measure converged" in capsys.readouterr().err
    assert cli_main(["view", "case1", "--seed", "3", "--angle-tol", "1e-3", "--contact-tol", "1e-6",
                     "--quiet", "--static", str(tmp_path / "c.html")]) == 0
    assert seen[-1]["seed"] == 3 and seen[-1]["contact_tol"] == 1e-6
    assert seen[-1]["angle_tol"] == pytest.approx(np.radians(1e-3))

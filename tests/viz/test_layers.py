"""Point layers: fingertip clouds in the world frame, one layer per pinch, digit and span."""

from __future__ import annotations

from dataclasses import replace

import numpy as np
import pinocchio as pin
import pytest
from viz_coarse import STEP_DEG, TIP_SPANS

from handpinch import JointGrid, load_hand
from handpinch.errors import HandpinchError
from handpinch.kinematics import configuration
from handpinch.viz import subsample
from handpinch.viz.layers import DIGIT_COLOURS, detection_layers, reachable_layers, span_colour


def test_subsample_caps_without_repeats_and_is_reproducible():
    pts = np.arange(3000.0).reshape(1000, 3)
    a, b = subsample(pts, 100), subsample(pts, 100)
    assert a.shape == (100, 3) and np.array_equal(a, b)
    assert len(np.unique(a[:, 0])) == 100
    assert subsample(pts, 5000) is pts
    with pytest.raises(ValueError):
        subsample(pts, 0)


def test_reachable_clouds_are_fingertips_in_the_world_frame(hand):
    # A hand frame that is not the world frame: the clouds must still sit on Pinocchio's tips.
    rot = pin.utils.rpyToMatrix(0.3, -0.5, 1.1)
    placement = np.eye(4)
    placement[:3, :3], placement[:3, 3] = rot, [0.2, -0.1, 0.4]
    moved = replace(hand, world_from_hand=placement)
    grid = JointGrid.for_digit(moved.digit("index"), step_deg=STEP_DEG)
    (layer,) = [x for x in reachable_layers(moved, {"index": grid}, max_points=10**6) if x.path.endswith("/index")]
    assert layer.path == "/handpinch/reachable/index" and layer.total == grid.size == layer.shown
    data = moved.model.createData()
    for i in (0, grid.size // 3, grid.size - 1):
        q = configuration(moved, "index", grid.angles(i))
        pin.framesForwardKinematics(moved.model, data, q)
        np.testing.assert_allclose(layer.points_world[i], data.oMf[moved.frame_id("index_tip")].translation,
                                   atol=1e-9)
    capped = reachable_layers(moved, {"index": grid}, max_points=50)
    assert all(x.shown <= 50 for x in capped) and any(x.total > x.shown for x in capped)


def test_detection_layers_one_path_per_pinch_digit_and_span(hand, evaluation):
    layers = {x.path: x for x in detection_layers(hand, evaluation, visible={"tip": True})}
    tip = evaluation.pinches["tip"]
    for f in hand.fingers:
        for s, span in enumerate(TIP_SPANS):
            count = int(tip.digits[f].by_span[s].sum())
            path = f"/handpinch/detections/tip/{f}/span_{span:g}"
            assert (layers[path].total if count else 0) == count
            if count:
                assert layers[path].visible
    al = evaluation.pinches["alignment"]
    for f in hand.fingers:
        assert layers[f"/handpinch/detections/alignment/{f}/all"].total == al.digits[f].detected
        assert layers[f"/handpinch/detections/alignment/{f}/all"].colour == DIGIT_COLOURS[f]
        with_f = layers.get(f"/handpinch/detections/alignment/thumb/with_{f}")
        assert (with_f.total if with_f else 0) == int(al.digits["thumb"].by_partner[f].sum())
        assert not layers[f"/handpinch/detections/alignment/{f}/all"].visible
    assert any(p.startswith("/handpinch/detections/lateral/index/span_") for p in layers)
    # Distinct colours: per finger for alignment, per span for tip.
    assert len({DIGIT_COLOURS[f] for f in hand.digits}) == len(hand.digits)
    span_colours = {x.colour for p, x in layers.items() if p.startswith("/handpinch/detections/tip/index/")}
    assert len(span_colours) == len([p for p in layers if p.startswith("/handpinch/detections/tip/index/")])


def test_results_of_another_hand_are_refused(evaluation):
    other = load_hand("case1")  # 3-DoF fingers: the grids do not fit
    with pytest.raises(HandpinchError, match="another hand"):
        detection_layers(other, evaluation)


def test_span_colours_follow_matplotlibs_plasma_and_brighten_with_the_span():
    colormaps = pytest.importorskip("matplotlib").colormaps
    ts = np.linspace(0.0, 1.0, 41)
    ours = np.array([span_colour(t, 1.0) for t in ts])
    theirs = np.array([colormaps["plasma"](0.05 + 0.85 * t)[:3] for t in ts])
    assert np.abs(ours - theirs).max() < 0.02
    assert np.all(np.diff(ours.sum(axis=1)) > 0)  # short spans dark, long spans bright
    assert span_colour(5.0, 1.0) == span_colour(1.0, 1.0) and span_colour(0.3, 0.0) == span_colour(0.0, 1.0)

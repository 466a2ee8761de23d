"""load_hand and build_hand on small models: detection rules, spec overrides, couplings, errors."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from handpinch.errors import FrameNotFound, ModelError, NotFoundError, SpecError
from handpinch.kinematics import sample_digit
from handpinch.load import build_hand, load_hand
from handpinch.spec import DigitSpec, HandSpec
from hands_catalog import MODELS, SPECS

MINI = MODELS / "mini_hand.urdf"


def test_mini_hand_detected_from_geometry_alone():
    """No digit names: the thumb is the chain pointing elsewhere, the index is next to it."""
    hand = load_hand(MINI)
    assert list(hand.digits) == ["thumb", "index", "middle", "ring"]
    assert hand.digit("thumb").joints == ("j6", "j7")
    assert hand.digit("index").joints == ("j0", "j1")
    assert hand.digit("ring").joints == ("j4", "j5")
    # Flexion about +y moves +z tips toward +x: that is the palm side x_o.
    np.testing.assert_allclose(hand.world_from_hand[:3, :3], np.eye(3), atol=1e-9)
    np.testing.assert_allclose(hand.world_from_hand[:3, 3], [0, 0.03, 0.02])  # thumb base
    # Tip from the distal box: joint at z = 0.12, box reaching 0.03 beyond it.
    tip = sample_digit(hand, "index", resolution="res1").tip[0]
    np.testing.assert_allclose(tip, [0.0, -0.01, 0.13], atol=1e-9)
    assert hand.hand_length == pytest.approx(0.13)
    assert hand.span_m(0.5) == pytest.approx(0.065) and hand.span_hl(0.065, "m") == pytest.approx(0.5)


def test_spec_overrides_digits_tips_ranges_and_length():
    hand = load_hand(MINI, spec=SPECS / "mini_override.yaml")
    assert list(hand.digits) == ["thumb", "index", "middle"]  # a missing digit is simply absent
    assert hand.name == "mini" and hand.hand_length == 0.2
    index = hand.digit("index")
    assert index.tip == "index_pad" and index.upper[1] == 1.0
    tip = sample_digit(hand, "index", resolution="res1").tip[0]
    np.testing.assert_allclose(tip + hand.world_from_hand[:3, 3], [0, 0.02, 0.145], atol=1e-9)


def test_continuous_joint_needs_a_range_from_the_spec(tmp_path):
    model = MODELS / "continuous.urdf"
    with pytest.raises(SpecError, match="j1") as info:
        load_hand(model)
    assert info.value.key == "digits.index.ranges.j1" and info.value.path == str(model)
    spec = tmp_path / "s.yaml"
    spec.write_text("ranges:\n  j1: [0.0, 1.2]\n")
    hand = load_hand(model, spec=spec)
    assert hand.digit("index").upper[1] == 1.2
    assert sample_digit(hand, "index", resolution="res1").size > 0


def test_coupling_from_spec_removes_a_grid_axis(tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text("couplings:\n  j1: {follows: j0, multiplier: 0.5, offset: 0.1}\n"
                    "digits:\n  thumb: {}\n  index: {tip: {parent: l1, xyz: [0, 0, 0.03]}}\n")
    hand = load_hand(MINI, spec=spec)
    index = hand.digit("index")
    assert index.joints == ("j0",) and len(index.chain) == 2
    s = sample_digit(hand, "index", resolution="res1")
    # At j0 = q, the distal joint is at 0.5 q + 0.1: check one configuration by hand.
    q = s.grid.values[0][-1]
    a, b = q, q + 0.5 * q + 0.1
    expected = np.array([0.04 * np.sin(a) + 0.03 * np.sin(b), 0.02, 0.08 + 0.04 * np.cos(a) + 0.03 * np.cos(b)])
    np.testing.assert_allclose(s.tip[-1] + hand.world_from_hand[:3, 3], expected, atol=1e-9)


def test_spec_with_unknown_coupling_joint(tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text("couplings:\n  j1: {follows: ghost}\n")
    with pytest.raises(NotFoundError, match="ghost") as info:
        load_hand(MINI, spec=spec)
    assert (info.value.kind, info.value.name) == ("joint", "ghost") and "j0" in info.value.valid


def test_spec_hand_frame_by_rotation(tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text("hand_frame:\n  rotation: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\n  origin: [0, 0, 0]\n")
    hand = load_hand(MINI, spec=spec)
    np.testing.assert_allclose(hand.world_from_hand, np.eye(4))
    assert hand.hand_length == pytest.approx(0.15)


def test_xacro_source(tmp_path):
    xacro = tmp_path / "hand.xacro"
    text = MINI.read_text().replace('<robot name="mini_hand">',
                                    '<robot name="mini_hand" xmlns:xacro="http://www.ros.org/wiki/xacro">'
                                    '<xacro:arg name="reach" default="0.04"/>')
    text = text.replace('xyz="0 0 0.04"', 'xyz="0 0 $(arg reach)"')
    xacro.write_text(text)
    hand = load_hand(xacro, xacro_args={"reach": "0.05"})
    assert hand.hand_length == pytest.approx(0.14)


def test_paper_case_unchanged(case1):
    assert list(case1.digits) == ["thumb", "index", "middle", "ring", "little"]
    assert case1.hand_length == 1.0
    np.testing.assert_allclose(case1.world_from_hand, np.eye(4))


def test_spec_names_a_missing_joint():
    with pytest.raises(NotFoundError, match="no joint 'no_such_joint'") as info:
        load_hand(MINI, spec=SPECS / "missing_joint.yaml")
    assert (info.value.kind, info.value.name) == ("joint", "no_such_joint")
    assert "digits.index.joints" in info.value.where


@pytest.mark.parametrize(("text", "name", "key"), [
    ("digits:\n  thumb: {joints: [j6, j7]}\n  index: {joints: [j0, j1], tip: nowhere}\n", "nowhere", "digits.index.tip"),
    ("digits:\n  thumb: {joints: [j6, j7]}\n  index: {joints: [j0, j1], tip: l1, distal: nope}\n",
     "nope", "digits.index.distal"),
    ("digits:\n  thumb: {joints: [j6, j7]}\n  index: {joints: [j0, j1], tip: l1, points: [j0, gone]}\n",
     "gone", "digits.index.points"),
    ("digits:\n  thumb: {joints: [j6, j7]}\n  index: {joints: [j0, j1], tip: {parent: l99, xyz: [0, 0, 1]}}\n",
     "l99", "digits.index.tip.parent"),
    ("hand_frame: palm\n", "palm", "hand_frame"),
])
def test_every_missing_frame_goes_through_one_lookup(text, name, key, tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text(text)
    with pytest.raises(FrameNotFound, match=f"no frame '{name}'") as info:
        load_hand(MINI, spec=spec)
    assert info.value.name == name and "base" in info.value.valid
    assert key in info.value.where and str(MINI) in info.value.where


@pytest.mark.parametrize(("text", "key", "match"), [
    ("digits:\n  thumb: {joints: [j6, j7]}\n  index: {joints: [j0, j3], tip: l1}\n",
     "digits.index.joints", "joint 'j3' is not on the chain"),
    ("hand_frame:\n  rotation: [[1, 0, 0], [0, 2, 0], [0, 0, 1]]\n", "hand_frame.rotation", "orthonormal matrix"),
    ("hand_frame:\n  rotation: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]\n  origin: [0, 0, 1]\n",
     "hand_length", "must be positive"),
])
def test_spec_errors_against_the_model_carry_the_key(text, key, match, tmp_path):
    spec = tmp_path / "s.yaml"
    spec.write_text(text)
    with pytest.raises(SpecError, match=match) as info:
        load_hand(MINI, spec=spec)
    assert info.value.key == key and info.value.path == str(MINI)


def test_build_hand_refuses_a_joint_that_is_not_1dof():
    model = pin.buildModelFromUrdf(str(MINI))
    model.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    spec = HandSpec(digits={"index": DigitSpec("index", ("ball",), "l1")}, name="m")
    with pytest.raises(SpecError, match="'ball' is not a 1-DoF") as info:
        build_hand(model, spec)
    assert info.value.key == "digits.index.joints"


def test_top_level_ranges_apply_in_build_hand():
    model = pin.buildModelFromUrdf(str(MINI))
    spec = HandSpec(digits={"index": DigitSpec("index", ("j1", "j0"), "l1")}, ranges={"j1": (0.1, 0.2)})
    d = build_hand(model, spec).digit("index")
    assert d.joints == ("j0", "j1")  # root to tip, whatever order the spec gives
    assert (d.lower[1], d.upper[1]) == (0.1, 0.2) and d.upper[0] == 1.5


def test_too_few_chains_is_a_model_error():
    with pytest.raises(ModelError, match="digit chain") as info:
        load_hand(MODELS / "one_chain.urdf")
    assert info.value.path == str(MODELS / "one_chain.urdf")


SAME_NAMES = """<mujoco model="same">
  <worldbody>
    <body name="palm">
      {digits}
    </body>
  </worldbody>
</mujoco>
"""
DIGIT = """<body name="{n}0" pos="{y} 0 0.05"><joint name="{n}0" axis="0 1 0" range="0 1.5"/>
        <geom type="capsule" size="0.005 0.02" pos="0 0 0.02"/>
        <body name="{n}1" pos="0 0 0.04"><joint name="{n}1" axis="0 1 0" range="0 1.5" pos="0 0 0.01"/>
          <geom type="box" size="0.005 0.005 0.015" pos="0 0 0.015"/></body></body>"""


def test_hand_length_is_measured_at_the_frame_sampled(tmp_path):
    """A body and its joint share a name but not a position: HL uses the tip that is sampled."""
    digits = "\n".join(DIGIT.format(n=n, y=y) for n, y in (("th", 0.03), ("a", 0.0), ("b", -0.02)))
    path = tmp_path / "same.xml"
    path.write_text(SAME_NAMES.format(digits=digits))
    spec = HandSpec(digits={n: DigitSpec(n, (f"{n}0", f"{n}1"), f"{n}1") for n in ("th", "a", "b")},
                    hand_rotation=((1.0, 0, 0), (0, 1.0, 0), (0, 0, 1.0)), hand_origin=(0.0, 0.0, 0.0))
    hand = load_hand(path, spec=spec)
    model = hand.model
    assert model.existFrame("a1", pin.BODY) and model.existFrame("a1", pin.JOINT)
    data = model.createData()
    pin.framesForwardKinematics(model, data, hand.q0)
    body = data.oMf[model.getFrameId("a1", pin.BODY)].translation
    joint = data.oMf[model.getFrameId("a1", pin.JOINT)].translation
    assert abs(body[2] - joint[2]) > 5e-3  # the two readings of the name differ
    assert hand.hand_length == pytest.approx(joint[2])
    tips = sample_digit(hand, "a", resolution="res1").tip
    assert hand.hand_length == pytest.approx(tips[0, 2])  # the grid starts at the zero posture

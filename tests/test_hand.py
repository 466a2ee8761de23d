"""load_hand on small models: detection rules, spec overrides, spec round trip, couplings."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from handpinch.errors import NotFoundError, SpecError
from handpinch.kinematics import sample_digit
from handpinch.load import load_hand
from handpinch.spec import read_spec, write_spec

HERE = Path(__file__).parent
MINI = HERE / "models" / "mini_hand.urdf"
SPECS = HERE / "specs"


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


def test_write_spec_round_trip(tmp_path):
    hand = load_hand(MINI)
    path = tmp_path / "mini.yaml"
    write_spec(hand, path)
    spec = read_spec(path)
    again = load_hand(MINI, spec=spec)
    assert list(again.digits) == list(hand.digits)
    for name, d in hand.digits.items():
        assert again.digit(name).joints == d.joints
        np.testing.assert_allclose(sample_digit(again, name).tip, sample_digit(hand, name).tip, atol=1e-6)
    np.testing.assert_allclose(again.world_from_hand, hand.world_from_hand, atol=1e-6)
    assert again.hand_length == pytest.approx(hand.hand_length)


def test_spec_listing_no_digits_is_refused_when_read(tmp_path):
    """``digits: {}`` is a spec error of its own, found when the spec is read, before any model."""
    path = tmp_path / "s.yaml"
    path.write_text("name: empty\ndigits: {}\n")
    with pytest.raises(SpecError, match="the spec lists no digits") as info:
        read_spec(path)
    assert str(path) in str(info.value)
    with pytest.raises(SpecError, match="the spec lists no digits"):
        load_hand(MINI, spec=path)


def test_spec_value_types_are_checked(tmp_path):
    """Names are strings, lists are lists: a bare string is not split into characters."""
    path = tmp_path / "s.yaml"
    for text, key in [("digits:\n  thumb: {joints: j6}\n", "digits.thumb.joints"),
                      ("digits:\n  thumb: {joints: 5}\n", "digits.thumb.joints"),
                      ("digits:\n  thumb: {points: 5}\n", "digits.thumb.points"),
                      ("hand_frame: {rotation: [1, 2, 3]}\n", "hand_frame.rotation row 1"),
                      ("hand_frame: {rotation: [[1, 0, 0], [0, 1, 0], [0, 0]]}\n", "hand_frame.rotation row 3"),
                      ("couplings: [1]\n", "couplings"),
                      ("name: [1]\n", "name"),
                      ("root: {a: 1}\n", "root")]:
        path.write_text(text)
        with pytest.raises(SpecError) as info:
            read_spec(path)
        assert str(info.value).startswith(f"{path}: {key} must be"), (text, str(info.value))
    path.write_text("name: mini\nroot: base\ndigits:\n  thumb: {joints: [j6, j7], points: [j6, j7, thumb_tip]}\n"
                    "hand_frame: {rotation: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}\n")
    spec = read_spec(path)
    assert spec.name == "mini" and spec.root == "base"
    assert spec.digits["thumb"].joints == ("j6", "j7")
    assert spec.digits["thumb"].points == ("j6", "j7", "thumb_tip")
    assert spec.hand_rotation == ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


def test_continuous_joint_needs_a_range_from_the_spec(tmp_path):
    model = HERE / "models" / "continuous.urdf"
    with pytest.raises(SpecError, match="j1"):
        load_hand(model)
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
    with pytest.raises(NotFoundError, match="ghost"):
        load_hand(MINI, spec=spec)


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


def test_paper_case_unchanged():
    hand = load_hand("case1")
    assert list(hand.digits) == ["thumb", "index", "middle", "ring", "little"]
    assert hand.hand_length == 1.0
    np.testing.assert_allclose(hand.world_from_hand, np.eye(4))

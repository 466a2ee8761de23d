"""Hand specs: reading YAML (types, keys), and the resolved spec of a loaded hand written back."""

from __future__ import annotations

import ast

import numpy as np
import pytest
import yaml

from handpinch.cli import main
from handpinch.errors import SpecError
from handpinch.evaluate import evaluate
from handpinch.kinematics import sample_digit
from handpinch.load import load_hand
from handpinch.spec import HandSpec, read_spec, spec_from_dict, spec_to_dict, write_spec
from hands_catalog import MODELS

MINI = MODELS / "mini_hand.urdf"


def _same_hand(a, b) -> None:
    """Two hands are the same: digits, joints, ranges, frames, hand frame, HL, handedness, tips."""
    assert list(a.digits) == list(b.digits)
    for name, d in a.digits.items():
        e = b.digit(name)
        assert (e.joints, e.tip, e.distal, e.points, e.units) == (d.joints, d.tip, d.distal, d.points, d.units)
        np.testing.assert_allclose(e.lower, d.lower, atol=1e-9)
        np.testing.assert_allclose(e.upper, d.upper, atol=1e-9)
        np.testing.assert_allclose(sample_digit(b, name).tip, sample_digit(a, name).tip, atol=1e-6)
    np.testing.assert_allclose(b.world_from_hand, a.world_from_hand, atol=1e-6)
    assert b.hand_length == pytest.approx(a.hand_length)
    assert b.handedness == a.handedness


def test_write_spec_round_trip(tmp_path):
    hand = load_hand(MINI)
    path = tmp_path / "mini.yaml"
    write_spec(hand.spec, path)
    spec = read_spec(path)
    again = load_hand(MINI, spec=spec)
    _same_hand(hand, again)


@pytest.mark.parametrize("source", ["mini_hand.urdf", "case1"])
def test_info_write_spec_loads_back_the_same_hand(source, tmp_path, capsys):
    model = str(MODELS / source) if source.endswith(".urdf") else source
    path = tmp_path / "hand.yaml"
    assert main(["info", model, "--write-spec", str(path)]) == 0
    capsys.readouterr()
    _same_hand(load_hand(model), load_hand(model, spec=path))


def test_written_spec_loads_back_the_hand_bit_for_bit(tmp_path):
    """Rounded numbers would move tips by 1e-10, enough to flip a tip-pinch hit at eps 1e-5
    and to fail the results check of ``handpinch view``."""
    model = MODELS / "coupled_palm.urdf"  # a detected frame that is not the identity
    hand = load_hand(model)
    assert not np.allclose(hand.world_from_hand[:3, :3], np.eye(3))
    path = tmp_path / "hand.yaml"
    write_spec(hand.spec, path)
    again = load_hand(model, spec=path)
    assert again.hand_length == hand.hand_length
    assert np.array_equal(again.world_from_hand, hand.world_from_hand)
    evaluate(hand, step_deg=45, pinches=("alignment",)).check_hand(again)


def test_resolved_spec_holds_every_item():
    """Hand.spec alone describes the hand: nothing is left to read off the Hand."""
    hand = load_hand(MINI)
    spec = hand.spec
    assert isinstance(spec, HandSpec) and spec.digits_given
    assert spec.hand_length == hand.hand_length and spec.handedness == hand.handedness == "right"
    assert spec.hand_frame is None
    np.testing.assert_allclose(spec.hand_rotation, hand.world_from_hand[:3, :3])
    np.testing.assert_allclose(spec.hand_origin, hand.world_from_hand[:3, 3])
    for name, d in hand.digits.items():
        ds = spec.digits[name]
        assert (ds.joints, ds.tip, ds.distal, ds.points) == (d.joints, d.tip, d.distal, d.points)
        assert ds.ranges == {j: (lo, hi) for j, lo, hi in zip(d.joints, d.lower, d.upper, strict=True)}
    data = spec_to_dict(spec)
    assert data["digits"]["index"]["distal"] == hand.digit("index").distal
    assert data["digits"]["index"]["points"] == list(hand.digit("index").points)


def test_spec_module_does_not_import_the_hand():
    import handpinch.spec as module

    tree = ast.parse(open(module.__file__, encoding="utf-8").read())
    imported = {node.module for node in ast.walk(tree) if isinstance(node, ast.ImportFrom)}
    assert not {m for m in imported if m and m.lstrip(".").split(".")[0] in ("hand", "load")}


def test_an_unresolved_spec_writes_only_what_it_gives():
    spec = read_spec(MODELS.parent / "specs" / "mini_override.yaml")
    data = spec_to_dict(spec)
    assert data["digits"]["thumb"] == {"joints": ["j6", "j7"]}
    assert data["digits"]["index"]["tip"] == {"parent": "l1", "xyz": [0.0, 0.0, 0.025], "name": "index_pad"}
    assert data["ranges"] == {"j1": [0.0, 1.0]}
    assert spec_from_dict(yaml.safe_load(yaml.safe_dump(data)), "again") == spec


def test_spec_listing_no_digits_is_refused_when_read(tmp_path):
    """``digits: {}`` is a spec error of its own, found when the spec is read, before any model."""
    path = tmp_path / "s.yaml"
    path.write_text("name: empty\ndigits: {}\n")
    with pytest.raises(SpecError, match="the spec lists no digits") as info:
        read_spec(path)
    assert str(path) in str(info.value)
    assert info.value.key == "digits" and info.value.path == str(path)
    with pytest.raises(SpecError, match="the spec lists no digits"):
        load_hand(MINI, spec=path)


def test_spec_value_types_are_checked(tmp_path):
    """Names are strings, lists are lists: a bare string is not split into characters."""
    path = tmp_path / "s.yaml"
    for text, key in [("digits:\n  thumb: {joints: j6}\n", "digits.thumb.joints"),
                      ("digits:\n  thumb: {joints: 5}\n", "digits.thumb.joints"),
                      ("digits:\n  thumb: {points: 5}\n", "digits.thumb.points"),
                      ("hand_frame: {rotation: [1, 2, 3]}\n", "hand_frame.rotation[0]"),
                      ("hand_frame: {rotation: [[1, 0, 0], [0, 1, 0], [0, 0]]}\n", "hand_frame.rotation[2]"),
                      ("couplings: [1]\n", "couplings"),
                      ("name: [1]\n", "name"),
                      ("root: {a: 1}\n", "root")]:
        path.write_text(text)
        with pytest.raises(SpecError) as info:
            read_spec(path)
        assert str(info.value).startswith(f"{path}: {key}: must be"), (text, str(info.value))
        assert info.value.key == key and info.value.path == str(path)
    path.write_text("name: mini\nroot: base\ndigits:\n  thumb: {joints: [j6, j7], points: [j6, j7, thumb_tip]}\n"
                    "hand_frame: {rotation: [[1, 0, 0], [0, 1, 0], [0, 0, 1]]}\n")
    spec = read_spec(path)
    assert spec.name == "mini" and spec.root == "base"
    assert spec.digits["thumb"].joints == ("j6", "j7")
    assert spec.digits["thumb"].points == ("j6", "j7", "thumb_tip")
    assert spec.hand_rotation == ((1.0, 0.0, 0.0), (0.0, 1.0, 0.0), (0.0, 0.0, 1.0))


@pytest.mark.parametrize(("text", "key", "match"), [
    ("digits:\n  thumb: {joints: [j6], tipp: l7}\n", "digits.thumb.tipp", "unknown key 'tipp'"),
    ("handlength: 1\n", "handlength", "unknown key 'handlength'"),
    ("hand_length: -1\n", "hand_length", "must be positive"),
    ("hand_length: .nan\n", "hand_length", "must be finite"),
    ("ranges:\n  j1: [1.0, 0.0]\n", "ranges.j1", "is inverted"),
    ("couplings:\n  j1: {multiplier: 2}\n", "couplings.j1", "needs 'follows"),
    ("digits:\n  index: {tip: {xyz: [0, 0, 1]}}\n", "digits.index.tip", "needs 'parent'"),
])
def test_spec_errors_carry_the_key(text, key, match, tmp_path):
    path = tmp_path / "s.yaml"
    path.write_text(text)
    with pytest.raises(SpecError, match=match) as info:
        read_spec(path)
    assert info.value.key == key and info.value.path == str(path)


def test_spec_file_that_cannot_be_written(tmp_path):
    hand = load_hand(MINI)
    with pytest.raises(SpecError, match="cannot write the hand spec") as info:
        write_spec(hand.spec, tmp_path / "no" / "such" / "folder.yaml")
    assert info.value.path == str(tmp_path / "no" / "such" / "folder.yaml")

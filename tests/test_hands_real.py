"""Real hand models nobody on this project wrote: detection of digits, thumb, order and frame.

The models live in ``../shared/hands`` beside the repository (absent from a user's clone: those
tests skip); the Allegro URDF from the ``example-robot-data`` wheel always runs.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from handpinch.cli import main
from handpinch.kinematics import configuration, sample_digit
from handpinch.load import load_hand
from hands_catalog import HANDS, SHARED, SPECS, erd_allegro, needs_shared, shared


def _load(name: str):
    rel, spec, _ = SHARED[name]
    path = shared(rel)
    return load_hand(path, spec=spec, package_dirs=(str(path.parent), str(HANDS / rel.split("/")[0])))


def _check_frame(hand) -> None:
    """Straight posture: tips beyond knuckles along z_o; thumb on +y_o; fingers ordered along -y_o."""
    model, data = hand.model, hand.model.createData()
    pin.framesForwardKinematics(model, data, hand.q0)
    inv = np.linalg.inv(hand.world_from_hand)

    def in_hand(p):
        return inv[:3, :3] @ p + inv[:3, 3]

    bases = {}
    for name, d in hand.digits.items():
        tip = in_hand(data.oMf[hand.frame_id(d.tip)].translation)
        base = in_hand(data.oMi[d.chain[0]].translation)
        bases[name] = base
        if name != "thumb":
            assert tip[2] > base[2] + 0.3 * hand.hand_length, (name, tip, base)
    thumb = hand.digit("thumb")
    thumb_tip = in_hand(data.oMf[hand.frame_id(thumb.tip)].translation)
    fingers = hand.fingers
    assert thumb_tip[1] > max(bases[f][1] for f in fingers)
    ys = [bases[f][1] for f in fingers]
    assert ys == sorted(ys, reverse=True), ys  # index next to the thumb, little farthest
    assert np.isclose(np.linalg.det(hand.world_from_hand[:3, :3]), 1.0)
    assert 0.05 < hand.hand_length < 0.4  # metres: real hands


@needs_shared
@pytest.mark.parametrize("name", sorted(SHARED))
def test_detects_digits_thumb_order_and_frame(name):
    hand = _load(name)
    expected = SHARED[name][2]
    assert list(hand.digits) == list(expected)
    for digit, first in expected.items():
        assert hand.digit(digit).joints[0] == first, (digit, hand.digit(digit).joints)
    assert hand.handedness == "right"
    _check_frame(hand)
    for digit in hand.digits:
        samples = sample_digit(hand, digit, resolution="res1")
        assert samples.size > 0 and np.all(np.isfinite(samples.tip))


@needs_shared
@pytest.mark.parametrize("name", sorted(SHARED))
def test_cli_info(name, capsys):
    rel = SHARED[name][0]
    assert main(["info", str(HANDS / rel), "--package-dir", str(HANDS / rel.split("/")[0])]) == 0
    assert "thumb" in capsys.readouterr().out


def test_example_robot_data_allegro():
    found = erd_allegro()
    if found is None:
        pytest.skip("example-robot-data is not installed")
    urdf, share = found
    hand = load_hand(urdf, package_dirs=(str(share),))
    assert list(hand.digits) == ["thumb", "index", "middle", "ring"]
    assert hand.digit("thumb").joints[0] == "joint_12.0"
    assert hand.digit("index").joints[0] == "joint_0.0"
    assert hand.digit("ring").joints[0] == "joint_8.0"
    _check_frame(hand)
    for digit in hand.digits:
        assert sample_digit(hand, digit, resolution="res1").size > 0


@needs_shared
def test_inspire_mimic_joints_follow_in_the_grid():
    """The grid spans independent joints only; mimic joints follow exactly as in Pinocchio."""
    hand = _load("inspire")
    assert hand.digit("thumb").joints == ("thumb_proximal_yaw_joint", "thumb_proximal_pitch_joint")
    assert all(hand.digit(f).dof == 1 for f in hand.fingers)
    model, data = hand.model, hand.model.createData()
    inv = np.linalg.inv(hand.world_from_hand)
    rng = np.random.default_rng(0)
    for name, d in hand.digits.items():
        assert len(d.chain) > d.dof  # mimic joints are on the chain
        samples = sample_digit(hand, name, resolution="res1")
        for i in rng.choice(samples.size, size=min(10, samples.size), replace=False):
            q = configuration(hand, name, samples.grid.angles(i))
            pin.framesForwardKinematics(model, data, q)
            for frame in (d.tip, d.distal):
                p = inv[:3, :3] @ data.oMf[hand.frame_id(frame)].translation + inv[:3, 3]
                np.testing.assert_allclose(samples.positions[frame][i], p, atol=1e-12)


@needs_shared
def test_mjcf_equality_constraints_become_couplings():
    """Aero's PIP=DIP equality constraints: DIP follows PIP, so each finger has 2 grid joints."""
    hand = _load("aero_mjcf")
    assert hand.digit("index").joints == ("right_index_mcp_flex", "right_index_pip")
    model = hand.model
    dip = model.getJointId("right_index_dip")
    assert dip in list(model.mimicking_joints)


@needs_shared
def test_ability_mjcf_spec_adds_couplings():
    rel = SHARED["ability_mjcf"][0]
    hand = load_hand(HANDS / rel, spec=SPECS / "ability_mjcf.yaml")
    assert all(hand.digit(f).dof == 1 for f in hand.fingers)
    assert hand.digit("thumb").dof == 2
    _check_frame(hand)


@needs_shared
def test_root_cuts_the_hand_out_at_a_link():
    """Shadow with --root palm: the wrist joints are locked and gone from the model."""
    rel = SHARED["shadow"][0]
    hand = load_hand(HANDS / rel, root="palm")
    assert not hand.model.existJointName("WRJ1") and not hand.model.existJointName("WRJ2")
    assert len(hand.digits) == 5 and hand.spec.root == "palm"
    _check_frame(hand)


def _evaluate_json(args: list[str], capsys) -> dict:
    import json

    assert main(["evaluate", *args, "--step", "30", "--quiet", "--json", "-"]) == 0
    return json.loads(capsys.readouterr().out)


@needs_shared
@pytest.mark.parametrize("measure", [["--measure", "paper"], ["--samples", "128"]], ids=["paper", "converged"])
@pytest.mark.parametrize("name", sorted(SHARED))
def test_cli_evaluate_every_pinch(name, measure, capsys):
    """Every pinch runs on every real hand under both measures (a coarse step and few samples keep
    it fast; the paper's Res 1 and the default sample counts also work)."""
    rel = SHARED[name][0]
    d = _evaluate_json([str(HANDS / rel), "--package-dir", str(HANDS / rel.split("/")[0]), *measure], capsys)
    assert set(d["results"]) == {"alignment", "no_thumb", "lateral", "tip"}
    fingers = [f for f in SHARED[name][2] if f != "thumb"]
    assert set(d["results"]["tip"]) == {"thumb", *fingers}
    for pinch in d["results"].values():
        for cell in pinch.values():
            assert 0 <= cell["detected"] <= cell["evaluated"]
            if "ratio_high" in cell:
                assert cell["ratio_low"] == cell["ratio"] <= cell["ratio_high"] <= 1
                assert cell["stderr"] is None or cell["stderr"] >= 0


def test_cli_evaluate_example_robot_data_allegro(capsys):
    found = erd_allegro()
    if found is None:
        pytest.skip("example-robot-data is not installed")
    urdf, share = found
    d = _evaluate_json([str(urdf), "--package-dir", str(share), "--measure", "paper"], capsys)
    assert set(d["results"]["alignment"]) == {"thumb", "index", "middle", "ring"}
    assert d["results"]["lateral"]["index"]["evaluated"] == d["hand"]["digits"]["index"]["samples"]

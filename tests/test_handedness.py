"""Left hands are evaluated as the right hands they mirror.

The paper's lateral and tip conditions take the thumb on +y_o (a right hand). A left hand's frame
is reflected across its x_o-z_o plane, so a left hand and its mirror right hand give the same
masks. The synthetic half mirrors the paper's ``case4`` and needs no shared files; the shared
half compares the left and right models of three real hands.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from handpinch import paper
from handpinch.autodetect import detect
from handpinch.cli import main
from handpinch.errors import SpecError
from handpinch.evaluate import evaluate
from handpinch.grid import JointGrid
from handpinch.hand import frame_id
from handpinch.kinematics import configuration, frame_positions, sample_digit
from handpinch.load import build_hand, load_hand
from handpinch.spec import read_spec, spec_from_dict, write_spec
from handpinch.viz.layers import to_world
from handpinch.viz.pairs import pinch_example
from hands_catalog import HANDS, LEFT_RIGHT, shared

PINCHES = ("alignment", "no_thumb", "lateral", "tip")
STEP_DEG = 30.0


# --------------------------------------------------------------------------- mirroring a URDF


def _numbers(text: str | None, n: int) -> list[float]:
    values = [float(v) for v in (text or "").split()]
    return (values + [0.0] * n)[:n]


def _text(values) -> str:
    return " ".join(repr(float(v)) for v in values)


def mirror_urdf(text: str) -> str:
    """The URDF of the model's mirror image across the world x-z plane (M = diag(1, -1, 1)).

    A placement (R, p) becomes (M R M, M p): xyz (x, -y, z), rpy (-r, p, -y), because
    M Rz(y) Ry(p) Rx(r) M = Rz(-y) Ry(p) Rx(-r). A rotation axis is a pseudo-vector: a rotation
    by q about a becomes a rotation by the same q about -M a, so joint ranges stay as they are.
    A prismatic axis is a plain vector and becomes M a.
    """
    root = ET.fromstring(text)
    for origin in root.iter("origin"):
        x, y, z = _numbers(origin.get("xyz"), 3)
        r, p, w = _numbers(origin.get("rpy"), 3)
        origin.set("xyz", _text((x, -y, z)))
        origin.set("rpy", _text((-r, p, -w)))
    for joint in root.iter("joint"):
        axis = joint.find("axis")
        if axis is None or joint.get("type") == "fixed":
            continue
        ax, ay, az = _numbers(axis.get("xyz") or "1 0 0", 3)
        flipped = (ax, -ay, az) if joint.get("type") == "prismatic" else (-ax, ay, -az)
        axis.set("xyz", _text(flipped))
    return ET.tostring(root, encoding="unicode")


def _write_mirror(source: Path, folder: Path, name: str) -> Path:
    path = folder / name
    path.write_text(mirror_urdf(source.read_text(encoding="utf-8")), encoding="utf-8")
    return path


# --------------------------------------------------------------------------- comparing results


def _assert_same_results(left, right, what: str) -> None:
    """Every mask of every pinch and digit equal, bit for bit."""
    for pinch, pr in right.pinches.items():
        pl = left.pinches[pinch]
        assert pl.not_applicable == pr.not_applicable, f"{what} {pinch}"
        assert list(pl.digits) == list(pr.digits), f"{what} {pinch}"
        for name, dr in pr.digits.items():
            dl = pl.digits[name]
            where = f"{what} {pinch} {name}"
            assert dl.evaluated == dr.evaluated, where
            assert np.array_equal(dl.mask, dr.mask), where
            assert dl.ratio == dr.ratio, where
            assert dl.by_partner.keys() == dr.by_partner.keys(), where
            for partner, mask in dr.by_partner.items():
                assert np.array_equal(dl.by_partner[partner], mask), f"{where} with {partner}"
            for field in ("by_span", "by_segment"):
                a, b = getattr(dl, field), getattr(dr, field)
                assert (a is None) == (b is None), f"{where} {field}"
                if a is not None:
                    assert np.array_equal(a, b), f"{where} {field}"


def _ratios(evaluation) -> dict[str, dict[str, float]]:
    return {p: {d: r.ratio for d, r in res.digits.items()} for p, res in evaluation.pinches.items()
            if not res.not_applicable}


# --------------------------------------------------------------------------- case4 and its mirror


@pytest.fixture(scope="module")
def case4_pair(tmp_path_factory):
    """case4 from its URDF and its exact mirror image, both loaded from files."""
    folder = tmp_path_factory.mktemp("mirror")
    right = load_hand(paper.case_urdf("case4"))
    left = load_hand(_write_mirror(paper.case_urdf("case4"), folder, "case4_left.urdf"))
    return right, left


def test_mirrored_case4_is_detected_left_and_evaluated_mirrored(case4_pair):
    right, left = case4_pair
    assert (right.handedness, right.mirrored) == ("right", False)
    assert (left.handedness, left.mirrored) == ("left", True)
    # Detection itself (not only the named hand frame) tells the two apart.
    assert detect(right.model).handedness == "right"
    assert detect(left.model).handedness == "left"
    assert np.linalg.det(left.world_from_hand[:3, :3]) == pytest.approx(-1.0)
    assert np.linalg.det(left.upright_from_hand[:3, :3]) == pytest.approx(1.0)
    assert left.hand_length == right.hand_length
    assert list(left.digits) == list(right.digits)


def test_mirrored_case4_positions_equal_bit_for_bit(case4_pair):
    """Same grids (the ranges are not touched) and the same hand-frame positions, to the bit."""
    right, left = case4_pair
    for name, d in right.digits.items():
        np.testing.assert_array_equal(left.digit(name).lower, d.lower)
        np.testing.assert_array_equal(left.digit(name).upper, d.upper)
        grid = JointGrid.for_digit(d, step_deg=STEP_DEG)
        sr, sl = sample_digit(right, name, grid), sample_digit(left, name, grid)
        for frame, pos in sr.positions.items():
            assert np.array_equal(sl.positions[frame], pos), f"{name} {frame}"


def test_mirrored_case4_gives_every_pinch_bit_for_bit(case4_pair):
    right, left = case4_pair
    er = evaluate(right, step_deg=STEP_DEG, pinches=PINCHES)
    el = evaluate(left, step_deg=STEP_DEG, pinches=PINCHES)
    _assert_same_results(el, er, "case4 mirrored")
    assert (el.hand_info["handedness"], el.hand_info["mirrored"]) == ("left", True)
    assert (er.hand_info["handedness"], er.hand_info["mirrored"]) == ("right", False)
    # Something is detected, so the equality is not that of empty masks.
    assert any(r > 0 for p in ("lateral", "tip") for r in _ratios(er)[p].values())


def test_without_the_reflection_a_left_hand_differs(case4_pair):
    """``mirror: false`` keeps the thumb on -y_o; the paper's y conditions then reject pinches
    the mirrored evaluation finds, which is why the reflection is there."""
    right, left = case4_pair
    # ``left.spec`` is resolved: its frame is the reflected one. Give the upright frame back.
    upright = tuple(tuple(float(v) for v in row) for row in left.upright_from_hand[:3, :3])
    plain = build_hand(left.model, replace(left.spec, mirror=False, hand_rotation=upright),
                       source=left.source)
    assert (plain.handedness, plain.mirrored) == ("left", False)
    er = evaluate(right, step_deg=STEP_DEG, pinches=("lateral", "tip"))
    ep = evaluate(plain, step_deg=STEP_DEG, pinches=("lateral", "tip"))
    assert _ratios(ep) != _ratios(er)


def test_world_points_of_a_mirrored_hand_land_on_the_hand_itself(case4_pair):
    """The viewer maps hand-frame points to the world through ``world_from_hand``: for a left
    hand they must land on the left model's own frames (Pinocchio), not on its mirror."""
    _, left = case4_pair
    data = left.model.createData()
    rng = np.random.default_rng(1)
    for d in left.digits.values():
        angles = d.lower + rng.random((5, d.dof)) * (d.upper - d.lower)
        drawn = to_world(left, frame_positions(left, d, angles, [d.tip])[d.tip])
        for k, a in enumerate(angles):
            pin.framesForwardKinematics(left.model, data, configuration(left, d, a))
            np.testing.assert_allclose(drawn[k], data.oMf[frame_id(left.model, d.tip)].translation,
                                       atol=1e-12)


def test_example_postures_of_a_mirrored_hand_mirror_the_right_ones(case4_pair):
    """The viewer's example pair on the left hand is the right's pair, posed on the left model:
    the same joint values, and fingertips at the mirror image (y negated) in the world."""
    right, left = case4_pair
    er = evaluate(right, step_deg=STEP_DEG, pinches=("tip",))
    el = evaluate(left, step_deg=STEP_DEG, pinches=("tip",))
    ex_r, ex_l = pinch_example(right, er, "tip", "index"), pinch_example(left, el, "tip", "index")
    assert np.array_equal(ex_l.q, ex_r.q)
    np.testing.assert_array_equal(ex_l.partner_tip_hand, ex_r.partner_tip_hand)
    tip_r, tip_l = (_posed_tip(hand, "index", ex.q) for hand, ex in ((right, ex_r), (left, ex_l)))
    np.testing.assert_allclose(tip_l, np.diag([1.0, -1.0, 1.0]) @ tip_r, atol=1e-12)
    np.testing.assert_allclose(to_world(left, ex_l.partner_tip_hand[None])[0], tip_l, atol=1e-12)


def _posed_tip(hand, digit: str, q: np.ndarray) -> np.ndarray:
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, q)
    return data.oMf[hand.frame_id(hand.digit(digit).tip)].translation.copy()


def test_spec_round_trip_keeps_a_left_hand_mirrored(case4_pair, tmp_path):
    _, left = case4_pair
    path = tmp_path / "left.yaml"
    write_spec(left.spec, path)
    again = load_hand(left.source, spec=path)
    assert (again.handedness, again.mirrored) == ("left", True)
    np.testing.assert_allclose(again.world_from_hand, left.world_from_hand, atol=1e-9)
    # ``left.spec`` is resolved: its frame is the reflected one. Give the upright frame back.
    upright = tuple(tuple(float(v) for v in row) for row in left.upright_from_hand[:3, :3])
    plain = build_hand(left.model, replace(left.spec, mirror=False, hand_rotation=upright),
                       source=left.source)
    write_spec(plain.spec, path)
    assert read_spec(path).mirror is False
    again = load_hand(left.source, spec=path)
    assert (again.handedness, again.mirrored) == ("left", False)


def test_spec_mirror_must_be_a_boolean():
    with pytest.raises(SpecError, match="mirror: must be true or false"):
        spec_from_dict({"mirror": "yes"}, "hand.yaml")


def test_info_says_a_left_hand_is_evaluated_mirrored(case4_pair, capsys):
    right, left = case4_pair
    assert main(["info", str(left.source)]) == 0
    assert "handedness: left (evaluated mirrored)" in capsys.readouterr().out
    assert main(["info", str(right.source)]) == 0
    out = capsys.readouterr().out
    assert "handedness: right" in out and "mirrored" not in out


# --------------------------------------------------------------------------- real left/right pairs


def _world_axis(hand, jid: int) -> np.ndarray:
    model = hand.model
    data = model.createData()
    pin.computeJointJacobians(model, data, hand.q0)
    return pin.getJointJacobian(model, data, jid, pin.WORLD)[3:, model.joints[jid].idx_v]


def _joint_signs(right, left, name: str) -> np.ndarray:
    """Per joint of a digit, +1 when the left model moves like the right's mirror at the same q,
    -1 when it does so at -q (its axis is reversed; its range should then be the negated one)."""
    signs = []
    h_r = np.linalg.inv(right.world_from_hand)[:3, :3]
    h_l = np.linalg.inv(left.world_from_hand)[:3, :3]
    for jr, jl in zip(right.digit(name).joints, left.digit(name).joints, strict=True):
        a_r = h_r @ _world_axis(right, right.model.getJointId(jr))
        # Seen through a reflection, a rotation about a is one about -a (a pseudo-vector).
        a_l = -(h_l @ _world_axis(left, left.model.getJointId(jl)))
        signs.append(1.0 if a_r @ a_l > 0 else -1.0)
    return np.array(signs)


def _mirror_deviation(right, left, name: str) -> float:
    """Largest distance (m) between the right's and the left's digit frames in their hand frames,
    over random joint values of the right's ranges mapped with ``_joint_signs``."""
    d_r, d_l = right.digit(name), left.digit(name)
    signs = _joint_signs(right, left, name)
    q = d_r.lower + np.random.default_rng(0).random((200, d_r.dof)) * (d_r.upper - d_r.lower)
    frames_r, frames_l = (d_r.distal, d_r.tip), (d_l.distal, d_l.tip)
    pr, pl = frame_positions(right, d_r, q, frames_r), frame_positions(left, d_l, q * signs, frames_l)
    return max(float(np.max(np.abs(pr[a] - pl[b]))) for a, b in zip(frames_r, frames_l, strict=True))


#: Below this (m) a left digit counts as the mirror of the right one: the dexurdf files print
#: coordinates to 4-7 digits, so exact mirrors agree to a few micrometres (Inspire: 3e-6 m).
MIRROR_TOL_M = 1e-5

#: The digits each pinch reads.
_READS = {"alignment": None, "tip": None, "lateral": ("thumb", "index"), "no_thumb": "fingers"}


def _digits_read(hand, pinch: str) -> tuple[str, ...]:
    reads = _READS[pinch]
    if reads is None:
        return tuple(hand.digits)
    return hand.fingers if reads == "fingers" else reads


@pytest.fixture(scope="module")
def pairs():
    return {name: (load_hand(shared(r)), load_hand(shared(lf))) for name, (r, lf) in LEFT_RIGHT.items()}


@pytest.mark.parametrize("name", sorted(LEFT_RIGHT))
def test_real_left_hands_are_detected_left_and_mirrored(pairs, name):
    right, left = pairs[name]
    assert (right.handedness, right.mirrored) == ("right", False)
    assert (left.handedness, left.mirrored) == ("left", True)
    # The geometric rule of build_hand agrees with detection's.
    assert left.spec.handedness == "left" and right.spec.handedness == "right"
    assert list(left.digits) == list(right.digits)


@pytest.mark.parametrize("name", sorted(LEFT_RIGHT))
def test_real_left_and_right_give_equal_ratios_where_the_models_mirror(pairs, name):
    """Left and right give the same masks for every pinch whose digits are mirror images.

    The grids correspond sample for sample: the left ranges equal the right ones, or (LEAP thumb
    joints 12 and 13) are the negated ones, whose ``linspace`` samples are the right's negated
    to within 5e-16 rad, so the sampling difference is nil at this scale and masks are compared
    with no tolerance. The models are not all exact mirrors:

    - Shadow: every digit is (frames agree to 1e-16 m), so every pinch is equal, bit for bit.
    - Inspire: the fingers are (3e-6 m, the URDF's printed precision); the thumb is not. Its
      pitch joint is turned 6.5 deg away from the mirror (rpy yaw 2.8587 on the right, 0.16939
      on the left where the mirror is pi - 2.8587 = 0.2829) and sits 1-2 mm elsewhere, so the
      thumb tip is up to 1.1 cm off. Alignment, lateral and tip pinch read the thumb and differ
      (tip at step 30: right 0.75/0.25/0.75/0.25/0.75, left 0.83/0.50/0.50/0.75/0.75).
    - LEAP: no digit is. The left model reuses the right's digits unmirrored (rigid copies, see
      ``test_leap_left_digits_are_copies_not_mirrors``) and its palm puts the thumb base 4 cm
      elsewhere relative to the fingers, with the finger bases staggered along z_o the other
      way (index lowest on the right, highest on the left): distances between digit points
      differ by up to 2.7 cm, and the hand length is 0.1995 m against 0.2073 m. Every pinch may
      differ.

    ``test_the_mirror_of_a_left_model_gives_its_answers`` shows that what remains is the models'
    own: the exact mirror of each left model gives the left model's masks bit for bit.
    """
    right, left = pairs[name]
    mirrored = {d for d in right.digits if _mirror_deviation(right, left, d) < MIRROR_TOL_M}
    expected = {"shadow": set(right.digits), "inspire": set(right.fingers), "leap": set()}[name]
    assert mirrored == expected
    er = evaluate(right, step_deg=STEP_DEG, pinches=PINCHES, tip_eps=0.01)
    el = evaluate(left, step_deg=STEP_DEG, pinches=PINCHES, tip_eps=0.01)
    compared = 0
    for pinch in PINCHES:
        if not set(_digits_read(right, pinch)) <= mirrored:
            continue
        for d, dr in er.pinches[pinch].digits.items():
            dl = el.pinches[pinch].digits[d]
            signs = _joint_signs(right, left, d)
            # A reversed axis runs its samples the other way: flip that axis of the mask.
            mask = dl.mask.reshape(dl.grid.shape)
            mask = np.flip(mask, axis=tuple(np.flatnonzero(signs < 0))) if np.any(signs < 0) else mask
            assert np.array_equal(mask.ravel(), dr.mask), f"{name} {pinch} {d}"
            assert dl.ratio == dr.ratio
            compared += 1
    assert compared > 0 or not mirrored


def _signed_volume(hand, name: str, q: np.ndarray) -> np.ndarray:
    """Signed volume spanned by a digit's first two joints and its tip from its base joint, in
    the world frame: a mirror image flips its sign, a rigid copy keeps it."""
    d = hand.digit(name)
    frames = [hand.model.names[j] for j in d.chain[:3]] + [d.tip]
    p = frame_positions(hand, d, q, frames)
    w = [p[f] @ hand.world_from_hand[:3, :3].T for f in frames]
    return np.einsum("ij,ij->i", np.cross(w[1] - w[0], w[2] - w[0]), w[3] - w[0])


def test_leap_left_digits_are_copies_not_mirrors(pairs):
    """At the same joint values every LEAP left digit has the right one's chirality (a rigid
    copy of the same part), where a mirror image would have the opposite; the Inspire thumb,
    by contrast, is mirrored."""
    for name, digits, sign in (("leap", None, 1.0), ("inspire", ("thumb",), -1.0)):
        right, left = pairs[name]
        for d in digits or right.digits:
            dr = right.digit(d)
            q = dr.lower + np.random.default_rng(2).random((50, dr.dof)) * (dr.upper - dr.lower)
            vr, vl = _signed_volume(right, d, q), _signed_volume(left, d, q)
            assert np.min(np.abs(vr)) > 1e-7, f"{name} {d}: degenerate points"
            assert np.all(np.sign(vl) == sign * np.sign(vr)), f"{name} {d}"
            if name == "leap":  # the same part: equal to the URDF's printed precision
                np.testing.assert_allclose(vl, vr, rtol=1e-3, err_msg=f"{name} {d}")


@pytest.mark.parametrize("name", sorted(LEFT_RIGHT))
def test_the_mirror_of_a_left_model_gives_its_answers(name, tmp_path):
    """The exact mirror of a left model is a right hand that handpinch evaluates to the left
    model's masks: handpinch's own part of a left/right difference is nil, so what differs
    between the makers' left and right models is the models'."""
    rel = LEFT_RIGHT[name][1]
    source = shared(rel)
    left = load_hand(source)
    twin = load_hand(_write_mirror(source, tmp_path, source.name), package_dirs=(str(source.parent),))
    assert (twin.handedness, twin.mirrored) == ("right", False)
    el = evaluate(left, step_deg=STEP_DEG, pinches=PINCHES, tip_eps=0.01)
    et = evaluate(twin, step_deg=STEP_DEG, pinches=PINCHES, tip_eps=0.01)
    for pinch in PINCHES:
        for d, r in et.pinches[pinch].digits.items():
            assert math.isclose(el.pinches[pinch].digits[d].ratio, r.ratio, abs_tol=0.0), f"{pinch} {d}"
    _assert_same_results(el, et, f"{name} left vs its mirror")


def test_shared_pairs_are_listed():
    """The catalogue's pairs name existing files (when the shared hands are present)."""
    for right, left in LEFT_RIGHT.values():
        assert shared(right).is_file() and (HANDS / left).is_file()

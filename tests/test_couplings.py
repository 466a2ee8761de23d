"""Couplings across branches of the tree: loading, kinematics and pairing at a shared value.

Pinocchio is the authority for the kinematics: positions over a grid are compared with
``pin.framesForwardKinematics`` at every configuration, with each follower set from its driver
by this file's own table of the fixtures' couplings. Pairing is compared with a loop over all
pairs that checks the equality of the shared driver explicitly.
"""

from __future__ import annotations

import io
import json
import math
from contextlib import redirect_stdout

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from handpinch import couplings
from handpinch.cli import main
from handpinch.detect.geometry import dot3, norm3, unit_directions
from handpinch.detect.lateral import LateralResult
from handpinch.detect.tip import TipResult
from handpinch.errors import HandpinchError
from handpinch.evaluate import Settings, evaluate
from handpinch.grid import JointGrid
from handpinch.kinematics import configuration, frame_positions, sample_digit
from handpinch.load import load_hand
from hands_catalog import MODELS, SPECS, shared

SPREAD = MODELS / "coupled_spread.urdf"
PALM = MODELS / "coupled_palm.urdf"
PALM_SPEC = SPECS / "coupled_palm.yaml"
# The fixtures' cross-branch couplings, written out here: follower -> (driver, multiplier, offset).
TRUTH = {
    "spread": {"middle_spread": ("index_spread", -1.0, 0.0)},
    "palm": {"thumb_cmc": ("palm_fold", 1.0, 0.1), "little_spread": ("palm_fold", -0.5, 0.0)},
}
STEP = 30.0


@pytest.fixture(scope="module")
def hands():
    return {"spread": load_hand(SPREAD), "palm": load_hand(PALM, PALM_SPEC)}


def _by_hand(hand, digit: str, angles: np.ndarray, truth: dict) -> np.ndarray:
    """A Pinocchio configuration set joint by joint here, followers from their drivers."""
    model = hand.model
    q = pin.neutral(model)
    values = dict(zip(hand.digit(digit).joints, angles, strict=True))
    for follower, (driver, m, o) in truth.items():
        if driver in values:
            values[follower] = m * values[driver] + o
    for name, value in values.items():
        q[model.joints[model.getJointId(name)].idx_q] = value
    return q


def _pinocchio_positions(hand, digit: str, grid: JointGrid, truth: dict, frames) -> dict:
    data = hand.model.createData()
    hand_from_world = np.linalg.inv(hand.world_from_hand)
    out = {f: np.empty((grid.size, 3)) for f in frames}
    for i in range(grid.size):
        pin.framesForwardKinematics(hand.model, data, _by_hand(hand, digit, grid.angles(i), truth))
        for f in frames:
            p = data.oMf[hand.frame_id(f)].translation
            out[f][i] = hand_from_world[:3, :3] @ p + hand_from_world[:3, 3]
    return out


def test_pinocchio_alone_refuses_the_palm_fixture():
    # The follower comes before its driver in Pinocchio's joint order: Pinocchio refuses it.
    with pytest.raises(Exception, match="not in the kinematic tree"):
        pin.buildModelFromUrdf(str(PALM), mimic=True)


def test_cross_branch_couplings_load_as_a_table(hands):
    spread, palm = hands["spread"], hands["palm"]
    assert spread.couplings == TRUTH["spread"]
    assert palm.couplings == TRUTH["palm"]
    assert spread.digit("middle").joints == ("index_spread", "middle_mcp", "middle_pip")
    assert spread.digit("middle").driven == TRUTH["spread"]
    assert spread.digit("index").driven == {}
    assert palm.digit("thumb").joints[0] == "palm_fold"
    assert palm.digit("little").joints[0] == "palm_fold"
    # The followers stay independent joints of the model; Pinocchio never sees the coupling.
    model = spread.model
    assert model.joints[model.getJointId("middle_spread")].nq == 1


def test_same_branch_mimic_stays_a_pinocchio_mimic(hands):
    model = hands["spread"].model
    assert model.joints[model.getJointId("ring_pip")].shortname() == "JointModelMimic"
    assert hands["spread"].digit("ring").joints == ("ring_spread", "ring_mcp")
    assert "ring_pip" not in hands["spread"].couplings


def _info(*args) -> str:
    out = io.StringIO()
    with redirect_stdout(out):
        assert main(["info", *args]) == 0
    return out.getvalue()


def test_info_shows_driven_and_shared_joints():
    text = _info(str(SPREAD), "--step", str(STEP))
    lines = text.splitlines()
    driven = [ln for ln in lines if "driven by" in ln]
    assert len(driven) == 1
    assert driven[0].split() == ["middle_spread", "driven", "by", "index_spread", "(x", "-1.0", "+", "0.0)"]
    shared_lines = [ln.split()[0] + " " + ln.split("shared with")[1].strip() for ln in lines if "shared with" in ln]
    assert shared_lines == ["index_spread middle", "index_spread index"]
    info = json.loads(_info(str(PALM), "--spec", str(PALM_SPEC), "--step", str(STEP), "--json"))
    thumb, little = info["digits"]["thumb"], info["digits"]["little"]
    assert thumb["joints"][0]["joint"] == "palm_fold" and thumb["joints"][0]["shared_with"] == ["little"]
    assert little["joints"][0]["shared_with"] == ["thumb"]
    assert little["driven"] == [{"joint": "little_spread", "driver": "palm_fold", "multiplier": -0.5, "offset": 0.0}]
    assert info["digits"]["index"]["driven"] == []


@pytest.mark.parametrize("which", ["spread", "palm"])
def test_samples_equal_pinocchio_with_followers_set_by_hand(hands, which):
    hand = hands[which]
    for name, d in hand.digits.items():
        grid = JointGrid.for_digit(d, step_deg=15.0)
        frames = list(dict.fromkeys([hand.model.names[j] for j in d.chain] + [d.distal, *d.points, d.tip]))
        got = sample_digit(hand, name, grid, frames=frames)
        want = _pinocchio_positions(hand, name, grid, TRUTH[which], frames)
        for f in frames:
            np.testing.assert_allclose(got.positions[f], want[f], rtol=0, atol=1e-12, err_msg=f"{name} {f}")
        some = grid.angles(np.arange(0, grid.size, 7))
        explicit = frame_positions(hand, name, some, frames)
        for f in frames:
            np.testing.assert_allclose(explicit[f], want[f][::7], rtol=0, atol=1e-12)


def test_coupled_joints_move_together(hands):
    hand = hands["spread"]
    model = hand.model
    grid = JointGrid.for_digit(hand.digit("middle"), step_deg=STEP)
    spread = grid.values[0]
    assert spread.size > 1
    for v in spread:
        q = configuration(hand, "middle", np.array([v, 0.2, 0.3]))
        assert q[model.joints[model.getJointId("middle_spread")].idx_q] == -v
        assert q[model.joints[model.getJointId("index_spread")].idx_q] == v
    # The middle fingertip's sideways position changes with the shared driver.
    tips = sample_digit(hand, "middle", grid).tip.reshape(*grid.shape, 3)
    assert np.ptp(tips[:, 0, 0, 1]) > 1e-3
    # Setting the index digit sets the middle follower too (the whole hand is posed coherently).
    q = configuration(hand, "index", np.array([0.25, 0.0, 0.0]))
    assert q[model.joints[model.getJointId("middle_spread")].idx_q] == -0.25
    palm = hands["palm"]
    q = palm.q0
    assert q[palm.model.joints[palm.model.getJointId("thumb_cmc")].idx_q] == pytest.approx(0.1)


# --------------------------------------------------------------------------- pairing


def _driver_value(grid: JointGrid, i: int, joint: str) -> float:
    return float(grid.angles(i)[grid.joints.index(joint)])


def _brute_alignment(ref, part, joint, eps, equal_only=True):
    """Every (reference, partner) pair of Algorithm 1, pairs with different driver values skipped."""
    v_t, v_f = unit_directions(ref.distal, ref.tip), unit_directions(part.distal, part.tip)
    w_t, w_f = np.zeros(ref.size, dtype=bool), np.zeros(part.size, dtype=bool)
    for t in range(ref.size):
        for f in range(part.size):
            if equal_only and joint and _driver_value(ref.grid, t, joint) != _driver_value(part.grid, f, joint):
                continue
            a = (dot3(v_t[t], ref.distal[t]), dot3(v_t[t], ref.tip[t]))
            b = (dot3(v_t[t], part.distal[f]), dot3(v_t[t], part.tip[f]))
            overlap = min(max(a), max(b)) - max(min(a), min(b))
            if abs(1.0 - dot3(v_t[t], v_f[f])) < eps and overlap > 0:
                w_t[t] = w_f[f] = True
    return w_t, w_f


def _brute_tip(thumb, finger, joint, spans, eps, equal_only=True):
    """Every (thumb, finger) pair of Algorithm 3 at every span, same driver value only."""
    v_t, v_f = unit_directions(thumb.distal, thumb.tip), unit_directions(finger.distal, finger.tip)
    w_t, w_f = np.zeros(thumb.size, dtype=bool), np.zeros(finger.size, dtype=bool)
    for t in range(thumb.size):
        for f in range(finger.size):
            if equal_only and _driver_value(thumb.grid, t, joint) != _driver_value(finger.grid, f, joint):
                continue
            p_t, p_f = thumb.tip[t], finger.tip[f]
            posture = (1.0 - abs(dot3(v_t[t], v_f[f])) > 0) and p_t[1] >= p_f[1] and p_f[2] >= p_t[2]
            if posture and np.any(np.abs(norm3(p_t - p_f) - spans) < eps):
                w_t[t] = w_f[f] = True
    return w_t, w_f


def _samples(hand, settings_, names):
    return {n: sample_digit(hand, n, JointGrid.for_digit(hand.digit(n), step_deg=settings_.grid.step_deg))
            for n in names}


def test_alignment_pairs_only_at_equal_driver_values(hands):
    hand = hands["palm"]
    s = Settings(step_deg=STEP, eps=1.0 - math.cos(math.radians(20.0)))
    ev = evaluate(hand, s, pinches=["alignment"])
    samples = _samples(hand, s, hand.digits)
    thumb = ev.pinches["alignment"].digits["thumb"]
    constrained_somewhere = False
    for f in hand.fingers:
        joint = "palm_fold" if f == "little" else None
        w_t, w_f = _brute_alignment(samples["thumb"], samples[f], joint, s.alignment.eps)
        np.testing.assert_array_equal(thumb.by_partner[f], w_t, err_msg=f)
        np.testing.assert_array_equal(ev.pinches["alignment"].digits[f].mask, w_f, err_msg=f)
        if joint:
            free = _brute_alignment(samples["thumb"], samples[f], joint, s.alignment.eps, equal_only=False)
            constrained_somewhere |= not (np.array_equal(free[0], w_t) and np.array_equal(free[1], w_f))
    assert constrained_somewhere, "the shared driver must rule out some pairs in this test"


def test_no_thumb_pairs_only_at_equal_driver_values(hands):
    hand = hands["spread"]
    s = Settings(step_deg=STEP, eps=1.0 - math.cos(math.radians(20.0)))
    res = evaluate(hand, s, pinches=["no_thumb"]).pinches["no_thumb"]
    samples = _samples(hand, s, hand.fingers)
    w_t, w_f = _brute_alignment(samples["index"], samples["middle"], "index_spread", s.alignment.eps)
    np.testing.assert_array_equal(res.digits["index"].by_partner["middle"], w_t)
    np.testing.assert_array_equal(res.digits["middle"].mask, w_f)
    free = _brute_alignment(samples["index"], samples["middle"], "index_spread", s.alignment.eps, equal_only=False)
    assert not (np.array_equal(free[0], w_t) and np.array_equal(free[1], w_f))
    w_t, w_f = _brute_alignment(samples["index"], samples["ring"], None, s.alignment.eps)
    np.testing.assert_array_equal(res.digits["ring"].mask, w_f)


def test_tip_pairs_only_at_equal_driver_values(hands):
    hand = hands["palm"]
    s = Settings(step_deg=STEP, tip_eps=0.005)
    res = evaluate(hand, s, pinches=["tip"]).pinches["tip"]
    samples = _samples(hand, s, ("thumb", "little"))
    spans, eps = hand.span_m(np.asarray(s.tip.spans_hl)), hand.span_m(s.tip.eps_hl)
    w_t, w_f = _brute_tip(samples["thumb"], samples["little"], "palm_fold", spans, eps)
    np.testing.assert_array_equal(res.digits["thumb"].by_partner["little"], w_t)
    np.testing.assert_array_equal(res.digits["little"].mask, w_f)
    free = _brute_tip(samples["thumb"], samples["little"], "palm_fold", spans, eps, equal_only=False)
    assert not (np.array_equal(free[0], w_t) and np.array_equal(free[1], w_f))


def test_shared_driver_sampled_differently_is_refused():
    hand = load_hand(SPREAD)
    grids = {n: JointGrid.for_digit(d, step_deg=STEP) for n, d in hand.digits.items()}
    finer = JointGrid.for_digit(hand.digit("middle"), step_deg=STEP / 2)
    with pytest.raises(HandpinchError, match="index_spread"):
        couplings.paired(lambda r, p: None, grids["index"], {"middle": finer})


def test_rows_are_c_order_slices():
    shape = (3, 4, 5)
    flat = np.arange(60).reshape(shape)
    np.testing.assert_array_equal(couplings.rows(shape, {1: 2}), flat[:, 2, :].ravel())
    np.testing.assert_array_equal(couplings.rows(shape, {0: 1, 2: 4}), flat[1, :, 4].ravel())


@st.composite
def _case(draw):
    """Two small grids sharing one or two joints at random axes, and a random pair relation."""
    n_shared = draw(st.integers(1, 2))
    shared_values = [np.linspace(0.0, 1.0, draw(st.integers(1, 3))) for _ in range(n_shared)]

    def grid(prefix):
        own = draw(st.integers(0, 2))
        axes = [(f"s{k}", v) for k, v in enumerate(shared_values)]
        axes += [(f"{prefix}{k}", np.linspace(0.0, 1.0, draw(st.integers(1, 3)))) for k in range(own)]
        order = draw(st.permutations(range(len(axes))))
        return JointGrid(tuple(axes[k][0] for k in order), tuple(axes[k][1] for k in order))

    ref, part = grid("a"), grid("b")
    seed = draw(st.integers(0, 2**31))
    hits = np.random.default_rng(seed).random((ref.size, part.size)) < 0.3
    return ref, part, hits


@settings(max_examples=60, deadline=None)
@given(_case(), st.booleans())
def test_paired_matches_the_pairs_with_equal_shared_values(case, lateral):
    ref, part, hits = case

    def call(r, p):
        h = hits[r][:, p["f"]]
        if lateral:  # one partner, masks as arrays (S, K, N)
            return LateralResult(np.zeros(1), h.any(axis=1)[None, None], h.any(axis=0)[None, None])
        return TipResult(np.zeros(1), {"f": h.any(axis=1)[None]}, {"f": h.any(axis=0)[None]})

    res = couplings.paired(call, ref, {"f": part})
    if lateral:
        res = TipResult(res.spans, {"f": res.thumb[0]}, {"f": res.index[0]})
    allowed = np.ones_like(hits)
    for j in couplings.shared_joints(ref, part):
        a = ref.angles(np.arange(ref.size))[:, ref.joints.index(j)]
        b = part.angles(np.arange(part.size))[:, part.joints.index(j)]
        allowed &= a[:, None] == b[None, :]
    np.testing.assert_array_equal(res.thumb["f"][0], (hits & allowed).any(axis=1))
    np.testing.assert_array_equal(res.finger["f"][0], (hits & allowed).any(axis=0))


# --------------------------------------------------------------------------- unchanged hands


def test_paper_cases_have_no_cross_branch_coupling(paper_hands):
    for hand in paper_hands.values():
        assert hand.couplings == {}
        assert all(d.driven == {} for d in hand.digits.values())


def test_inspire_mimics_stay_as_pinocchio_reads_them():
    path = shared("inspire_hand_dexurdf/inspire_hand_right.urdf")
    hand = load_hand(path)
    direct = pin.buildModelFromUrdf(str(path), mimic=True)
    assert hand.couplings == {}
    assert sorted(hand.model.names[j] for j in hand.model.mimicking_joints) == sorted(
        direct.names[j] for j in direct.mimicking_joints)
    data = direct.createData()
    hand_from_world = np.linalg.inv(hand.world_from_hand)
    for name, d in hand.digits.items():
        grid = JointGrid.for_digit(d, "res1")
        got = sample_digit(hand, name, grid, frames=[d.tip])
        for i in range(0, grid.size, max(1, grid.size // 40)):
            q = pin.neutral(direct)
            for j, v in zip(d.joints, grid.angles(i), strict=True):
                q[direct.joints[direct.getJointId(j)].idx_q] = v
            pin.framesForwardKinematics(direct, data, q)
            fid = direct.getFrameId(hand.model.frames[hand.frame_id(d.tip)].name)
            want = hand_from_world[:3, :3] @ data.oMf[fid].translation + hand_from_world[:3, 3]
            np.testing.assert_allclose(got.tip[i], want, rtol=0, atol=1e-12)


def test_written_spec_loads_the_same_coupled_hand(hands, tmp_path):
    from handpinch.spec import write_spec

    hand = hands["palm"]
    path = tmp_path / "palm.yaml"
    write_spec(hand.spec, path)
    again = load_hand(PALM, path)  # the spec now lists the drivers in the digits' joints
    assert again.couplings == hand.couplings
    for name, d in hand.digits.items():
        assert again.digit(name).joints == d.joints
        grid = JointGrid.for_digit(d, step_deg=STEP)
        np.testing.assert_array_equal(sample_digit(again, name, grid).tip, sample_digit(hand, name, grid).tip)


def test_a_range_given_to_one_side_of_a_shared_driver_is_refused(tmp_path):
    spec = tmp_path / "one_side.yaml"
    spec.write_text(PALM_SPEC.read_text().replace(
        "  thumb: {joints: [thumb_cmc, thumb_mcp, thumb_ip], tip: thumb_tip}",
        "  thumb: {joints: [thumb_cmc, thumb_mcp, thumb_ip], tip: thumb_tip, ranges: {palm_fold: [0.0, 0.3]}}"))
    hand = load_hand(PALM, spec)
    with pytest.raises(HandpinchError, match="palm_fold"):
        evaluate(hand, Settings(step_deg=STEP), pinches=["alignment"])
    # A hand-wide range reaches both digits, which then pair as usual.
    spec.write_text(PALM_SPEC.read_text() + "ranges:\n  palm_fold: [0.0, 0.3]\n")
    hand = load_hand(PALM, spec)
    assert hand.digit("thumb").upper[0] == hand.digit("little").upper[0] == 0.3
    evaluate(hand, Settings(step_deg=STEP), pinches=["alignment"])


_MJCF = """<mujoco model="coupled_mjcf">
  <compiler boundmass="0.001" boundinertia="1e-7"/>
  <worldbody>
    <body name="palm">
      {digits}
    </body>
  </worldbody>
  <equality><joint joint1="middle_spread" joint2="index_spread" polycoef="0.05 -1 0 0 0"/></equality>
</mujoco>
"""
_DIGIT = """<body name="{n}_base" pos="{pos}"><joint name="{n}_spread" axis="1 0 0" range="-0.3 0.3"/>
        <body name="{n}_prox"><joint name="{n}_mcp" axis="0 1 0" range="0 1.5"/>
          <body name="{n}_dist" pos="0 0 0.045"><joint name="{n}_pip" axis="0 1 0" range="0 1.5"/>
            <geom type="box" size="0.005 0.005 0.012" pos="0 0 0.012"/><site name="{n}_tip" pos="0 0 0.025"/>
          </body></body></body>"""


def test_mjcf_equality_across_branches_matches_mujoco(tmp_path):
    mujoco = pytest.importorskip("mujoco")
    digits = "".join(_DIGIT.format(n=n, pos=p) for n, p in
                     (("thumb", "0.01 0.04 0.02"), ("index", "0 0.022 0.08"), ("middle", "0 0 0.08")))
    model_path = tmp_path / "coupled.xml"
    model_path.write_text(_MJCF.format(digits=digits))
    lines = ["hand_frame: palm", "digits:"]
    for n in ("thumb", "index", "middle"):
        lines.append(f"  {n}: {{joints: [{n}_spread, {n}_mcp, {n}_pip], "
                     f"tip: {{parent: {n}_dist, xyz: [0, 0, 0.025], name: {n}_tip_point}}}}")
    spec_path = tmp_path / "coupled.yaml"
    spec_path.write_text("\n".join(lines) + "\n")
    hand = load_hand(model_path, spec_path)
    assert hand.couplings == {"middle_spread": ("index_spread", -1.0, 0.05)}
    assert hand.digit("middle").joints[0] == "index_spread"
    mj = mujoco.MjModel.from_xml_path(str(model_path))
    data = mujoco.MjData(mj)
    grid = JointGrid.for_digit(hand.digit("middle"), step_deg=STEP)
    got = sample_digit(hand, "middle", grid, frames=["middle_tip_point"]).positions["middle_tip_point"]
    hand_from_world = np.linalg.inv(hand.world_from_hand)
    for i in range(grid.size):
        spread, mcp, pip = grid.angles(i)
        data.qpos[:] = 0.0
        for name, v in (("index_spread", spread), ("middle_spread", -spread + 0.05),
                        ("middle_mcp", mcp), ("middle_pip", pip)):
            data.qpos[mj.jnt_qposadr[mj.joint(name).id]] = v
        mujoco.mj_kinematics(mj, data)
        want = hand_from_world[:3, :3] @ data.site("middle_tip").xpos + hand_from_world[:3, 3]
        np.testing.assert_allclose(got[i], want, rtol=0, atol=1e-9)

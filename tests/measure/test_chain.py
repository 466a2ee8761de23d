"""A digit as a function of its joints: positions as kinematics gives them, derivatives as
Pinocchio's forward kinematics gives them, and Lipschitz bounds that are bounds."""

from __future__ import annotations

import itertools
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from handpinch.kinematics import configuration, frame_positions
from handpinch.measure.chain import chain_model
from reference.chain_walk import walk

CASES = ("case1", "case4")


def _random_q(model, n, seed):
    rng = np.random.default_rng(seed)
    return model.lower + rng.random((n, model.dof)) * (model.upper - model.lower)


def _pinocchio_positions(hand, digit, q, frame):
    """Frame position in the hand frame, one configuration, by Pinocchio itself."""
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, configuration(hand, digit, q))
    p = data.oMf[hand.frame_id(frame)].translation
    return (hand.hand_from_world @ np.append(p, 1.0))[:3]


@pytest.mark.parametrize("case", CASES)
def test_positions_equal_kinematics(request, case):
    hand = request.getfixturevalue(case)
    for digit in hand.digits:
        m = chain_model(hand, digit)
        q = _random_q(m, 200, 1)
        frames = (m.distal, m.tip, *m.points)
        ours = m.positions(q, frames)
        ref = frame_positions(hand, digit, q, frames)
        for f in frames:
            np.testing.assert_allclose(ours[f], ref[f], atol=1e-12)


@pytest.fixture(scope="module")
def other_hands(tmp_path_factory):
    """A left hand (case4's exact mirror image), models with mimic and cross-branch couplings,
    and a finger with a prismatic joint."""
    from handpinch import load_hand, paper
    from test_handedness import mirror_urdf

    folder = tmp_path_factory.mktemp("chain")
    left = folder / "case4_left.urdf"
    left.write_text(mirror_urdf(paper.case_urdf("case4").read_text(encoding="utf-8")), encoding="utf-8")
    models = Path(__file__).resolve().parents[1] / "models"
    return {"case4_left": load_hand(left), "coupled_palm": load_hand(models / "coupled_palm.urdf"),
            "mini_hand": load_hand(models / "mini_hand.urdf"),
            "slider": load_hand(models / "prismatic_finger.urdf")}


TWIN_MODELS = ["case1", "case4", "case4_left", "coupled_palm", "mini_hand", "slider"]


@settings(max_examples=30, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), name=st.sampled_from(TWIN_MODELS), n=st.integers(0, 40))
def test_compiled_walk_is_the_numpy_walk_bit_for_bit(paper_hands, other_hands, seed, name, n):
    """Positions and Jacobians of the compiled walk equal the numpy walk's to the last bit, inside
    the box and outside it, on every frame of every digit, with a row of NaN among them."""
    hand = paper_hands.get(name) or other_hands[name]
    rng = np.random.default_rng(seed)
    for digit in hand.digits:
        m = chain_model(hand, digit)
        span = m.upper - m.lower
        q = m.lower - span + rng.random((n, m.dof)) * 3 * span
        if n:
            q[rng.integers(n)] = np.nan
        frames = tuple(rng.permutation(list(dict.fromkeys((m.distal, m.tip, *m.points)))))
        with np.errstate(invalid="ignore"):
            ref_pos, ref_jac = walk(m, q, frames, jacobians=True)
        pos, jac = m.jacobians(q, frames)
        only = m.positions(q, frames[:1])
        assert list(pos) == list(frames) and list(only) == [frames[0]]
        for f in frames:
            assert np.array_equal(pos[f], ref_pos[f], equal_nan=True), (name, digit, f)
            assert np.array_equal(jac[f], ref_jac[f], equal_nan=True), (name, digit, f)
        assert np.array_equal(only[frames[0]], ref_pos[frames[0]], equal_nan=True)


@pytest.mark.parametrize("name", TWIN_MODELS)
def test_jacobians_are_the_derivative_of_pinocchio_forward_kinematics(paper_hands, other_hands, name):
    hand = paper_hands.get(name) or other_hands[name]
    h = 1e-6
    for digit in hand.digits:
        m = chain_model(hand, digit)
        q = _random_q(m, 3, 2)
        frames = tuple(dict.fromkeys((m.tip, m.points[0])))
        _, jac = m.jacobians(q, frames)
        for i in range(q.shape[0]):
            for j in range(m.dof):
                dq = np.zeros(m.dof)
                dq[j] = h
                for f in frames:
                    fd = (_pinocchio_positions(hand, digit, q[i] + dq, f)
                          - _pinocchio_positions(hand, digit, q[i] - dq, f)) / (2 * h)
                    np.testing.assert_allclose(jac[f][i, :, j], fd, atol=1e-7 * max(1.0, hand.hand_length))


def test_a_left_hand_moves_as_the_right_hand_it_mirrors(case4, other_hands):
    """Positions of a left hand are those of its mirror right hand; so are their derivatives."""
    left = other_hands["case4_left"]
    for digit in case4.digits:
        r, lft = chain_model(case4, digit), chain_model(left, digit)
        q = _random_q(r, 50, 3)
        pr, jr = r.jacobians(q, (r.tip,))
        pl, jl = lft.jacobians(q, (lft.tip,))
        np.testing.assert_allclose(pl[lft.tip], pr[r.tip], atol=1e-12)
        np.testing.assert_allclose(jl[lft.tip], jr[r.tip], atol=1e-12)


@settings(max_examples=25, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), case=st.sampled_from(CASES))
def test_lipschitz_bounds_bound_the_jacobians(paper_hands, seed, case):
    hand = paper_hands[case]
    for digit in hand.digits:
        m = chain_model(hand, digit)
        q = _random_q(m, 64, seed)
        v, jv, _ = m.direction(q)
        assert np.all(np.linalg.norm(jv, axis=1) <= m.direction_lipschitz() + 1e-9)
        _, jac = m.jacobians(q, (m.tip,))
        assert np.all(np.linalg.norm(jac[m.tip], axis=1) <= m.point_lipschitz(m.tip) + 1e-9)
        np.testing.assert_allclose(np.linalg.norm(v, axis=1), 1.0, atol=1e-12)


@pytest.mark.parametrize("case", ["case1", "case4"])
def test_rigid_segments_keep_their_length(paper_hands, case):
    """``rigid_distal_length`` is the distal segment's length at every configuration, and
    ``same_link`` holds for exactly the point pairs whose distance never changes."""
    hand = paper_hands[case]
    rigid = moving = 0
    for digit in hand.digits:
        m = chain_model(hand, digit)
        length = m.rigid_distal_length()
        rigid += length is not None
        assert m.same_link(m.tip, m.tip)
        assert m.same_link(m.distal, m.tip) == (length is not None)
        q = m.lower + np.random.default_rng(1).random((64, m.dof)) * (m.upper - m.lower)
        p = m.positions(q, (m.distal, m.tip, *m.points))
        if length is not None:
            seen = np.linalg.norm(p[m.tip] - p[m.distal], axis=1)
            np.testing.assert_allclose(seen, length, rtol=0, atol=1e-12)
        for a, b in itertools.combinations(m.points, 2):
            spread = np.ptp(np.linalg.norm(p[b] - p[a], axis=1))
            if m.same_link(a, b):
                assert spread < 1e-12, (digit, a, b)
            else:
                moving += spread > 1e-9
    assert rigid > 0  # some digit has a rigid distal segment, or the test checks nothing
    assert moving > 0  # some pair of points on different links moves

"""Converged alignment: proofs that check out in Pinocchio's kinematics, exclusions that a dense
brute-force search confirms, and answers that do not depend on the partner's grid."""

from __future__ import annotations

import dataclasses

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from handpinch.grid import JointGrid
from handpinch.kinematics import frame_positions
from handpinch.measure import _align_cells, alignment
from handpinch.measure.alignment import search_alignment
from handpinch.measure.chain import chain_model
from handpinch.measure.samples import grid_samples, sobol_samples
from handpinch.measure.search import cell_halfwidths

TOL = 1e-6


def _seeds(hand, digit, step):
    return grid_samples(JointGrid.for_digit(hand.digit(digit), step_deg=step)).angles


def _check_proofs(hand, sample, partner, q_a, found, closed=False):
    """Every proof, recomputed with handpinch.kinematics (Pinocchio's placements): parallel within
    the tolerance and overlapping along the sample's direction."""
    ok = np.flatnonzero(found.proven)
    assert np.isnan(found.partner_q[~found.proven]).all()
    q_b = found.partner_q[ok]
    assert np.all(q_b >= partner.lower - 1e-12) and np.all(q_b <= partner.upper + 1e-12)
    pa = frame_positions(hand, sample.digit, q_a[ok], (sample.distal, sample.tip))
    pb = frame_positions(hand, partner.digit, q_b, (partner.distal, partner.tip))
    va = pa[sample.tip] - pa[sample.distal]
    va /= np.linalg.norm(va, axis=1)[:, None]
    vb = pb[partner.tip] - pb[partner.distal]
    vb /= np.linalg.norm(vb, axis=1)[:, None]
    angle = np.arctan2(np.linalg.norm(np.cross(va, vb), axis=1), np.einsum("ni,ni->n", va, vb))
    assert np.all(angle < TOL)
    a = np.sort(np.stack([np.einsum("ni,ni->n", va, pa[sample.distal]), np.einsum("ni,ni->n", va, pa[sample.tip])]), 0)
    b = np.sort(np.stack([np.einsum("ni,ni->n", va, pb[partner.distal]), np.einsum("ni,ni->n", va, pb[partner.tip])]), 0)
    overlap = np.minimum(a[1], b[1]) - np.maximum(a[0], b[0])
    assert np.all(overlap >= 0) if closed else np.all(overlap > 0)


def test_every_proof_checks_out_and_bounds_are_ordered(case1):
    th, ix = chain_model(case1, "thumb"), chain_model(case1, "index")
    q = sobol_samples(th.lower, th.upper, 512, seed=3).angles
    found = search_alignment(q, th, ix, _seeds(case1, "index", 20), angle_tol=TOL)
    assert 0 < found.proven.sum() < q.shape[0]
    assert np.all(found.possible[found.proven])
    _check_proofs(case1, th, ix, q, found)


def test_a_finger_and_its_parallel_copy_are_fully_aligned(case4):
    """The paper's fingers are copies of one another side by side: every index configuration has
    the middle finger's same configuration as an exact, overlapping partner."""
    ix, md = chain_model(case4, "index"), chain_model(case4, "middle")
    q = sobol_samples(ix.lower, ix.upper, 256, seed=4).angles
    found = search_alignment(q, ix, md, _seeds(case4, "middle", 30), angle_tol=TOL)
    assert found.proven.all()
    _check_proofs(case4, ix, md, q, found)


def test_exclusions_agree_with_a_dense_brute_force_search(case1):
    """Against plain loops over a dense grid of the partner: a proven sample has a dense node within
    the dense cell radius (it has an exact partner), and an excluded sample is at least its coarse
    distance minus the coarse cell radius from every dense direction (every point of the box is)."""
    th, ix = chain_model(case1, "thumb"), chain_model(case1, "index")
    q = sobol_samples(th.lower, th.upper, 256, seed=5).angles
    coarse = _seeds(case1, "index", 30)
    found = search_alignment(q, th, ix, coarse, angle_tol=TOL)
    dense = _seeds(case1, "index", 4)

    def directions(model, qq):
        p = model.positions(qq, (model.distal, model.tip))
        v = p[model.tip] - p[model.distal]
        return v / np.linalg.norm(v, axis=1)[:, None]

    va, vd, vc = directions(th, q), directions(ix, dense), directions(ix, coarse)
    nearest = np.array([np.linalg.norm(vd - v, axis=1).min() for v in va])  # plain loops
    nearest_coarse = np.array([np.linalg.norm(vc - v, axis=1).min() for v in va])
    dense_reach = ix.direction_lipschitz() @ cell_halfwidths(dense, ix.lower, ix.upper)
    coarse_reach = ix.direction_lipschitz() @ cell_halfwidths(coarse, ix.lower, ix.upper)
    assert found.proven.any() and (~found.possible).any()
    assert np.all(nearest[found.proven] <= dense_reach + 2 * TOL)
    out = ~found.possible
    assert np.all(nearest[out] > TOL)
    # The samples the whole-cell bound excludes are beyond its reach from every dense direction too.
    far = out & (nearest_coarse > coarse_reach + TOL)
    assert far.any() and np.all(nearest[far] >= nearest_coarse[far] - coarse_reach - 1e-12)


def test_the_answer_does_not_depend_on_the_partner_grid(case1):
    th, ix = chain_model(case1, "thumb"), chain_model(case1, "index")
    q = sobol_samples(th.lower, th.upper, 1024, seed=6).angles
    coarse = search_alignment(q, th, ix, _seeds(case1, "index", 20), angle_tol=TOL)
    fine = search_alignment(q, th, ix, _seeds(case1, "index", 5), angle_tol=TOL)
    # Samples proven on one grid and not the other sit on the solution set's edge; there are few.
    assert abs(int(coarse.proven.sum()) - int(fine.proven.sum())) <= 0.005 * q.shape[0]
    assert fine.possible.sum() <= coarse.possible.sum() + 0.005 * q.shape[0]


def test_pinned_joints_stay_pinned(case1):
    th, ix = chain_model(case1, "thumb"), chain_model(case1, "index")
    q = sobol_samples(th.lower, th.upper, 128, seed=7).angles
    lo = np.tile(ix.lower, (q.shape[0], 1))
    hi = np.tile(ix.upper, (q.shape[0], 1))
    lo[:, 0] = hi[:, 0] = ix.lower[0] + 0.3 * (ix.upper[0] - ix.lower[0])
    found = search_alignment(q, th, ix, _seeds(case1, "index", 20), angle_tol=TOL, partner_lower=lo,
                             partner_upper=hi)
    assert np.allclose(found.partner_q[found.proven, 0], lo[0, 0])


@settings(max_examples=12, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), step=st.sampled_from([20, 30, 45]),
       pair=st.sampled_from([("thumb", "index"), ("index", "thumb"), ("index", "ring")]),
       closed=st.booleans())
def test_lower_never_exceeds_upper(paper_hands, seed, step, pair, closed):
    hand = paper_hands["case4"]
    a, b = chain_model(hand, pair[0]), chain_model(hand, pair[1])
    q = sobol_samples(a.lower, a.upper, 64, seed=seed).angles
    found = search_alignment(q, a, b, _seeds(hand, pair[1], step), angle_tol=TOL,
                             overlap="closed" if closed else "open", seeds=2)
    assert np.all(found.possible[found.proven])
    _check_proofs(hand, a, b, q, found, closed=closed)


def test_bad_options_name_the_option(case1):
    th, ix = chain_model(case1, "thumb"), chain_model(case1, "index")
    q = th.lower[None, :]
    with pytest.raises(ValueError, match="angle_tol"):
        search_alignment(q, th, ix, _seeds(case1, "index", 45), angle_tol=0.5)
    with pytest.raises(ValueError, match="overlap"):
        search_alignment(q, th, ix, _seeds(case1, "index", 45), angle_tol=TOL, overlap="ajar")


def test_a_partner_without_a_distal_direction_aligns_with_nothing(case1):
    """A distal segment of zero length (tip frame at the distal joint) has no direction."""
    th, ix = chain_model(case1, "thumb"), chain_model(case1, "index")
    flat = dataclasses.replace(ix, tip=ix.distal)
    q = sobol_samples(th.lower, th.upper, 32, seed=8).angles
    found = search_alignment(q, th, flat, _seeds(case1, "index", 45), angle_tol=TOL)
    assert not found.proven.any() and not found.possible.any()


def _witnessed(model_a, model_b, q_a, dense_q, angle_tol, closed=False):
    """Plain loops: the samples some dense partner node is aligned with (angle below the
    tolerance, segments overlapping along the sample's direction). A node is a configuration of
    the box, so such a sample has a partner: no exclusion may drop it."""
    pa = model_a.positions(q_a, (model_a.distal, model_a.tip))
    pb = model_b.positions(dense_q, (model_b.distal, model_b.tip))
    vb = pb[model_b.tip] - pb[model_b.distal]
    vb /= np.linalg.norm(vb, axis=1)[:, None]
    out = np.zeros(q_a.shape[0], dtype=bool)
    for i in range(q_a.shape[0]):
        va = pa[model_a.tip][i] - pa[model_a.distal][i]
        va /= np.linalg.norm(va)
        angle = np.arctan2(np.linalg.norm(np.cross(va, vb), axis=1), vb @ va)
        a = sorted((va @ pa[model_a.distal][i], va @ pa[model_a.tip][i]))
        b1, b2 = pb[model_b.distal] @ va, pb[model_b.tip] @ va
        overlap = np.minimum(a[1], np.maximum(b1, b2)) - np.maximum(a[0], np.minimum(b1, b2))
        out[i] = np.any((angle < angle_tol * (1 - 1e-6)) & ((overlap >= 1e-9) if closed else (overlap > 1e-9)))
    return out


PAIRS = [("case4", "thumb", "index"), ("case4", "index", "thumb"), ("case4", "index", "ring"),
         ("case1", "thumb", "little"), ("case1", "middle", "thumb")]


def _exclusion_case(paper_hands, pair, seed, step, angle_tol, n=48):
    hand = paper_hands[pair[0]]
    a, b = chain_model(hand, pair[1]), chain_model(hand, pair[2])
    q = sobol_samples(a.lower, a.upper, n, seed=seed).angles
    with pytest.MonkeyPatch.context() as mp:  # every sample tested, at full strength
        mp.setattr(alignment, "_SPARSE", 0.0)
        mp.setattr(alignment, "_FAR", 0.0)
        mp.setattr(_align_cells, "_BALL", 1 << 30)
        found = search_alignment(q, a, b, _seeds(hand, pair[2], step), angle_tol=angle_tol, seeds=1)
    dense = _seeds(hand, pair[2], 6)
    return found, _witnessed(a, b, q, dense, angle_tol), found.proven


@settings(max_examples=15, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), step=st.sampled_from([20, 30, 45]), pair=st.sampled_from(PAIRS),
       angle_tol=st.floats(0.01, 0.09))
def test_the_cell_exclusion_never_drops_a_witnessed_sample(paper_hands, seed, step, pair, angle_tol):
    """Soundness against brute force: a sample with an aligned dense node, or with a solver proof,
    stays possible, whatever the seed grid; the exclusion decides something (so it is tested)."""
    found, witnessed, proven = _exclusion_case(paper_hands, pair, seed, step, angle_tol)
    assert np.all(found.possible[witnessed])
    assert np.all(found.possible[proven])


def test_the_cell_exclusion_excludes_more_than_the_whole_cell_bound(paper_hands, monkeypatch):
    """Upper bounds only fall: with the cells tested the possible set is a subset of the whole-cell
    bound's, and strictly smaller on Case 4's thumb against its index."""
    hand = paper_hands["case4"]
    a, b = chain_model(hand, "thumb"), chain_model(hand, "index")
    q = sobol_samples(a.lower, a.upper, 256, seed=11).angles
    seeds = _seeds(hand, "index", 30)
    with_cells = search_alignment(q, a, b, seeds, angle_tol=TOL)
    monkeypatch.setattr(_align_cells, "_BALL", 0)  # no row tested: the whole-cell bound alone
    without = search_alignment(q, a, b, seeds, angle_tol=TOL)
    assert np.array_equal(with_cells.proven, without.proven)
    assert np.all(without.possible[with_cells.possible])
    assert with_cells.possible.sum() < without.possible.sum()


@pytest.mark.parametrize("shrink", [0.5, 0.8])
def test_a_broken_cell_test_is_caught(paper_hands, monkeypatch, shrink):
    """The soundness check can fail: a cell test that reads its cells as smaller than they are
    (the first-order test without its remainder, the Lipschitz radii shrunk) drops witnessed
    samples."""
    holds = _align_cells.holds

    def broken(rows, cells, r, c, h, chord_tol, at=None):
        return holds(rows, cells, r, c, h * shrink, chord_tol, at)

    monkeypatch.setattr(_align_cells, "holds", broken)
    monkeypatch.setattr(_align_cells, "_REMAINDER", 0.0)
    caught = 0
    for pair in PAIRS:
        found, witnessed, _ = _exclusion_case(paper_hands, pair, 1, 45, 0.05)
        caught += int(np.sum(witnessed & ~found.possible))
    assert caught > 0


@pytest.mark.parametrize("hand_name", ["case1", "case4"])
def test_the_direction_taylor_remainder_is_bounded(paper_hands, hand_name):
    """The remainder the first-order cell test allows: |v(c + dq) - v(c) - J dq| <= 0.75 A^2 with
    A = direction_lipschitz . |dq| (the bound the module derives; it uses a larger constant)."""
    hand = paper_hands[hand_name]
    rng = np.random.default_rng(5)
    for digit in hand.digits:
        m = chain_model(hand, digit)
        c = rng.uniform(m.lower, m.upper, size=(2000, m.dof))
        dq = rng.uniform(-1, 1, size=c.shape) * rng.choice([0.05, 0.2, 0.6], size=(c.shape[0], 1))
        v, jv, _ = m.direction(c)
        v2 = m.direction(c + dq)[0]
        err = np.linalg.norm(v2 - v - np.einsum("nik,nk->ni", jv, dq), axis=1)
        amp = np.abs(dq) @ m.direction_lipschitz()
        assert np.all(err <= 0.75 * amp**2 + 1e-12)
        assert _align_cells._REMAINDER >= 0.75

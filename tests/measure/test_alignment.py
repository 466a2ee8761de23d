"""Converged alignment: proofs that check out in Pinocchio's kinematics, exclusions that a dense
brute-force search confirms, and answers that do not depend on the partner's grid."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from handpinch.grid import JointGrid
from handpinch.kinematics import frame_positions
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
    assert np.all(nearest_coarse[out] > coarse_reach + TOL)
    assert np.all(nearest[out] >= nearest_coarse[out] - coarse_reach - 1e-12)
    assert np.all(nearest[out] > TOL)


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

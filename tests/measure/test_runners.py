"""The converged measure through ``handpinch.evaluate``: shapes, bounds, reproducibility, and
proofs that survive a results file."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from handpinch import load_hand, paper
from handpinch.evaluate import evaluate
from handpinch.kinematics import frame_positions
from handpinch.results_io import load_results, save_results

MODELS = Path(__file__).resolve().parents[1] / "models"


@pytest.fixture(scope="module")
def converged(paper_hands):
    return evaluate(paper_hands["case1"], pinches=["alignment", "no_thumb"], measure="converged",
                    samples=256, seed=3, step_deg=30)


def test_every_digit_has_ordered_bounds_and_an_error_bar(converged):
    for pinch in ("alignment", "no_thumb"):
        p = converged.pinches[pinch]
        assert p.measure == "converged"
        for name, r in p.digits.items():
            assert r.evaluated == 256 and r.samples.shape == (256, len(r.grid.joints)), name
            assert r.ratio_low == r.ratio <= r.ratio_high
            assert np.all(r.possible[r.mask])
            assert np.isfinite(r.stderr) and r.stderr >= 0


def test_the_thumb_is_detected_where_one_finger_proves_it(converged):
    p = converged.pinches["alignment"]
    thumb = p.digits["thumb"]
    assert np.array_equal(thumb.mask, np.logical_or.reduce(list(thumb.by_partner.values())))
    for f, q in thumb.partner_q.items():
        assert np.isnan(q[~thumb.by_partner[f]]).all() and np.isfinite(q[thumb.by_partner[f]]).all()


def test_a_results_file_gives_back_every_proof(converged, case1, tmp_path):
    """Each proven sample comes back from the .npz with a partner configuration whose distal
    phalanx is parallel to the sample's, recomputed with the hand's kinematics."""
    back = load_results(save_results(converged, tmp_path / "r.npz"))
    back.check_hand(case1)
    r = back.pinches["alignment"].digits["index"]
    ok = np.flatnonzero(r.mask)
    assert ok.size > 0
    pa = frame_positions(case1, "index", r.samples[ok])
    pb = frame_positions(case1, "thumb", r.partner_q["thumb"][ok])
    d = case1.digit("index"), case1.digit("thumb")
    va = pa[d[0].tip] - pa[d[0].distal]
    vb = pb[d[1].tip] - pb[d[1].distal]
    cos = np.einsum("ni,ni->n", va, vb) / np.linalg.norm(va, axis=1) / np.linalg.norm(vb, axis=1)
    assert np.all(cos > np.cos(2e-6))


def test_the_same_seed_gives_the_same_answer_and_another_seed_other_samples(case1, converged):
    again = evaluate(case1, pinches=["alignment"], measure="converged", samples=256, seed=3, step_deg=30)
    other = evaluate(case1, pinches=["alignment"], measure="converged", samples=256, seed=4, step_deg=30)
    a, b, c = (e.pinches["alignment"].digits["thumb"] for e in (converged, again, other))
    assert np.array_equal(a.samples, b.samples) and np.array_equal(a.mask, b.mask)
    assert not np.array_equal(a.samples, c.samples)


def test_samples_none_makes_the_grid_the_sample_set(case1):
    ev = evaluate(case1, pinches=["alignment"], measure="converged", step_deg=30, samples=None)
    r = ev.pinches["alignment"].digits["thumb"]
    assert r.samples is None and r.evaluated == r.grid.size and np.isnan(r.stderr)


def test_without_samples_each_digit_gets_the_default_sobol_set(case1):
    ev = evaluate(case1, pinches=["alignment"], measure="converged", step_deg=30)
    r = ev.pinches["alignment"].digits["thumb"]
    assert r.samples is not None and r.evaluated == paper.CONVERGED_DEFAULT_SAMPLES
    assert ev.settings.measure.samples == paper.CONVERGED_DEFAULT_SAMPLES and np.isfinite(r.stderr)


def test_digits_sharing_a_driver_pair_only_at_its_value():
    """One spread joint driving the index and the middle finger: in no-thumb pinch each proof's
    partner has the sample's value of it."""
    hand = load_hand(MODELS / "coupled_spread.urdf")
    ev = evaluate(hand, pinches=["no_thumb"], measure="converged", samples=128, step_deg=30)
    p = ev.pinches["no_thumb"]
    shared_checked = 0
    for name, r in p.digits.items():
        for partner, q in r.partner_q.items():
            shared = [j for j in hand.digit(partner).joints if j in hand.digit(name).joints]
            for j in shared:
                ok = np.isfinite(q[:, 0])
                a = r.samples[ok, hand.digit(name).joints.index(j)]
                b = q[ok, hand.digit(partner).joints.index(j)]
                np.testing.assert_array_equal(a, b)
                shared_checked += 1
    assert shared_checked > 0

"""The paper measure's ``sampling_limited`` flag: its tolerance against its grids' own error."""

from __future__ import annotations

import math

import numpy as np

from handpinch.evaluate import evaluate
from handpinch.grid import JointGrid
from handpinch.kinematics import sample_digit
from handpinch.measure.limits import sampling_check
from handpinch.measure.search import halfwidths
from handpinch.results_io import load_results, save_results
from handpinch.settings import Settings


def test_the_paper_settings_are_sampling_limited_and_a_loose_tolerance_is_not(case1):
    ev = evaluate(case1, pinches=["alignment", "tip"], resolution="res1")
    assert all(p.sampling.sampling_limited for p in ev.pinches.values())
    loose = evaluate(case1, pinches=["alignment"], resolution="res1", eps=1 - math.cos(0.5))
    assert not loose.pinches["alignment"].sampling.sampling_limited
    assert ev.to_dict()["sampling"]["alignment"]["sampling_limited"] is True


def test_the_grid_error_shrinks_as_the_grid_is_refined(case1):
    digits = ("thumb", *case1.fingers)
    errors = [sampling_check(case1, "alignment", digits, Settings(resolution=r)).grid_error
              for r in ("res1", "res2", "res3")]
    assert errors[0] > errors[1] > errors[2] > 0


def test_the_grid_error_bounds_what_neighbouring_nodes_show(case1):
    """Directions of neighbouring grid nodes differ by at most twice the half-cell bound."""
    d = case1.digit("index")
    grid = JointGrid.for_digit(d, "res1")
    s = sample_digit(case1, "index", grid)
    v = s.tip - s.distal
    v = (v / np.linalg.norm(v, axis=1)[:, None]).reshape(*grid.shape, 3)
    check = sampling_check(case1, "alignment", ["index"], Settings(resolution="res1"))
    for axis in range(len(grid.shape)):
        step = np.linalg.norm(np.diff(v, axis=axis), axis=-1).max(initial=0.0)
        assert step <= 2 * check.grid_error + 1e-12
    assert np.all(halfwidths(grid.values, d.lower, d.upper) > 0)


def test_the_flag_survives_a_results_file(case1, tmp_path):
    ev = evaluate(case1, pinches=["alignment"], step_deg=30)
    back = load_results(save_results(ev, tmp_path / "r.npz"))
    assert back.pinches["alignment"].sampling == ev.pinches["alignment"].sampling


def test_the_converged_measure_has_no_such_flag(case1):
    ev = evaluate(case1, pinches=["alignment"], measure="converged", samples=64, step_deg=30)
    assert ev.pinches["alignment"].sampling is None and ev.to_dict()["sampling"] == {}

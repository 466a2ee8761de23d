"""Designs: a grid is the product of the values, sobol and random are seeded and in range."""

from __future__ import annotations

import itertools

import numpy as np
import pytest

from handpinch.sweep import read_sweep
from handpinch.sweep.design import points
from handpinch.sweep.report import pareto_front

from .conftest import XACRO


def _spec(tmp_path, design: str):
    path = tmp_path / "s.yaml"
    path.write_text(f"""
model: {XACRO}
parameters:
  finger_a3: {{range: [0.2, 0.3], samples: 3}}
  finger_dof: {{values: [3, 4]}}
design: {design}
""", encoding="utf-8")
    return read_sweep(path)


def test_a_grid_is_the_cartesian_product(tmp_path):
    pts = points(_spec(tmp_path, "grid"))
    want = list(itertools.product([0.2, 0.25, 0.3], [3, 4]))
    assert [p["finger_dof"] for p in pts] == [w[1] for w in want]
    assert [p["finger_a3"] for p in pts] == pytest.approx([w[0] for w in want])


@pytest.mark.parametrize("kind", ["sobol", "random"])
def test_sampled_designs_are_seeded_and_in_range(tmp_path, kind):
    a = points(_spec(tmp_path, f"{{type: {kind}, n: 16, seed: 3}}"))
    b = points(_spec(tmp_path, f"{{type: {kind}, n: 16, seed: 3}}"))
    c = points(_spec(tmp_path, f"{{type: {kind}, n: 16, seed: 4}}"))
    assert a == b and a != c and len(a) == 16
    assert all(0.2 <= p["finger_a3"] <= 0.3 and p["finger_dof"] in (3, 4) for p in a)
    assert {p["finger_dof"] for p in a} == {3, 4}


def test_the_pareto_front_is_the_set_no_other_point_dominates():
    rng = np.random.default_rng(0)
    for _ in range(20):
        v = rng.integers(0, 5, size=(12, 2)).astype(float)
        v[rng.integers(0, 12)] = np.nan
        goals = ("max", "min")
        front = pareto_front(v, goals)
        s = v * [1, -1]
        for i in range(len(v)):
            dominated = any(np.all(s[j] >= s[i]) and np.any(s[j] > s[i]) for j in range(len(v))
                            if not np.isnan(s[j]).any())
            assert front[i] == (not np.isnan(s[i]).any() and not dominated)

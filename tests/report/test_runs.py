"""The runs of a reproduction: computed together on several processes, the same as one by one."""

from __future__ import annotations

import numpy as np
import pytest

from handpinch import paper
from handpinch.parallel import can_fork
from handpinch.report.runs import Run, Runs, weight
from handpinch.settings import Settings


def _runs() -> Runs:
    runs = Runs()
    runs.add("a", Run("case1", Settings(resolution="res1", eps=paper.ALIGNMENT_EPS), ("alignment", "no_thumb"), "a"))
    runs.add("tip", Run("case1", Settings(resolution="res1"), ("tip",), "tip"))
    runs.add("conv", Run("case1", Settings(resolution="res1", measure="converged", samples=64, replicates=2),
                         ("alignment",), "conv"))
    return runs


def _masks(ev):
    return {(p, d): r.mask for p, pr in ev.pinches.items() for d, r in pr.digits.items()}


@pytest.mark.skipif(not can_fork(), reason="needs forked worker processes")
def test_two_processes_give_the_evaluations_of_one(paper_hands):
    one, two = _runs(), _runs()
    lines: list[str] = []
    one.compute(paper_hands, jobs=1)
    two.compute(paper_hands, jobs=2, log=lines.append)
    assert set(one.done) == set(two.done) == {"a", "tip", "conv"}
    assert not one.wanted and not two.wanted
    for key in one.done:
        a, b = _masks(one.get(key)), _masks(two.get(key))
        assert a.keys() == b.keys() and a
        for k in a:
            np.testing.assert_array_equal(a[k], b[k], err_msg=f"{key} {k}")
    assert sorted(line.split(":")[0] for line in lines) == ["a", "conv", "tip"]
    assert two.total(["a", "tip", "a"]) == pytest.approx(two.seconds["a"] + two.seconds["tip"])


def test_a_run_asked_for_twice_or_given_is_computed_once(paper_hands):
    runs = _runs()
    given = Runs()
    given.compute(paper_hands)  # nothing wanted: nothing done
    assert not given.done
    runs.done["a"] = "given"  # type: ignore[assignment]
    assert runs.add("a", Run("case4", Settings(), ("tip",), "other")) == "a"
    assert runs.has("a") and runs.get("a") == "given"
    runs.add("tip", Run("case4", Settings(), ("tip",), "other"))
    assert runs.wanted["tip"].case == "case1"  # the first request stands


def test_weight_grows_with_the_grids_the_tolerance_and_the_samples(paper_hands):
    def w(case, **options):
        return weight(paper_hands[case], Run(case, Settings(**options), ("alignment",), ""))

    assert w("case4", resolution="res2") > w("case4", resolution="res1") > w("case1", resolution="res1") > 0
    assert w("case1", resolution="res1", eps=1e-3) > w("case1", resolution="res1")
    assert w("case1", resolution="res1", measure="converged", samples=256) \
        > w("case1", resolution="res1", measure="converged", samples=64)

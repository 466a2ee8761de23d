"""Box-constrained Levenberg-Marquardt: the compiled iteration against the numpy definition, bit
for bit, on problems with bounds that bind, rows that cannot be solved and rows that are nan;
and whole converged searches run with either solver."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from handpinch.measure.chain import chain_model
from handpinch.measure.solve import Solution, box_least_squares
from reference.least_squares import box_least_squares as reference_solve


def _same(a: Solution, b: Solution) -> None:
    for name in ("q", "cost", "iterations", "start"):
        x, y = getattr(a, name), getattr(b, name)
        assert np.array_equal(x, y, equal_nan=True), name


def _reach(model, targets: np.ndarray):
    """Residual: the digit's tip minus a target per problem (3 residuals, k unknowns)."""

    def fun(q: np.ndarray, rows: np.ndarray):
        pos, jac = model.jacobians(q, (model.tip,))
        return pos[model.tip] - targets[rows], jac[model.tip]

    return fun


def _problem(hand, digit: str, n: int, seed: int):
    m = chain_model(hand, digit)
    rng = np.random.default_rng(seed)
    span = m.upper - m.lower
    goal = m.positions(m.lower + rng.random((n, m.dof)) * span, (m.tip,))[m.tip]
    goal[: n // 3] += 3.0 * hand.hand_length  # out of reach: the bounds bind, the rows end unsolved
    q0 = m.lower - 0.2 * span + rng.random((n, m.dof)) * 1.4 * span
    if n > 2:
        q0[1] = np.nan  # a row whose residual is nan from the start
    return m, _reach(m, goal), q0


@pytest.mark.parametrize("case, digit", [("case1", "thumb"), ("case4", "index"), ("case4", "thumb")])
def test_compiled_solver_equals_the_numpy_solver(paper_hands, case, digit):
    m, fun, q0 = _problem(paper_hands[case], digit, 300, 1)
    tol = 1e-9 * paper_hands[case].hand_length
    fast = box_least_squares(fun, q0, m.lower, m.upper, tol=tol, max_iter=40)
    slow = reference_solve(fun, q0, m.lower, m.upper, tol=tol, max_iter=40)
    _same(fast, slow)
    solved = fast.cost < tol
    # Not vacuous: reachable targets are met, unreachable ones are not, and a bound binds.
    assert solved[300 // 3:].mean() > 0.8 and not solved[: 300 // 3].any()
    assert np.any((fast.q == m.lower) | (fast.q == m.upper))
    assert np.all((fast.q >= m.lower) & (fast.q <= m.upper) | np.isnan(fast.q))


@settings(max_examples=25, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 30), iters=st.integers(0, 12),
       digit=st.sampled_from(["thumb", "index", "little"]), per_row=st.booleans())
def test_compiled_solver_equals_the_numpy_solver_property(paper_hands, seed, n, iters, digit, per_row):
    hand = paper_hands["case4"]
    m, fun, q0 = _problem(hand, digit, n, seed)
    lo, hi = m.lower, m.upper
    if per_row:  # per-problem boxes, one joint pinned
        lo, hi = np.tile(lo, (n, 1)), np.tile(hi, (n, 1))
        lo[:, 0] = hi[:, 0] = m.lower[0] + np.random.default_rng(seed).random(n) * (m.upper[0] - m.lower[0])
    tol = 1e-9 * hand.hand_length
    _same(box_least_squares(fun, q0, lo, hi, tol=tol, max_iter=iters),
          reference_solve(fun, q0, lo, hi, tol=tol, max_iter=iters))


def test_solver_rows_do_not_depend_on_their_batch(case4):
    m, fun, q0 = _problem(case4, "index", 60, 3)
    whole = box_least_squares(fun, q0, m.lower, m.upper, tol=1e-12)
    for part in (slice(0, 7), slice(7, 60)):
        rows = np.arange(60)[part]
        alone = box_least_squares(lambda q, idx, rows=rows: fun(q, rows[idx]), q0[part], m.lower, m.upper, tol=1e-12)
        for name in ("q", "cost", "iterations"):
            assert np.array_equal(getattr(alone, name), getattr(whole, name)[part], equal_nan=True), name


def _swap(monkeypatch, modules):
    for module in modules:
        monkeypatch.setattr(module, "box_least_squares", reference_solve)


@pytest.mark.parametrize("pinch", ["alignment", "tip", "lateral"])
def test_searches_are_the_same_with_the_numpy_solver(case1, monkeypatch, pinch):
    from handpinch.grid import JointGrid
    from handpinch.measure import _tip_parts, alignment, lateral
    from handpinch.measure.samples import grid_samples, sobol_samples

    thumb, index = chain_model(case1, "thumb"), chain_model(case1, "index")
    q = sobol_samples(thumb.lower, thumb.upper, 48, seed=11).angles
    nodes = grid_samples(JointGrid.for_digit(case1.digit("index"), step_deg=30.0)).angles
    spans = case1.span_m(np.round(np.arange(8) * 0.1, 10))

    def run():
        if pinch == "alignment":
            return alignment.search_alignment(q, thumb, index, nodes, angle_tol=1e-6)
        if pinch == "tip":
            from handpinch.measure.tip import search_tip
            return search_tip(q, thumb, index, nodes, spans, sample_is_thumb=True, contact_tol=case1.span_m(1e-9))
        return lateral.search_lateral(q, thumb, index, nodes, spans, sample_is_thumb=True)

    fast = run()
    _swap(monkeypatch, (alignment, _tip_parts, lateral))
    slow = run()
    assert np.asarray(fast.proven).any()  # not vacuous
    for name in ("proven", "possible", "partner_q", "angle", "overlap"):
        if hasattr(fast, name):
            assert np.array_equal(getattr(fast, name), getattr(slow, name), equal_nan=True), name

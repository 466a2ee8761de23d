"""Cell subdivision: it never drops a row that has a solution, halving more only drops more, and
each row is answered on its own."""

from __future__ import annotations

import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st

from handpinch.measure.cells import refine_cells

LIP = np.array([2.0, 1.0])  # |d p / d q_j| of the two-link arm below


def arm(q: np.ndarray) -> np.ndarray:
    """Tip of a planar arm with links 1 and 1: Lipschitz 2 in q0 and 1 in q1."""
    a, b = q[:, 0], q[:, 0] + q[:, 1]
    return np.column_stack([np.cos(a) + np.cos(b), np.sin(a) + np.sin(b)])


def grid_cells(step: float):
    v = np.arange(0.0, 1.0 + 1e-12, step)
    centres = np.array(np.meshgrid(v, v, indexing="ij")).reshape(2, -1).T
    return centres, np.full(2, step / 2)


def problem(targets: np.ndarray, tol: float, step: float):
    """Rows = targets; cells = the grid nodes each row's first-level test keeps."""
    centres, half = grid_cells(step)

    def keep(rows, c, h):
        return np.linalg.norm(arm(c) - targets[rows], axis=1) <= LIP @ h + tol

    rr = np.repeat(np.arange(targets.shape[0]), centres.shape[0])
    cc = np.tile(centres, (targets.shape[0], 1))
    k = keep(rr, cc, half)
    return rr[k], cc[k], half, keep


targets_st = st.lists(st.tuples(st.floats(-0.5, 2.0), st.floats(-0.5, 2.0)), min_size=1, max_size=6)


@settings(max_examples=40, deadline=None)
@given(targets_st, st.floats(1e-3, 0.2), st.sampled_from([0.5, 0.25, 0.2]), st.integers(0, 5))
def test_never_drops_a_row_with_a_solution(targets, tol, step, depth):
    t = np.array(targets)
    rows, centres, half, keep = problem(t, tol, step)
    still = refine_cells(t.shape[0], rows, centres, half, keep, depth=depth, cap=1 << 20)
    # Brute force: a dense sample of the box [0, 1]^2 (cells reach beyond it by half a step,
    # so a point solving inside the box is certainly in some cell).
    d = np.linspace(0.0, 1.0, 201)
    q = np.array(np.meshgrid(d, d, indexing="ij")).reshape(2, -1).T
    dist = np.linalg.norm(arm(q)[None] - t[:, None], axis=2).min(axis=1)
    assert np.all(still[dist <= tol])


@settings(max_examples=30, deadline=None)
@given(targets_st, st.floats(1e-3, 0.1), st.integers(0, 4))
def test_deeper_drops_more_and_rows_are_independent(targets, tol, depth):
    t = np.array(targets)
    rows, centres, half, keep = problem(t, tol, 0.25)
    a = refine_cells(t.shape[0], rows, centres, half, keep, depth=depth, cap=1 << 20)
    b = refine_cells(t.shape[0], rows, centres, half, keep, depth=depth + 1, cap=1 << 20)
    assert np.all(a >= b)
    for i in range(t.shape[0]):
        sel = rows == i
        one = refine_cells(1, np.zeros(sel.sum(), dtype=np.int64), centres[sel], half, keep_for(t[i:i + 1], tol),
                           depth=depth, cap=1 << 20)
        assert one[0] == a[i]


def keep_for(t, tol):
    def keep(rows, c, h):
        return np.linalg.norm(arm(c) - t[rows], axis=1) <= LIP @ h + tol
    return keep


def test_it_excludes_what_the_grid_cannot():
    # A target just outside the reachable annulus (|p| <= 2): the grid's cells keep it, a few
    # halvings drop it; a reachable target stays.
    t = np.array([[1.5, 1.5], [1.2, 1.5]])
    rows, centres, half, keep = problem(t, 1e-3, 0.25)
    assert set(rows.tolist()) == {0, 1}
    still = refine_cells(2, rows, centres, half, keep, depth=8, cap=1 << 20)
    assert still.tolist() == [False, True]


def test_cap_leaves_a_row_open():
    t = np.array([[1.5, 1.5]])
    rows, centres, half, keep = problem(t, 1e-3, 0.25)
    assert refine_cells(1, rows, centres, half, keep, depth=8, cap=4).tolist() == [True]


def test_no_cells_no_row_and_zero_width_joints_are_not_split():
    seen = []

    def keep(rows, c, h):
        seen.append(h.copy())
        return np.ones(rows.size, dtype=bool)

    assert refine_cells(3, np.zeros(0, dtype=np.int64), np.zeros((0, 2)), np.ones(2), keep, depth=2, cap=99).tolist() \
        == [False, False, False]
    out = refine_cells(2, np.array([1]), np.zeros((1, 2)), np.array([0.5, 0.0]), keep, depth=2, cap=99)
    assert out.tolist() == [False, True]
    assert [h.tolist() for h in seen] == [[0.25, 0.0], [0.125, 0.0]]


def test_children_cover_the_cell_in_bit_order():
    from handpinch.measure.cells import children

    kids, half = children(np.array([[1.0, 5.0, 2.0]]), np.array([0.5, 0.0, 0.25]))
    assert half.tolist() == [0.25, 0.0, 0.125]
    # Child b is on the upper side along the i-th split joint where bit (j - 1 - i) of b is set.
    assert kids.tolist() == [[0.75, 5.0, 1.875], [0.75, 5.0, 2.125], [1.25, 5.0, 1.875], [1.25, 5.0, 2.125]]

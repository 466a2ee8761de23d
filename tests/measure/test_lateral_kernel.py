"""The compiled lateral polygon and its enclosure against the numpy definitions, bit for bit."""

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from handpinch.measure._lateral_polygon import Segs, bounds, enclosure, intervals, polygon


def _same(a: np.ndarray, b: np.ndarray) -> bool:
    return np.array_equal(a, b, equal_nan=a.dtype.kind == "f")


def _check(t: Segs, i: Segs, rho: float) -> None:
    with np.errstate(all="ignore"):
        ref, ref_b = polygon(t, i, rho), enclosure(t, i, rho)
    for name, x, y in zip(("feasible", "lo", "hi", "s_lo", "s_hi"), ref, intervals(t, i, rho), strict=True):
        assert _same(x, y), name
    for name, x, y in zip(("feasible", "lo", "hi"), ref_b, bounds(t, i, rho), strict=True):
        assert _same(x, y), name


def _pairs(rng: np.random.Generator, n: int, rounded: bool) -> tuple[Segs, Segs]:
    p0, u, q0, w = rng.normal(size=(n, 3)), rng.normal(size=(n, 3)) / 2, rng.normal(size=(n, 3)) / 2, rng.normal(size=(n, 3)) / 2
    if rounded:  # ties, segments along an axis or of zero length, which take the special branches
        p0, u, q0, w = (np.round(v, 1) for v in (p0, u, q0, w))
        u[::7], w[::11], u[::5, 0], w[::3, 1] = 0.0, 0.0, 0.0, 0.0
    return Segs(p0, u), Segs(q0, w)


def test_kernel_equals_numpy_on_random_and_degenerate_pairs():
    rng = np.random.default_rng(3)
    for rounded in (False, True):
        t, i = _pairs(rng, 50_000, rounded)
        for rho in (-1e-12, 0.0, 0.03):
            _check(t, i, rho)


def test_kernel_takes_strided_rows():
    rng = np.random.default_rng(4)
    t, i = _pairs(rng, 400, False)
    ts, is_ = Segs(t.p0[::2], t.u[::2]), Segs(i.p0[1::2], i.u[1::2])  # views, not copies
    _check(ts, is_, 0.01)


coord = st.floats(-1.0, 1.0, allow_nan=False).map(lambda x: round(x, 3))
vec = st.lists(coord, min_size=12, max_size=12)


@settings(max_examples=200, deadline=None)
@given(rows=st.lists(vec, min_size=1, max_size=8), rho=st.sampled_from([-1e-9, 0.0, 0.05, 0.5]))
def test_kernel_equals_numpy_property(rows, rho):
    a = np.array(rows, dtype=float).reshape(-1, 4, 3)
    _check(Segs(a[:, 0], a[:, 1]), Segs(a[:, 2], a[:, 3]), rho)


def _search(case, sample_is_thumb: bool, n: int, seed: int, step: float, spans):
    from handpinch.grid import JointGrid
    from handpinch.measure.chain import chain_model
    from handpinch.measure.lateral import search_lateral
    from handpinch.measure.samples import grid_samples, sobol_samples

    thumb, index = chain_model(case, "thumb"), chain_model(case, "index")
    sample, partner = (thumb, index) if sample_is_thumb else (index, thumb)
    q = sobol_samples(sample.lower, sample.upper, n, seed=seed).angles
    nodes = grid_samples(JointGrid.for_digit(case.digit(partner.digit), step_deg=step)).angles
    return search_lateral(q, sample, partner, nodes, spans, sample_is_thumb=sample_is_thumb)


def _assert_same_search(a, b) -> None:
    for name in ("proven", "possible", "partner_q"):
        assert np.array_equal(getattr(a, name), getattr(b, name), equal_nan=True), name
    for name in ("s1", "s2"):
        assert np.array_equal(a.extra[name], b.extra[name], equal_nan=True), name


@pytest.mark.parametrize(("sample_is_thumb", "step", "spans"), [
    (True, 30.0, np.array([0.0, 0.1, 0.2, 0.3, 0.5, 0.7])),
    (False, 20.0, np.array([0.05, 0.1, 0.15, 0.2, 0.25, 0.3])),
    (True, 20.0, np.array([0.02, 0.13, 0.4])),  # not evenly spaced: the spans are searched for
])
def test_compiled_node_pass_equals_the_numpy_pass(case1, monkeypatch, sample_is_thumb, step, spans):
    from handpinch.measure import _lateral_search
    from reference.lateral_node_pass import pairs

    fast = _search(case1, sample_is_thumb, 96, 5, step, spans)
    monkeypatch.setattr(_lateral_search, "_pairs", pairs)
    slow = _search(case1, sample_is_thumb, 96, 5, step, spans)
    assert fast.proven.any() and (fast.possible & ~fast.proven).any()  # not vacuous
    _assert_same_search(fast, slow)


@settings(max_examples=16, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**16), sample_is_thumb=st.booleans(), step=st.sampled_from([25.0, 40.0]),
       numpy_parts=st.sampled_from([("_pairs",), ("_candidates", "_pairs")]))
def test_compiled_node_pass_equals_the_numpy_pass_property(case1, monkeypatch, seed, sample_is_thumb, step,
                                                           numpy_parts):
    """Whole searches with the numpy node pass, or the numpy screen and node pass, in place of
    the compiled ones."""
    from handpinch.measure import _lateral_search
    from reference import lateral_node_pass

    twin = {"_pairs": lateral_node_pass.pairs, "_candidates": lateral_node_pass.candidates}
    spans = np.array([0.0, 0.1, 0.2, 0.3, 0.4])
    fast = _search(case1, sample_is_thumb, 16, seed, step, spans)
    with monkeypatch.context() as m:
        for name in numpy_parts:
            m.setattr(_lateral_search, name, twin[name])
        slow = _search(case1, sample_is_thumb, 16, seed, step, spans)
    _assert_same_search(fast, slow)


@settings(max_examples=40, deadline=None, suppress_health_check=[HealthCheck.function_scoped_fixture])
@given(seed=st.integers(0, 2**31 - 1), rows_thumb=st.booleans(), n=st.integers(1, 40),
       digit=st.sampled_from(["thumb", "index"]))
def test_compiled_residual_equals_the_numpy_residual(case1, seed, rows_thumb, n, digit):
    """The least-squares residual and its Jacobian, compiled and in numpy, on random unknowns,
    fixed segments and spans (some zero, where the difference vector is the residual)."""
    from types import SimpleNamespace

    from handpinch.measure import lateral
    from handpinch.measure.chain import chain_model
    from reference.lateral_residual import residual

    rng = np.random.default_rng(seed)
    chain = chain_model(case1, digit)
    frames = (chain.distal, chain.tip) if digit == "thumb" else tuple(chain.points[-2:])
    partner = SimpleNamespace(chain=chain, frames=frames)
    problem = SimpleNamespace(rows_thumb=rows_thumb)
    big = n + 5
    fixed = Segs(rng.normal(size=(big, 3)) * 0.05, rng.normal(size=(big, 3)) * 0.03)
    fixed.u[::4, 0] = 0.0  # a fixed segment along y-z: its x range is a point
    d = np.where(rng.random(big) < 0.3, 0.0, rng.random(big) * 0.05)
    idx = rng.integers(0, big, n)
    span = chain.upper - chain.lower
    x = np.concatenate([chain.lower + rng.random((n, chain.dof)) * span, rng.random((n, 2)) * 1.2 - 0.1], axis=1)
    got = lateral._residual(problem, partner, fixed, d, 2e-9)(x, idx)
    want = residual(problem, partner, fixed, d, 2e-9)(x, idx)
    for name, a, b in zip(("r", "jr"), got, want, strict=True):
        assert np.array_equal(a, b), name
    assert (got[0][:, 1:4] > 0).any() or n < 5  # hinges active somewhere: the branches are taken


@pytest.mark.parametrize("sample_is_thumb", [True, False])
def test_search_is_the_same_with_the_numpy_residual(case1, monkeypatch, sample_is_thumb):
    from handpinch.measure import lateral
    from reference.lateral_residual import residual

    spans = np.array([0.0, 0.1, 0.2, 0.3, 0.5])
    fast = _search(case1, sample_is_thumb, 64, 9, 30.0, spans)
    monkeypatch.setattr(lateral, "_residual", residual)
    slow = _search(case1, sample_is_thumb, 64, 9, 30.0, spans)
    assert fast.proven.any()
    _assert_same_search(fast, slow)


@pytest.mark.parametrize(("sample_is_thumb", "step", "spans"), [
    (True, 30.0, np.array([0.0, 0.1, 0.2, 0.3, 0.5, 0.7])),
    (False, 20.0, np.array([0.05, 0.1, 0.15, 0.2, 0.25, 0.3])),
    (True, 20.0, np.array([0.02, 0.13, 0.4])),  # not evenly spaced: the spans are searched for
])
@pytest.mark.parametrize("tree", ["default", "always", "always, walking every chunk"])
def test_compiled_screen_equals_the_numpy_screen(case1, monkeypatch, sample_is_thumb, step, spans, tree):
    """The compiled screen, pruning by its tree or not, finds the numpy screen's pairs in order.
    ``always``: a tree of small leaves on every call, however few the nodes, a row walking it
    again only when its open spans changed; or on every call."""
    from handpinch.measure import _lateral_search
    from reference.lateral_node_pass import candidates

    walks = []
    if tree != "default":
        monkeypatch.setattr(_lateral_search, "TREE_LEAF", 4)
        monkeypatch.setattr(_lateral_search, "TREE_MIN", 2)
        monkeypatch.setattr(_lateral_search, "TREE_WORTH", 0.0)
        if tree == "always":
            keep = _lateral_search._walks
            monkeypatch.setattr(_lateral_search, "_walks", lambda p, n: walks.append(keep(p, n)) or walks[-1])
        else:
            monkeypatch.setattr(_lateral_search, "_WALKS", 0)
    seen, pruned = [], []
    fast = _search(case1, sample_is_thumb, 96, 5, step, spans)
    original = _lateral_search._candidates

    def both(p, *args):  # the numpy screen's pairs, checked against the compiled screen's on the way
        got, want = original(p, *args), candidates(p, *args)
        seen.append(got[0].size)
        pruned.append(p.tree is not None)
        assert all(np.array_equal(a, b) for a, b in zip(got, want, strict=True))
        return want

    monkeypatch.setattr(_lateral_search, "_candidates", both)
    slow = _search(case1, sample_is_thumb, 96, 5, step, spans)
    assert sum(seen) > 0
    if tree != "default":
        assert any(pruned)  # not vacuous: the calls compared ran with a tree
    if tree == "always":
        assert any(np.any(w[3] >= 0) for w in walks)  # and rows kept their walks between chunks
    _assert_same_search(fast, slow)


@settings(max_examples=60, deadline=None)
@given(seed=st.integers(0, 2**31 - 1), n=st.integers(1, 400), leaf=st.sampled_from([1, 3, 8, 64]),
       rounded=st.booleans())
def test_tree_bounds_hold_every_member(seed, n, leaf, rounded):
    """Every group's bounds hold each member below it: its x and y ranges inside the group's,
    its midpoint distance plus half length inside the group's ball; the leaves partition."""
    from handpinch.measure import _lateral_tree

    rng = np.random.default_rng(seed)
    segs = _pairs(rng, n, rounded)[0]
    t = _lateral_tree.build(segs, leaf)
    mid, half, xlo, xhi, ylo, yhi = segs.screen()
    assert np.array_equal(np.sort(np.unique(t.member_leaf)), np.arange(t.leaves))
    assert np.bincount(t.member_leaf).max() <= max(leaf, 1)
    below = [np.flatnonzero(t.member_leaf == t.leaf[g]) if t.leaf[g] >= 0 else None for g in range(t.child.shape[0])]
    for g in reversed(range(t.child.shape[0])):  # children are numbered after their parent
        if below[g] is None:
            below[g] = np.concatenate([below[c] for c in t.child[g] if c >= 0])
        m, b = below[g], t.bound[g]
        assert (xlo[m] >= b[0]).all() and (xhi[m] <= b[1]).all() and (ylo[m] >= b[2]).all() and (yhi[m] <= b[3]).all()
        assert (np.linalg.norm(mid[m] - b[4:7], axis=1) + half[m] <= b[7] + t.slack).all()
    assert below[0].size == n

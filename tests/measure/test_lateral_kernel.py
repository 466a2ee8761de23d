"""The compiled lateral polygon and its enclosure against the numpy definitions, bit for bit."""

import numpy as np
from hypothesis import given, settings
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

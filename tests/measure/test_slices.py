"""The searches answer each sample on its own: run on all samples or on consecutive slices of
them (as a caller splitting the work across processes does), every output is the same to the
last bit. Small work chunks are forced too, so the chunk boundaries fall inside the slices."""

from __future__ import annotations

import numpy as np
import pytest

from handpinch.grid import JointGrid
from handpinch.measure import _lateral_search, lateral, tip
from handpinch.measure.alignment import search_alignment
from handpinch.measure.chain import chain_model
from handpinch.measure.lateral import search_lateral
from handpinch.measure.samples import grid_samples, sobol_samples
from handpinch.measure.tip import search_tip

N = 304  # 16 Sobol replicates of 19
CUTS = (0, 37, 38, 150, N)  # slices of 37, 1, 112 and 154 samples


def seeds(hand, digit: str, step: float) -> np.ndarray:
    return grid_samples(JointGrid.for_digit(hand.digit(digit), step_deg=step)).angles


def arrays(result) -> dict[str, np.ndarray]:
    """Every per-sample array of a search result, samples on the last axis but the q's."""
    out = {name: getattr(result, name) for name in ("proven", "possible", "partner_q")}
    out.update(getattr(result, "extra", {}) or {})
    return out


def joined(parts: list[dict[str, np.ndarray]], full: dict[str, np.ndarray], n: int) -> dict[str, np.ndarray]:
    """The slices' arrays put back together along their sample axis (found from the full run)."""
    out = {}
    for name, value in full.items():
        axis = next(i for i, size in enumerate(value.shape) if size == n)
        out[name] = np.concatenate([p[name] for p in parts], axis=axis)
    return out


def assert_slice_invariant(run, q: np.ndarray, bounds=None) -> None:
    full = arrays(run(q, *(bounds or (None, None))))
    n = q.shape[0]
    parts = []
    for a, b in zip(CUTS[:-1], CUTS[1:], strict=True):
        lo, hi = (None, None) if bounds is None else (bounds[0][a:b], bounds[1][a:b])
        parts.append(arrays(run(q[a:b], lo, hi)))
    got = joined(parts, full, n)
    for name, value in full.items():
        assert got[name].dtype == value.dtype, name
        assert np.array_equal(got[name], value, equal_nan=True), f"{name} differs on slices"


@pytest.fixture(params=["default", "small"])
def chunks(request, monkeypatch):
    """The modules' own work sizes, or small ones, so chunks end inside the slices."""
    if request.param == "small":
        monkeypatch.setattr(tip, "_BLOCK", 40)
        monkeypatch.setattr(tip, "_PAIRS", 4096)
        monkeypatch.setattr(lateral, "_ROWS", 24)
        monkeypatch.setattr(_lateral_search, "_SCREEN", 3000)
        monkeypatch.setattr(_lateral_search, "_PAIRS", 500)
        monkeypatch.setattr(_lateral_search, "_FIRST", 64)
    return request.param


@pytest.mark.parametrize("sample, partner", [("thumb", "index"), ("index", "thumb")])
def test_tip_slices(case4, chunks, sample, partner):
    a, b = chain_model(case4, sample), chain_model(case4, partner)
    q = sobol_samples(a.lower, a.upper, N, seed=5).angles
    grid = seeds(case4, partner, 30.0)
    spans = case4.span_m(np.round(np.arange(13) * 0.1, 10))
    tol = case4.span_m(1e-9)

    def run(qs, lo, hi):
        return search_tip(qs, a, b, grid, spans, sample_is_thumb=sample == "thumb", contact_tol=tol,
                          partner_lower=lo, partner_upper=hi)

    assert_slice_invariant(run, q)
    # Per-row bounds (a pinned joint) slice with their rows.
    lo = np.tile(b.lower, (q.shape[0], 1))
    hi = np.tile(b.upper, (q.shape[0], 1))
    lo[:, 0] = hi[:, 0] = np.linspace(b.lower[0], b.upper[0], q.shape[0])
    assert_slice_invariant(run, q, (lo, hi))


@pytest.mark.parametrize("sample, partner", [("thumb", "index"), ("index", "thumb")])
def test_lateral_slices(case1, chunks, sample, partner):
    a, b = chain_model(case1, sample), chain_model(case1, partner)
    q = sobol_samples(a.lower, a.upper, N, seed=6).angles
    grid = seeds(case1, partner, 30.0)
    spans = case1.span_m(np.round(np.arange(11) * 0.1, 10))

    def run(qs, lo, hi):
        return search_lateral(qs, a, b, grid, spans, sample_is_thumb=sample == "thumb",
                              partner_lower=lo, partner_upper=hi)

    assert_slice_invariant(run, q)


def test_alignment_slices(case1, chunks):
    a, b = chain_model(case1, "thumb"), chain_model(case1, "index")
    q = sobol_samples(a.lower, a.upper, N, seed=7).angles
    grid = seeds(case1, "index", 20.0)

    def run(qs, lo, hi):
        return search_alignment(qs, a, b, grid, angle_tol=1e-6, partner_lower=lo, partner_upper=hi)

    assert_slice_invariant(run, q)


@pytest.mark.parametrize("sample, partner", [("thumb", "index"), ("index", "thumb")])
def test_lateral_searches_a_repeated_segment_once(case1, chunks, monkeypatch, sample, partner):
    """On a grid a phalanx moved by few joints repeats its segment over many samples; each
    distinct segment is searched once and its answer copied, the same arrays to the last bit as
    searching every sample."""
    a, b = chain_model(case1, sample), chain_model(case1, partner)
    q = seeds(case1, sample, 30.0)
    # Every third sample twice in a row: repeats on every phalanx, the thumb's distal one too.
    q = q[np.sort(np.r_[np.arange(q.shape[0]), np.arange(0, q.shape[0], 3)])]
    grid = seeds(case1, partner, 30.0)
    spans = case1.span_m(np.round(np.arange(11) * 0.1, 10))
    rows: list[int] = []
    scan = _lateral_search.scan

    def counted(p, segs, state):
        rows.append(segs.p0.shape[0])
        scan(p, segs, state)

    monkeypatch.setattr(lateral, "scan", counted)
    once = arrays(search_lateral(q, a, b, grid, spans, sample_is_thumb=sample == "thumb"))
    searched = sum(rows)
    rows.clear()
    monkeypatch.setattr(lateral, "_once", lambda segs: (np.arange(segs.p0.shape[0]),) * 2)
    full = arrays(search_lateral(q, a, b, grid, spans, sample_is_thumb=sample == "thumb"))
    assert searched < sum(rows)  # not vacuous: some segments were searched once for many samples
    for name, value in full.items():
        assert np.array_equal(once[name], value, equal_nan=True), f"{name} differs"

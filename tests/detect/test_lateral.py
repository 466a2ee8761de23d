"""Lateral pinch (Algorithm 2): known answers, and the fast detector against its plain twin."""

from __future__ import annotations

from unittest import mock

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from handpinch.detect import _screen, lateral
from handpinch.detect._screen import _max_norm
from handpinch.detect.blocks import Collector, run_whole
from handpinch.detect.geometry import spans
from handpinch.detect.lateral import LateralIndex, LateralResult, detect_lateral, lateral_pairs
from reference.lateral import detect_lateral_reference

# One straight index phalanx along x: knuckle (0, 0, 0.5), PIP (0.2, 0, 0.5), tip (0.2, 0, 0.7).
INDEX = np.array([[[0.0, 0.0, 0.5], [0.2, 0.0, 0.5], [0.2, 0.0, 0.7]]])


def thumb_at(x: float, y: float = 0.3, z: float = 0.5, length: float = 0.1):
    """One thumb whose distal segment runs from (x, y, z) along +y."""
    distal = np.array([[x, y, z]])
    return distal, distal + np.array([[0.0, length, 0.0]])


def assert_same(a: LateralResult, b: LateralResult) -> None:
    np.testing.assert_array_equal(a.spans, b.spans)
    np.testing.assert_array_equal(a.thumb, b.thumb)
    np.testing.assert_array_equal(a.index, b.index)


def test_known_hit_on_the_first_segment():
    # Thumb points (0.1, 0.3 .. 0.4, 0.5); index point (0.1, 0, 0.5) is exactly 0.3 .. 0.4 away.
    result = detect_lateral(*thumb_at(0.1), INDEX)
    assert result.thumb.shape == (11, 2, 1) and result.index.shape == (11, 2, 1)
    assert result.thumb[3, 0, 0] and result.thumb[4, 0, 0]
    assert not result.thumb[0].any()  # nothing at span 0
    # The second segment's x range is the single value 0.2: x = 0.1 is outside it.
    assert not result.thumb[:, 1].any() and not result.index[:, 1].any()
    assert result.thumb_detected.tolist() == [True]
    assert result.index_by_span[:, 0].tolist() == result.index[:, 0, 0].tolist()


def test_thumb_x_exactly_at_a_segment_x_endpoint_counts():
    result = detect_lateral(*thumb_at(0.2), INDEX)
    assert result.thumb[:, 1].any()  # x = 0.2 is the whole x range of segment 2
    assert result.thumb[3, 0, 0]  # and the end of segment 1's range


def test_outside_x_range_or_below_in_y_is_not_detected():
    assert not detect_lateral(*thumb_at(0.25), INDEX).thumb.any()
    # Below the index in y: every thumb point has y < 0.
    assert not detect_lateral(*thumb_at(0.1, y=-0.5), INDEX).thumb.any()


def test_equal_y_counts():
    # Thumb point (0.1, 0, 0.8) and index tip (0.2, 0, 0.7): same y, both >= holds.
    distal = np.array([[0.2, 0.0, 0.8]])
    tip = np.array([[0.1, 0.0, 0.8]])
    result = detect_lateral(distal, tip, INDEX, spans=np.array([0.1]), samples=2)
    assert result.thumb[0, 1, 0]


def test_bad_arguments_raise_value_error():
    thumb = thumb_at(0.1)
    with pytest.raises(ValueError, match=r"\(M, P, 3\)"):
        detect_lateral(*thumb, INDEX[:, :1])
    with pytest.raises(ValueError, match="shape"):
        detect_lateral(np.zeros((1, 2)), np.zeros((1, 2)), INDEX)
    with pytest.raises(ValueError, match="sample points"):
        detect_lateral(*thumb, INDEX, samples=1)
    with pytest.raises(ValueError, match="segment"):
        lateral_pairs(*thumb, INDEX, span=0.3, segment=2)


lattice = st.sampled_from([-0.2, -0.1, 0.0, 0.05, 0.1, 0.125, 0.2, 0.25, 0.3, 0.5])
coordinate = st.one_of(lattice, lattice, st.floats(-0.5, 0.5, allow_nan=False))
point = st.tuples(coordinate, coordinate, coordinate)


@st.composite
def lateral_case(draw):
    n, m = draw(st.integers(1, 5)), draw(st.integers(1, 5))
    p = draw(st.integers(2, 4))
    distal = np.array(draw(st.lists(point, min_size=n, max_size=n)))
    tip = np.array(draw(st.lists(point, min_size=n, max_size=n)))
    index = np.array(draw(st.lists(st.lists(point, min_size=p, max_size=p), min_size=m,
                                   max_size=m)))
    if draw(st.booleans()):  # repeated phalanges, as in a joint grid
        index[::2, :2] = index[0, :2]
    return distal, tip, index


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=lateral_case(), samples=st.integers(2, 6),
       eps=st.sampled_from([1e-5, 1e-3, 0.02]),
       grid=st.sampled_from([None, spans(0.6, 0.05), np.array([0.1, 0.33])]))
def test_fast_equals_twin(case, samples, eps, grid):
    fast = detect_lateral(*case, spans=grid, eps=eps, samples=samples)
    assert_same(fast, detect_lateral_reference(*case, spans=grid, eps=eps, samples=samples))


def test_fast_equals_twin_on_a_quantised_grid():
    rng = np.random.default_rng(5)
    thumb_distal = np.round(rng.uniform(-0.3, 0.5, (150, 3)), 1)
    thumb_tip = thumb_distal + np.round(rng.uniform(-0.1, 0.1, (150, 3)), 1)
    index = np.round(rng.uniform(-0.3, 0.5, (60, 4, 3)), 1)
    index[:30, :2] = index[0, :2]  # shared proximal phalanx
    fast = detect_lateral(thumb_distal, thumb_tip, index)
    twin = detect_lateral_reference(thumb_distal, thumb_tip, index)
    assert twin.thumb.sum() > 50 and twin.index.sum() > 50  # not vacuous
    assert_same(fast, twin)
    s, k = np.argwhere(twin.index.any(axis=2))[0]
    pairs = lateral_pairs(thumb_distal, thumb_tip, index, span=twin.spans[s], segment=k, limit=3)
    assert 1 <= len(pairs) <= 3
    for t, i in pairs:
        assert twin.thumb[s, k, t] and twin.index[s, k, i]


def test_nan_points_are_never_detected():
    distal, tip = thumb_at(0.1)
    distal = np.vstack([distal, [[np.nan, 0.3, 0.5]]])
    tip = np.vstack([tip, [[0.1, 0.4, 0.5]]])
    result = detect_lateral(distal, tip, INDEX)
    twin = detect_lateral_reference(distal, tip, INDEX)
    assert_same(result, twin)
    assert result.thumb[:, :, 0].any() and not result.thumb[:, :, 1].any()


def test_progress_counts_thumb_configurations():
    rng = np.random.default_rng(1)
    n = 9000
    distal = rng.normal(size=(n, 3))
    calls: list[int] = []
    detect_lateral(distal, distal + 0.1, INDEX, progress=calls.append)
    assert calls == sorted(calls) and calls[-1] == n and len(calls) >= 2


# Offsets whose length is exact in binary: 3-4-5 and 5-12-13 triangles in eighths, and axes.
_EXACT = [(0.0, 0.375, 0.5), (0.0, 0.5, 0.375), (0.375, 0.0, 0.5), (0.0, 0.0, 0.625),
          (0.0, 0.625, 1.5), (0.0, 0.0, 0.0), (0.5, 0.375, 0.0), (0.0, -0.375, 0.5)]
eighths = st.integers(-6, 6).map(lambda k: k / 8)


@st.composite
def tie_case(draw):
    """Thumb points an exact distance from index sample points, on x-range ends and equal y."""
    m, p = draw(st.integers(1, 4)), draw(st.integers(2, 3))
    index = np.array(draw(st.lists(st.lists(st.tuples(eighths, eighths, eighths), min_size=p,
                                            max_size=p), min_size=m, max_size=m)))
    n = draw(st.integers(1, 12))
    distal = np.empty((n, 3))
    for t in range(n):
        mi, ki = draw(st.integers(0, m - 1)), draw(st.integers(0, p - 1))
        offset = np.array(draw(st.sampled_from(_EXACT))) * draw(st.sampled_from([1.0, -1.0]))
        distal[t] = index[mi, ki] + offset  # x exactly at a segment end when offset[0] == 0
    tip = distal + np.array(draw(st.lists(st.tuples(eighths, eighths, eighths), min_size=n,
                                          max_size=n)))
    return distal, tip, index


@settings(max_examples=60, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=tie_case(), samples=st.sampled_from([2, 3, 5]),
       eps=st.sampled_from([0.0625, 0.125, 0.03125]),
       grid=st.sampled_from([spans(1.0, 0.0625), spans(1.0, 0.125), np.array([0.5625, 0.6875])]),
       tiles=st.sampled_from([(1, 1, 1), (3, 2, 5), (2048, 32, 8192)]))
def test_pruning_keeps_ties_and_boundaries(case, samples, eps, grid, tiles):
    # Distances exactly span +- eps (not hits: the test is strict), thumb x exactly at a
    # segment's x_lo or x_hi and y equal to an index point's (hits), with slabs, blocks and
    # tiles of every size, so each cut the pruning makes falls on such a point somewhere.
    slab, rows, cols = tiles
    with (mock.patch.object(lateral, "_SLAB", slab), mock.patch.object(lateral, "_ROWS", rows),
          mock.patch.object(lateral, "_COLS", cols)):
        fast = detect_lateral(*case, spans=grid, eps=eps, samples=samples)
    assert_same(fast, detect_lateral_reference(*case, spans=grid, eps=eps, samples=samples))


def test_tie_strategy_reaches_its_edges():
    # The edges above do occur: a distance exactly span + eps, and a hit with equal y on an x end.
    index = np.array([[[0.0, 0.0, 0.0], [0.5, 0.0, 0.0]]])
    distal = np.array([[0.0, 0.0, 0.625], [0.5, 0.0, 0.625]])
    tip = distal + np.array([0.0, 0.0, 0.125])
    strict = detect_lateral(distal, tip, index, spans=np.array([0.5625]), eps=0.0625, samples=2)
    assert not strict.thumb.any()  # |0.625 - 0.5625| == eps exactly
    assert_same(strict, detect_lateral_reference(distal, tip, index, spans=np.array([0.5625]),
                                                 eps=0.0625, samples=2))
    hit = detect_lateral(distal, tip, index, spans=np.array([0.625]), eps=0.0625, samples=2)
    assert hit.thumb[0, 0].tolist() == [True, True]  # x = 0 and x = 0.5 are the range's ends


@settings(max_examples=30, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(case=lateral_case(), offset=st.sampled_from([1e3, -3e4]))
def test_fast_equals_twin_far_from_the_origin(case, offset):
    # Far from the origin the single-precision screen's rounding bound is wide; it must stay a
    # bound, so the masks still equal the twin's.
    distal, tip, index = (a + offset for a in case)
    fast = detect_lateral(distal, tip, index, eps=1e-3)
    assert_same(fast, detect_lateral_reference(distal, tip, index, eps=1e-3))


# --- The block path: the index indexed once, the thumb in blocks of any size and order. ---


def run_blocks(index: LateralIndex, distal: np.ndarray, tip: np.ndarray, cuts: list[int],
               order: list[int]) -> LateralResult:
    """The thumb cut at ``cuts`` into blocks, tested in ``order`` and collected."""
    bounds = [0, *cuts, tip.shape[0]]
    out = Collector(index, tip.shape[0])
    for b in order:
        out.add(bounds[b], index.block(distal[bounds[b]:bounds[b + 1]], tip[bounds[b]:bounds[b + 1]]))
    return out.result()


@st.composite
def blocks(draw, n: int) -> tuple[list[int], list[int]]:
    """Cut points of ``0..n`` into blocks of several sizes, and an order to test them in."""
    cuts = sorted(draw(st.sets(st.integers(1, max(n - 1, 1)), max_size=max(n - 1, 0)))) if n > 1 else []
    return cuts, draw(st.permutations(range(len(cuts) + 1)))


@settings(max_examples=120, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data(), case=lateral_case(), samples=st.integers(2, 6),
       eps=st.sampled_from([1e-5, 1e-3, 0.02]),
       grid=st.sampled_from([None, spans(0.6, 0.05), np.array([0.1, 0.33])]),
       far=st.sampled_from([1.0, 2.5]), indexed=st.sampled_from(["first", "blocks", "zero"]))
def test_blocks_in_any_order_equal_whole_and_twin(data, case, samples, eps, grid, far, indexed):
    # As for tip pinch: the first block run fixes the indexed reference radius, or each block
    # builds a screen for its own extent, or the index is built for none; the last block run is
    # pushed ``far`` out, past them.
    distal, tip, points = (a.copy() for a in case)
    cuts, order = data.draw(blocks(tip.shape[0]))
    bounds = [0, *cuts, tip.shape[0]]
    last = slice(bounds[order[-1]], bounds[order[-1] + 1])
    distal[last] *= far
    tip[last] *= far
    first = slice(bounds[order[0]], bounds[order[0] + 1])
    radius = {"first": max(_max_norm(distal[first]), _max_norm(tip[first])), "blocks": None,
              "zero": 0.0}[indexed]
    index = LateralIndex(points, grid, eps, samples, reference_radius=radius)
    result = run_blocks(index, distal, tip, cuts, order)
    assert_same(result, detect_lateral(distal, tip, points, spans=grid, eps=eps, samples=samples))
    assert_same(result, detect_lateral_reference(distal, tip, points, spans=grid, eps=eps, samples=samples))


def quantised_case(seed: int = 5):
    rng = np.random.default_rng(seed)
    thumb_distal = np.round(rng.uniform(-0.3, 0.5, (300, 3)), 1)
    thumb_tip = thumb_distal + np.round(rng.uniform(-0.1, 0.1, (300, 3)), 1)
    thumb_tip[::41] = np.nan
    index = np.round(rng.uniform(-0.3, 0.5, (60, 4, 3)), 1)
    index[:30, :2] = index[0, :2]  # shared proximal phalanx
    return thumb_distal, thumb_tip, index


def test_a_block_beyond_the_indexed_radius_is_screened_for_its_own():
    distal, tip, points = quantised_case()
    reach = np.fmax(np.linalg.norm(distal, axis=1), np.linalg.norm(tip, axis=1))
    order = np.argsort(reach, kind="stable")  # near thumbs first, then the far ones
    distal, tip = distal[order], tip[order]
    cuts = [100, 200]
    index = LateralIndex(points, reference_radius=max(_max_norm(distal[:100]), _max_norm(tip[:100])))
    with mock.patch.object(_screen, "_SpanScreen", wraps=_screen._SpanScreen) as built:
        result = run_blocks(index, distal, tip, cuts, [0, 1, 2])
        radii = [call.args[2] for call in built.call_args_list]
        assert len(radii) == 2 and radii[1] > radii[0]
        partner = _max_norm(points.reshape(-1, 3))
        s = np.linspace(0.0, 1.0, 11)[None, :, None]
        for radius, rows in zip(radii, [slice(100, 200), slice(200, None)], strict=True):
            p_lat = distal[rows, None] + s * (tip[rows] - distal[rows])[:, None]
            assert radius >= partner + _max_norm(p_lat.reshape(-1, 3))
        index.block(distal[50:250], tip[50:250])  # within the last screen built: no new one
        assert len(built.call_args_list) == 2
    twin = detect_lateral_reference(distal, tip, points)
    assert twin.thumb[..., 100:200].any() and twin.thumb[..., 200:].any()
    assert_same(result, detect_lateral(distal, tip, points))
    assert_same(result, twin)


def test_index_protocol_shapes_and_reversed_blocks():
    distal, tip, points = quantised_case(6)
    index = LateralIndex(points, spans=np.array([0.1, 0.2, 0.3]))
    distinct = [np.unique(points[:, k : k + 2].reshape(60, -1), axis=0).shape[0] for k in range(3)]
    assert index.reference_rows == 3 * 3
    assert index.partner_shapes == {f"segment{k}": (3, u) for k, u in enumerate(distinct)}
    assert distinct[0] < 60  # the shared proximal phalanx is indexed once
    cuts = list(range(13, tip.shape[0], 13))
    result = run_blocks(index, distal, tip, cuts, list(range(len(cuts), -1, -1)))
    whole = detect_lateral(distal, tip, points, spans=np.array([0.1, 0.2, 0.3]))
    assert whole.thumb.any() and whole.index.any()
    assert_same(result, whole)
    assert_same(run_whole(index, distal, tip, block=1 << 20), result)
    assert run_whole(index, np.zeros((0, 3)), np.zeros((0, 3))).thumb.shape == (3, 3, 0)


def test_lateral_pairs_are_pairs_the_twin_detects():
    distal, tip, points = quantised_case(7)
    twin = detect_lateral_reference(distal, tip, points)
    checked = 0
    for s, k in np.argwhere(twin.index.any(axis=2))[:6]:
        pairs = lateral_pairs(distal, tip, points, span=twin.spans[s], segment=k, limit=4)
        assert 1 <= len(pairs) <= 4
        for t, i in pairs:
            assert twin.thumb[s, k, t] and twin.index[s, k, i]
            one = detect_lateral_reference(distal[t : t + 1], tip[t : t + 1], points[i : i + 1],
                                           spans=twin.spans[s : s + 1])
            assert one.thumb[0, k, 0]  # the pair itself is a hit, not just its two ends
            checked += 1
    assert checked >= 6
    assert lateral_pairs(distal, tip, points, span=3.0, segment=0).shape == (0, 2)


def test_index_pickles_for_worker_processes():
    import pickle

    distal, tip, points = quantised_case(8)
    index = LateralIndex(points, reference_radius=0.0)
    first = index.block(distal[:150], tip[:150])
    copy = pickle.loads(pickle.dumps(index))
    again = copy.block(distal[:150], tip[:150])
    np.testing.assert_array_equal(first.reference, again.reference)
    assert first.reference.any()
    assert all(np.array_equal(first.partner[k], again.partner[k]) for k in first.partner)

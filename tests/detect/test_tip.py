"""Tip pinch (Algorithm 3): known answers, and the fast detector against its plain twin."""

from __future__ import annotations

from unittest import mock

import numpy as np
import pytest
from hypothesis import HealthCheck, given, settings
from hypothesis import strategies as st

from handpinch.detect import _screen
from handpinch.detect._screen import _max_norm
from handpinch.detect.blocks import Collector, run_whole
from handpinch.detect.geometry import spans
from handpinch.detect.tip import TipIndex, TipResult, detect_tip, tip_pairs
from reference.tip import detect_tip_reference

X = np.array([1.0, 0.0, 0.0])
Y = np.array([0.0, 1.0, 0.0])
Z = np.array([0.0, 0.0, 1.0])


def one(tip: np.ndarray, direction: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """A single configuration whose distal segment ends at ``tip`` along ``direction``."""
    tip = np.asarray(tip, dtype=float)[None]
    return tip - 0.1 * np.asarray(direction, dtype=float)[None], tip


def assert_same(a: TipResult, b: TipResult) -> None:
    assert a.thumb.keys() == b.thumb.keys()
    for name in a.thumb:
        np.testing.assert_array_equal(a.thumb[name], b.thumb[name])
        np.testing.assert_array_equal(a.finger[name], b.finger[name])


def test_exact_span_in_posture_is_detected_at_that_span_only():
    thumb = one([0.0, 0.0, 0.0], X)
    finger = one([0.0, -0.5, 0.0], Z)  # 0.5 away, lower in y, equal z
    result = detect_tip(*thumb, {"index": finger})
    assert result.thumb["index"].shape == (13, 1)
    assert np.flatnonzero(result.thumb["index"][:, 0]).tolist() == [5]
    assert np.flatnonzero(result.finger["index"][:, 0]).tolist() == [5]
    assert result.thumb_detected.tolist() == [True]
    assert result.finger_detected["index"].tolist() == [True]


def test_equal_y_counts_and_rounded_span_counts():
    # 0.3 is not 3 * 0.1 in binary; the tolerance absorbs it, the >= admits equal y.
    thumb = one([0.2, 0.1, 0.0], X)
    finger = one([0.2, 0.1, 0.3], Y)
    result = detect_tip(*thumb, {"index": finger})
    assert result.thumb["index"][3, 0]


@pytest.mark.parametrize(
    "finger_tip, finger_dir",
    [
        ([0.0, -0.5, 0.0], X),  # exactly parallel distal directions
        ([0.0, -0.5, 0.0], -X),  # anti-parallel is parallel too
        ([0.0, 0.5, 0.0], Z),  # finger on the thumb side in y
        ([0.0, 0.0, -0.5], Z),  # finger tip below the thumb tip in z
        ([0.0, -0.50002, 0.0], Z),  # 2 eps off the span
    ],
)
def test_violations_are_not_detected(finger_tip, finger_dir):
    result = detect_tip(*one([0.0, 0.0, 0.0], X), {"index": one(finger_tip, finger_dir)})
    assert not result.thumb["index"].any()
    assert not result.finger["index"].any()


@pytest.mark.parametrize("offset, detected", [(0.999e-5, True), (-0.999e-5, True),
                                              (1.001e-5, False), (-1.001e-5, False)])
def test_tolerance_edge_is_strict_and_agrees_with_the_twin(offset, detected):
    thumb = one([0.0, 0.0, 0.0], X)
    fingers = {"index": one([0.0, -(0.5 + offset), 0.0], Z)}
    fast = detect_tip(*thumb, fingers)
    assert fast.thumb["index"][5, 0] == detected
    assert_same(fast, detect_tip_reference(*thumb, fingers))


def test_nan_and_zero_length_are_never_detected():
    thumb_distal = np.array([[0.0, 0.0, 0.0], [np.nan, 0.0, 0.0]])
    thumb_tip = np.array([[0.0, 0.0, 0.0], [0.0, 0.0, 0.0]])  # zero length, then NaN direction
    finger = one([0.0, -0.5, 0.0], Z)
    result = detect_tip(thumb_distal, thumb_tip, {"index": finger})
    assert not result.thumb["index"].any()


def test_bad_arguments_raise_value_error():
    thumb = one([0.0, 0.0, 0.0], X)
    with pytest.raises(ValueError, match="shape"):
        detect_tip(np.zeros((2, 2)), np.zeros((2, 2)), {})
    with pytest.raises(ValueError, match="differ"):
        detect_tip(np.zeros((2, 3)), np.zeros((3, 3)), {})
    with pytest.raises(ValueError, match="eps"):
        detect_tip(*thumb, {"index": thumb}, eps=0.0)
    with pytest.raises(ValueError, match="spans"):
        detect_tip(*thumb, {"index": thumb}, spans=np.array([]))
    with pytest.raises(ValueError, match="limit"):
        tip_pairs(*thumb, *thumb, span=0.5, limit=0)


# Coordinates from a coarse lattice make exact spans, equal coordinates and parallel
# directions common; a few arbitrary floats keep the rest honest.
lattice = st.sampled_from([-0.3, -0.2, -0.1, -0.05, 0.0, 0.05, 0.1, 0.125, 0.2, 0.25, 0.3, 0.4])
coordinate = st.one_of(lattice, lattice, st.floats(-0.5, 0.5, allow_nan=False))


@st.composite
def digit(draw, max_size: int = 6):
    n = draw(st.integers(1, max_size))
    tips = np.array(draw(st.lists(st.tuples(coordinate, coordinate, coordinate), min_size=n,
                                  max_size=n)))
    dirs = np.array(draw(st.lists(st.sampled_from([X, -X, Y, Z, (X + Z) / 2, (Y - Z) / 4]),
                                  min_size=n, max_size=n)))
    return tips - dirs * draw(st.sampled_from([0.1, 0.125, 1.0])), tips


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(thumb=digit(), index=digit(), middle=digit(),
       eps=st.sampled_from([1e-5, 1e-3, 0.03]),
       grid=st.sampled_from([None, spans(0.5, 0.05), np.array([0.07, 0.3, 0.31])]))
def test_fast_equals_twin(thumb, index, middle, eps, grid):
    fingers = {"index": index, "middle": middle}
    fast = detect_tip(*thumb, fingers, spans=grid, eps=eps)
    assert_same(fast, detect_tip_reference(*thumb, fingers, spans=grid, eps=eps))


def test_fast_equals_twin_on_a_dense_random_cloud():
    rng = np.random.default_rng(3)
    # Quantised positions: many pair distances land exactly on spans.
    thumb_tip = np.round(rng.uniform(-0.6, 0.6, (400, 3)), 1)
    finger_tip = np.round(rng.uniform(-0.6, 0.6, (300, 3)), 1)
    thumb = (thumb_tip - rng.normal(size=(400, 3)) * 0.1, thumb_tip)
    finger = (finger_tip - rng.normal(size=(300, 3)) * 0.1, finger_tip)
    fast = detect_tip(*thumb, {"index": finger})
    twin = detect_tip_reference(*thumb, {"index": finger})
    assert twin.thumb["index"].sum() > 50  # the comparison is not vacuous
    assert_same(fast, twin)
    pairs = tip_pairs(*thumb, *finger, span=0.5, limit=4)
    assert pairs.shape == (4, 2)
    for t, f in pairs:
        assert twin.thumb["index"][5, t] and twin.finger["index"][5, f]
        assert abs(np.linalg.norm(thumb_tip[t] - finger_tip[f]) - 0.5) < 1e-5


def test_progress_counts_thumb_configurations():
    rng = np.random.default_rng(0)
    n = 20_000
    thumb = (rng.normal(size=(n, 3)), rng.normal(size=(n, 3)))
    finger = (rng.normal(size=(5, 3)), rng.normal(size=(5, 3)))
    calls: list[int] = []
    detect_tip(*thumb, {"index": finger}, progress=calls.append)
    assert calls == sorted(calls) and calls[-1] == n and len(calls) >= 2


def test_span_screen_keeps_every_pair_near_a_span_and_splits_large_blocks():
    from handpinch.detect.tip import _SpanScreen

    rng = np.random.default_rng(7)
    p = rng.uniform(-0.6, 0.6, (700, 3))
    q = rng.uniform(-0.6, 0.6, (500, 3))
    # Plant partners at (almost) exact spans, just inside the tolerance.
    direction = rng.normal(size=(100, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    q[:100] = p[:100] + direction * (rng.integers(0, 13, 100)[:, None] * 0.1 + 0.99e-5)
    values = spans(1.2, 0.1)
    screen = _SpanScreen(values, 1e-5, 2.0)
    rows, cols = screen.pairs(screen.lift_p(p), screen.lift_q(q))  # 350,000 pairs: split
    kept = set(zip(rows.tolist(), cols.tolist(), strict=True))
    d = np.sqrt(((p[:, None, :] - q[None, :, :]) ** 2).sum(axis=2))
    near = np.abs(d[..., None] - values).min(axis=2) < 1e-5
    assert near.sum() >= 100
    assert set(zip(*np.nonzero(near), strict=True)) <= kept
    assert len(kept) < 0.01 * d.size  # and it is a screen, not a pass-through
    # The tiled prefix screen keeps the same pairs among the first `width` columns.
    width = 437
    rows, cols = screen.prefix(screen.lift_p(p[:40]), screen.lift_q(q), width, 100)
    tiled = set(zip(rows.tolist(), cols.tolist(), strict=True))
    assert tiled == {(i, j) for i, j in kept if i < 40 and j < width}
    assert set(zip(*np.nonzero(near[:40, :width]), strict=True)) <= tiled


@pytest.mark.parametrize("eps", [1e-5, 0.03])
def test_fast_equals_twin_across_tiles_fingers_and_missing_tips(eps):
    # More finger columns than one screened tile holds, several fingers interleaved in y, NaN
    # tips on both sides; the wide tolerance makes the screen pass most pairs, so the exact test
    # runs on several batches.
    from handpinch.detect import tip as tip_module

    rng = np.random.default_rng(11)

    def digit_cloud(n, lo, hi):
        tips = np.round(rng.uniform(lo, hi, (n, 3)), 1)
        tips[rng.random(n) < 0.02] = np.nan
        return tips - rng.normal(size=(n, 3)) * 0.1, tips

    thumb = digit_cloud(260, -0.6, 0.6)
    fingers = {name: digit_cloud(1700, -0.6 + k * 0.1, 0.6) for k, name in enumerate(["index", "middle", "ring"])}
    assert sum(f[1].shape[0] for f in fingers.values()) > tip_module._COLS
    fast = detect_tip(*thumb, fingers, eps=eps)
    twin = detect_tip_reference(*thumb, fingers, eps=eps)
    assert all(twin.finger[name].any() for name in fingers)
    assert_same(fast, twin)
    for name, finger in fingers.items():
        for t, f in tip_pairs(*thumb, *finger, span=0.5, eps=eps, limit=6):
            assert twin.thumb[name][5, t] and twin.finger[name][5, f]


# --- The block path: the fingers indexed once, the thumb in blocks of any size and order. ---


def run_blocks(index: TipIndex, distal: np.ndarray, tip: np.ndarray, cuts: list[int],
               order: list[int]) -> TipResult:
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


@settings(max_examples=150, deadline=None, suppress_health_check=[HealthCheck.too_slow])
@given(data=st.data(), thumb=digit(10), index=digit(), middle=digit(),
       eps=st.sampled_from([1e-5, 1e-3, 0.03]),
       grid=st.sampled_from([None, spans(0.5, 0.05), np.array([0.07, 0.3, 0.31])]),
       far=st.sampled_from([1.0, 2.5]), indexed=st.sampled_from(["first", "blocks", "zero"]))
def test_blocks_in_any_order_equal_whole_and_twin(data, thumb, index, middle, eps, grid, far, indexed):
    # The block run first fixes the indexed reference radius ("first"), or each block builds a
    # screen for its own extent ("blocks"), or the index is built for none ("zero"); the last
    # block run is pushed ``far`` out, so blocks reaching past the indexed radius, or past the
    # last screen built, take the re-screen path.
    distal, tip = (a.copy() for a in thumb)
    cuts, order = data.draw(blocks(tip.shape[0]))
    bounds = [0, *cuts, tip.shape[0]]
    last = slice(bounds[order[-1]], bounds[order[-1] + 1])
    distal[last] *= far
    tip[last] *= far
    first = tip[bounds[order[0]]:bounds[order[0] + 1]]
    radius = {"first": _max_norm(first), "blocks": None, "zero": 0.0}[indexed]
    fingers = {"index": index, "middle": middle}
    result = run_blocks(TipIndex(fingers, grid, eps, reference_radius=radius), distal, tip, cuts, order)
    assert_same(result, detect_tip(distal, tip, fingers, spans=grid, eps=eps))
    assert_same(result, detect_tip_reference(distal, tip, fingers, spans=grid, eps=eps))


def dense_tip_case(seed: int = 3):
    rng = np.random.default_rng(seed)
    thumb_tip = np.round(rng.uniform(-0.6, 0.6, (600, 3)), 1)
    thumb_tip[::37] = np.nan
    finger_tip = np.round(rng.uniform(-0.6, 0.6, (300, 3)), 1)
    thumb = (thumb_tip - rng.normal(size=(600, 3)) * 0.1, thumb_tip)
    fingers = {"index": (finger_tip - rng.normal(size=(300, 3)) * 0.1, finger_tip),
               "middle": (finger_tip[::-1] + 0.05, finger_tip[::-1] + 0.1)}
    return thumb, fingers


def test_a_block_beyond_the_indexed_radius_is_screened_for_its_own():
    thumb, fingers = dense_tip_case()
    # Near thumb tips first, then the far ones: the first block fixes the indexed radius.
    order = np.argsort(np.nan_to_num(np.linalg.norm(thumb[1], axis=1), nan=0.0), kind="stable")
    distal, tip = thumb[0][order], thumb[1][order]
    cuts = [150, 400]
    first_radius = _max_norm(tip[:150])
    index = TipIndex(fingers, reference_radius=first_radius)
    partner_radius = max(_max_norm(f[1]) for f in fingers.values())
    with mock.patch.object(_screen, "_SpanScreen", wraps=_screen._SpanScreen) as built:
        result = run_blocks(index, distal, tip, cuts, [0, 1, 2])
        # Blocks 2 and 3 reach further than block 1, each past the last screen built.
        radii = [call.args[2] for call in built.call_args_list]
        assert len(radii) == 2
        assert radii[0] >= partner_radius + _max_norm(tip[150:400])
        assert radii[1] >= partner_radius + _max_norm(tip[400:]) > radii[0]
        # A block within a screen already built gets that screen: none is built for it.
        index.block(distal[:400], tip[:400])
        index.block(distal[200:], tip[200:])
        assert len(built.call_args_list) == 2
    whole = detect_tip(distal, tip, fingers)
    twin = detect_tip_reference(distal, tip, fingers)
    assert all(twin.thumb[name][:, 400:].any() and twin.thumb[name][:, 150:400].any() for name in fingers)
    assert_same(result, whole)
    assert_same(result, twin)


def test_without_a_reference_radius_a_block_is_screened_for_its_own_extent():
    thumb, fingers = dense_tip_case(4)
    tip = thumb[1]
    near = np.flatnonzero(np.linalg.norm(tip, axis=1) < 0.5)
    partner_radius = max(_max_norm(f[1]) for f in fingers.values())
    with mock.patch.object(_screen, "_SpanScreen", wraps=_screen._SpanScreen) as built:
        index = TipIndex(fingers)
        assert not built.called  # no screen before the first block
        far = index.block(*thumb)
        assert [call.args[2] for call in built.call_args_list] == [partner_radius + _max_norm(tip)]
        inner = index.block(thumb[0][near], tip[near])
        assert built.call_count == 1  # the screen built for the whole thumb bounds these
    twin = detect_tip_reference(*thumb, fingers)
    assert twin.thumb["index"].any()
    for name in fingers:
        np.testing.assert_array_equal(far.reference[index.names.index(name) * 13:][:13], twin.thumb[name])
    np.testing.assert_array_equal(inner.reference, far.reference[:, near])


def test_index_protocol_shapes_and_reversed_blocks():
    thumb, fingers = dense_tip_case(5)
    index = TipIndex(fingers, spans=spans(1.0, 0.1))
    assert index.reference_rows == 2 * 11
    assert index.partner_shapes == {"index": (11, 300), "middle": (11, 300)}
    hits = index.block(thumb[0][:10], thumb[1][:10])
    assert hits.reference.shape == (22, 10) and hits.reference.dtype == bool
    assert all(h.dtype.kind == "i" and (h < 11 * 300).all() for h in hits.partner.values())
    n = thumb[1].shape[0]
    cuts = list(range(7, n, 7))
    result = run_blocks(index, *thumb, cuts, list(range(len(cuts), -1, -1)))
    assert_same(result, detect_tip(*thumb, fingers, spans=spans(1.0, 0.1)))
    assert_same(run_whole(index, *thumb, block=1 << 20), result)
    assert run_whole(index, np.zeros((0, 3)), np.zeros((0, 3))).thumb["index"].shape == (11, 0)


def test_tip_pairs_are_pairs_the_twin_detects():
    thumb, fingers = dense_tip_case(8)
    twin = detect_tip_reference(*thumb, fingers)
    for name, finger in fingers.items():
        pairs = tip_pairs(*thumb, *finger, span=0.4, limit=7)
        assert pairs.shape == (7, 2)
        assert len({tuple(p) for p in pairs.tolist()}) == 7
        for t, f in pairs:
            assert twin.thumb[name][4, t] and twin.finger[name][4, f]
            assert abs(np.linalg.norm(thumb[1][t] - finger[1][f]) - 0.4) < 1e-5
    none = tip_pairs(*thumb, *fingers["index"], span=5.0)
    assert none.shape == (0, 2)


def test_index_pickles_for_worker_processes():
    import pickle

    thumb, fingers = dense_tip_case(9)
    index = TipIndex(fingers, reference_radius=0.0)
    far = index.block(thumb[0][300:], thumb[1][300:])  # builds a second screen
    copy = pickle.loads(pickle.dumps(index))
    for a, b in [(far, copy.block(thumb[0][300:], thumb[1][300:])),
                 (index.block(*(t[:300] for t in thumb)), copy.block(*(t[:300] for t in thumb)))]:
        np.testing.assert_array_equal(a.reference, b.reference)
        assert a.partner.keys() == b.partner.keys()
        assert all(np.array_equal(a.partner[k], b.partner[k]) for k in a.partner)


@st.composite
def _screen_case(draw):
    """Points, spans (whole steps or not, a step of any size), a tolerance, and partners planted
    just inside and just outside it around every span."""
    whole = draw(st.booleans())
    step = draw(st.sampled_from([1e-3, 0.0207, 0.1, 3.0]))
    count = draw(st.integers(1, 13))
    values = np.arange(count) * step if whole else np.sort(
        np.asarray(draw(st.lists(st.one_of(st.just(0.0), st.floats(0.01, 12.0)), min_size=1, max_size=6)))) * step
    eps = step * draw(st.sampled_from([1e-6, 1e-4, 1e-2]))
    seed = draw(st.integers(0, 2**16))
    offset = draw(st.sampled_from([0.0, 10.0]))  # far from the origin: a wider rounding bound
    rng = np.random.default_rng(seed)
    extent = step * (count + 1)
    p = rng.uniform(-extent, extent, (60, 3)) + offset * step
    q = rng.uniform(-extent, extent, (80, 3)) + offset * step
    direction = rng.normal(size=(80, 3))
    direction /= np.linalg.norm(direction, axis=1, keepdims=True)
    target = values[rng.integers(0, values.size, 80)] + eps * rng.choice([-0.999, -1.0, 0.0, 0.999, 1.0], 80)
    q[:60] = p + direction[:60] * target[:60, None]
    return p, q, values, eps, whole and eps <= 1e-4 * step and offset == 0.0


@given(_screen_case())
@settings(max_examples=80, deadline=None)
def test_span_screen_keeps_every_pair_the_exact_test_passes(case):
    """Both the table and the whole-step arithmetic keep a superset of the exact test's pairs,
    planted at spans plus or minus the tolerance, far from the origin or not."""
    p, q, values, eps, arithmetic = case
    radius = _max_norm(p) + _max_norm(q)
    screen = _screen._SpanScreen(values, eps, radius)
    if arithmetic:  # whole steps, a tight tolerance: the arithmetic test, not the table
        assert screen._width is not None
    rows, cols = screen.pairs(screen.lift_p(p), screen.lift_q(q))
    kept = set(zip(rows.tolist(), cols.tolist(), strict=True))
    d = np.sqrt(((p[:, None, :] - q[None, :, :]) ** 2).sum(axis=2))  # as norm3 does
    exact = (np.abs(d[..., None] - values) < eps).any(axis=2)
    assert set(zip(*np.nonzero(exact), strict=True)) <= kept
    tiled = screen.prefix(screen.lift_p(p), screen.lift_q(q), q.shape[0], 7)
    assert set(zip(tiled[0].tolist(), tiled[1].tolist(), strict=True)) == kept


@given(st.lists(st.floats(-2.0, 2.0), min_size=1, max_size=6), st.integers(0, 2**16),
       st.sampled_from([1e-9, 1e-5, 0.3]))
@settings(max_examples=100, deadline=None)
def test_near_span_is_the_test_against_every_span(values, seed, eps):
    """Two neighbours decide as every span does, at the tolerance's edges, on duplicates and NaN."""
    spans_ = np.asarray(values)
    rng = np.random.default_rng(seed)
    base = spans_[rng.integers(0, spans_.size, 200)]
    d = np.concatenate([base + eps * rng.choice([-1.0, -0.999999, 0.0, 0.999999, 1.0], 200),
                        rng.uniform(-3, 3, 50), np.nextafter(base + eps, np.inf)[:20], [np.nan]])
    expected = (np.abs(d[:, None] - spans_) < eps).any(axis=1)
    np.testing.assert_array_equal(_screen._near_span(d, np.unique(spans_), eps), expected)

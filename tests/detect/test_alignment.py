"""Distal-phalanx alignment: the fast detector against the paper's loops, and the edge cases."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from handpinch.detect.alignment import AlignmentResult, aligned_pairs, detect_alignment
from handpinch.detect.geometry import dot3, unit_directions
from reference.alignment import aligned_pairs_reference, detect_alignment_reference

Z = np.array([0.0, 0.0, 1.0])


def seg(distal, direction, length=1.0):
    """One configuration's (distal, tip) as (1, 3) arrays."""
    distal = np.asarray(distal, dtype=float)[None]
    return distal, distal + length * np.asarray(direction, dtype=float)[None]


def stack(*segments):
    return np.vstack([s[0] for s in segments]), np.vstack([s[1] for s in segments])


def assert_same(fast: AlignmentResult, slow: AlignmentResult) -> None:
    assert fast.reference_masks.keys() == slow.reference_masks.keys()
    for name in slow.reference_masks:
        np.testing.assert_array_equal(fast.reference_masks[name], slow.reference_masks[name])
        np.testing.assert_array_equal(fast.partner_masks[name], slow.partner_masks[name])
        assert fast.reference_masks[name].dtype == bool


# --- exact edge cases ------------------------------------------------------------------------


def test_touching_segments_count_only_when_closed():
    ref = seg([0, 0, 0], Z)
    partner = seg([1, 0, 1], Z)  # projections [0, 1] and [1, 2]: L == 0 exactly
    for overlap, expected in (("open", False), ("closed", True)):
        res = detect_alignment(*ref, {"index": partner}, overlap=overlap)
        assert res.reference_mask.tolist() == [expected]
        assert res.partner_masks["index"].tolist() == [expected]
        assert_same(res, detect_alignment_reference(*ref, {"index": partner}, overlap=overlap))


def test_overlap_is_measured_on_the_reference_direction():
    ref = seg([0, 0, 0], Z)
    inside = seg([0.3, 0, 0.5], Z)  # overlap 0.5
    apart = seg([0.3, 0, 1.5], Z)  # gap 0.5
    against = seg([0, 0, 1], -Z)  # anti-parallel: |1 - (-1)| = 2, never parallel
    res = detect_alignment(*ref, {"index": stack(inside, apart, against)})
    assert res.partner_masks["index"].tolist() == [True, False, False]
    assert res.reference_mask.tolist() == [True]


def test_parallel_threshold_is_strict():
    eps = 1e-5
    ref = seg([0, 0, 0], Z)
    # Tilts whose 1 - cos lies clearly below and above eps, and nothing in between.
    tilts = [np.arccos(1 - 0.5 * eps), np.arccos(1 - 2 * eps), 0.0]
    dirs = [[np.sin(a), 0.0, np.cos(a)] for a in tilts]
    partner = stack(*(seg([0.1, 0, 0.2], d) for d in dirs))
    res = detect_alignment(*ref, {"index": partner}, eps=eps)
    assert res.partner_masks["index"].tolist() == [True, False, True]
    assert_same(res, detect_alignment_reference(*ref, {"index": partner}, eps=eps))


def test_zero_length_segment_is_never_detected():
    ref = stack(seg([0, 0, 0], Z, 0.0), seg([0, 0, 0], Z))
    partner = stack(seg([0, 0, 0.2], Z), seg([0, 0, 0.2], Z, 0.0))
    res = detect_alignment(*ref, {"index": partner})
    assert res.reference_mask.tolist() == [False, True]
    assert res.partner_masks["index"].tolist() == [True, False]


def test_subnormal_segment_norms_still_match_brute_force():
    # |tip - distal|^2 is subnormal: the "unit" direction is far from unit length, which the
    # index must allow for.
    ref = stack(*(seg([0, 0, 0], [3e-161 * k, 4e-161 * k, 1e-162]) for k in (1, 2, 5)))
    d = np.array([0.6, 0.8, 0.0])
    partner = stack(seg([0, 0, 0], d), seg([0, 0, 0], -d), seg([0, 0, 0], [0.8, 0.6, 0.0]))
    for eps in (1e-5, 0.05, 0.3):
        fast = detect_alignment(*ref, {"f": partner}, eps=eps, overlap="closed")
        assert_same(fast, detect_alignment_reference(*ref, {"f": partner}, eps=eps, overlap="closed"))


def test_masks_are_per_partner_and_the_reference_mask_is_their_union():
    ref = stack(seg([0, 0, 0], Z), seg([0, 0, 0], [1, 0, 0]))
    res = detect_alignment(*ref, {"index": seg([0, 1, 0.5], Z), "middle": seg([0.5, 1, 0], [1, 0, 0])},
                           reference="thumb")
    assert res.reference_masks["index"].tolist() == [True, False]
    assert res.reference_masks["middle"].tolist() == [False, True]
    assert res.reference_mask.tolist() == [True, True]
    assert res.counts() == {"thumb": 2, "index": 1, "middle": 1}
    assert res.reference == "thumb" and res.eps == 1e-5 and res.overlap == "open"


def test_many_identical_directions_split_into_cells_and_blocks():
    # 300 identical directions exceed one cell; a tiny block size forces many blocks and threads.
    rng = np.random.default_rng(3)
    n = 300
    distal = np.round(rng.uniform(-1, 1, (n, 3)) * 8) / 8 * [1, 1, 40]
    tip = distal + Z
    partner = (distal[:40] + [0, 0, 0.875], tip[:40] + [0, 0, 0.875])
    slow = detect_alignment_reference(distal, tip, {"f": partner}, overlap="closed")
    for workers in (1, 2):
        fast = detect_alignment(distal, tip, {"f": partner}, overlap="closed", max_block_bytes=1, workers=workers)
        assert_same(fast, slow)
    assert 0 < slow.reference_mask.sum() < n  # the case is not trivial


def test_progress_reports_processed_reference_configurations():
    rng = np.random.default_rng(0)
    distal, tip = rng.normal(size=(5000, 3)), rng.normal(size=(5000, 3))
    seen: list[int] = []
    detect_alignment(distal, tip, {"f": (distal[:10], tip[:10])}, progress=seen.append, max_block_bytes=1)
    assert seen == sorted(seen) and seen[-1] == 5000 and len(seen) == 5


@pytest.mark.parametrize(
    "kwargs, match",
    [({"eps": 0.0}, "eps"), ({"eps": float("nan")}, "eps"), ({"eps": -1e-5}, "eps"),
     ({"overlap": "half"}, "overlap"), ({"workers": 0}, "workers")],
)
def test_bad_options_raise(kwargs, match):
    ref = seg([0, 0, 0], Z)
    with pytest.raises(ValueError, match=match):
        detect_alignment(*ref, {"f": ref}, **kwargs)


def test_bad_shapes_raise():
    good = np.zeros((4, 3))
    with pytest.raises(ValueError, match=r"thumb.*\(n, 3\)"):
        detect_alignment(np.zeros((4, 2)), np.zeros((4, 2)), {"f": (good, good)})
    with pytest.raises(ValueError, match=r"middle.*\(n, 3\)"):
        detect_alignment(good, good, {"middle": (good, np.zeros((3, 3)))})
    with pytest.raises(ValueError, match="partners is empty"):
        detect_alignment(good, good, {})
    with pytest.raises(ValueError, match="limit"):
        aligned_pairs(good, good, good, good, limit=-1)


# --- fast == brute force, bit for bit ---------------------------------------------------------

# Dyadic directions and positions make differences and projections exact, so identical
# directions, exactly touching intervals and exact thresholds occur often; the tilted entries sit
# near the paper's eps.
PALETTE = np.array([
    [0, 0, 1], [0, 0, -1], [1, 0, 0], [0, 1, 1], [3, 4, 0], [1, 1, 1],
    [0, 1e-3, 1], [0, 4.4e-3, 1], [0, 4.5e-3, 1], [0, 5e-3, 1], [1e-3, 1e-3, 1],
], dtype=float)

dyadic = st.integers(-16, 16).map(lambda k: k / 8)


@st.composite
def dyadic_digit(draw, max_size=25):
    n = draw(st.integers(0, max_size))
    distal = np.array([[draw(dyadic) for _ in range(3)] for _ in range(n)]).reshape(n, 3)
    dirs = PALETTE[draw(st.lists(st.integers(0, len(PALETTE) - 1), min_size=n, max_size=n))]
    scale = np.array(draw(st.lists(st.sampled_from([0.25, 0.5, 1.0, 2.0]), min_size=n, max_size=n)))
    return distal, distal + dirs * scale.reshape(n, 1)


@st.composite
def float_digit(draw, max_size=25):
    n = draw(st.integers(1, max_size))
    x = st.floats(-1, 1, allow_nan=False, width=64)
    distal = np.array(draw(st.lists(x, min_size=3 * n, max_size=3 * n))).reshape(n, 3)
    # A few base directions with tiny jitter: near-parallel pairs are common.
    base = np.array(draw(st.lists(x, min_size=3, max_size=3))) + [0, 0, 2]
    jitter = np.array(draw(st.lists(st.floats(-3e-3, 3e-3), min_size=3 * n, max_size=3 * n))).reshape(n, 3)
    length = np.array(draw(st.lists(st.floats(0.05, 1.0), min_size=n, max_size=n))).reshape(n, 1)
    return distal, distal + length * (base + jitter)


options = st.fixed_dictionaries({
    "eps": st.sampled_from([1e-5, 1e-4, 1e-3, 0.3, 3.0]),
    "overlap": st.sampled_from(["open", "closed"]),
})


@settings(max_examples=150, deadline=None)
@given(ref=dyadic_digit(), a=dyadic_digit(), b=dyadic_digit(), opts=options, tiny=st.booleans())
def test_fast_equals_brute_force_on_exact_geometry(ref, a, b, opts, tiny):
    partners = {"index": a, "middle": b}
    fast = detect_alignment(*ref, partners, max_block_bytes=1 if tiny else 2**26, **opts)
    assert_same(fast, detect_alignment_reference(*ref, partners, **opts))


@settings(max_examples=100, deadline=None)
@given(ref=float_digit(), a=float_digit(), opts=options)
def test_fast_equals_brute_force_on_near_parallel_floats(ref, a, opts):
    fast = detect_alignment(*ref, {"f": a}, **opts)
    assert_same(fast, detect_alignment_reference(*ref, {"f": a}, **opts))


@settings(max_examples=60, deadline=None)
@given(ref=dyadic_digit(), a=dyadic_digit(), opts=options, limit=st.integers(0, 12))
def test_aligned_pairs_are_the_first_detected_pairs(ref, a, opts, limit):
    got = aligned_pairs(*ref, *a, limit=limit, **opts)
    want = aligned_pairs_reference(*ref, *a, limit=limit, **opts)
    np.testing.assert_array_equal(got, want)
    assert got.dtype == np.int64 and got.shape[1] == 2
    if got.size:
        masks = detect_alignment(*ref, {"f": a}, **opts)
        assert masks.reference_mask[got[:, 0]].all() and masks.partner_masks["f"][got[:, 1]].all()


# --- a paper hand, small grid ------------------------------------------------------------------


def test_paper_case1_res1_equals_brute_force():
    handpinch = pytest.importorskip("handpinch")
    kin = pytest.importorskip("handpinch.kinematics")
    hand = handpinch.load_hand("case1")
    s = {d: kin.sample_digit(hand, d, resolution="res1") for d in ("thumb", *hand.fingers)}
    fingers = {f: (s[f].distal, s[f].tip) for f in hand.fingers}
    fast = detect_alignment(s["thumb"].distal, s["thumb"].tip, fingers, eps=1e-3)
    assert_same(fast, detect_alignment_reference(s["thumb"].distal, s["thumb"].tip, fingers, eps=1e-3))
    assert fast.reference_mask.sum() > 0
    rest = {f: fingers[f] for f in hand.fingers[1:]}
    no_thumb = detect_alignment(*fingers["index"], rest, reference="index", eps=1e-3)
    assert_same(no_thumb, detect_alignment_reference(*fingers["index"], rest, reference="index", eps=1e-3))


# --- the block detector: any blocks, any order, the same masks --------------------------------


@settings(max_examples=120, deadline=None)
@given(ref=dyadic_digit(), a=dyadic_digit(), b=dyadic_digit(), opts=options,
       cuts=st.lists(st.integers(0, 30), max_size=6), data=st.data(), shared=st.booleans())
def test_index_blocks_in_any_order_equal_brute_force(ref, a, b, opts, cuts, data, shared):
    """With ``shared``, two copies of the index (two worker processes) share their record of
    detected partner cells and take the blocks in turn, as ``share_hits`` lets them."""
    from handpinch.detect.alignment import AlignmentIndex
    from handpinch.detect.blocks import Collector

    partners = {"index": a, "middle": b}
    index = AlignmentIndex(partners, **opts)
    workers = [index]
    if shared:
        memory: list[np.ndarray] = []

        def alloc(shape, dtype):
            if not memory:
                memory.append(np.zeros(shape, dtype))
            return memory[0]

        workers.append(AlignmentIndex(partners, **opts))
        for w in workers:
            w.share_hits(alloc)
        assert workers[0].part_hit is workers[1].part_hit
    n = ref[0].shape[0]
    edges = sorted({0, n, *(c % (n + 1) for c in cuts)})
    spans = list(zip(edges[:-1], edges[1:], strict=True))
    out = Collector(index, n, reference=np.zeros((index.reference_rows, n), dtype=bool))
    for k, (start, stop) in enumerate(data.draw(st.permutations(spans))):  # every block once, any order
        out.add(start, workers[k % len(workers)].block(ref[0][start:stop], ref[1][start:stop]))
    assert_same(out.result(), detect_alignment_reference(*ref, partners, **opts))


# --- the overlap bound that prunes cell pairs -------------------------------------------------


@st.composite
def far_touching(draw, max_size=12):
    """Segments along nearly one direction, far from the origin, axially near touching.

    Their projections on two nearly parallel directions differ by up to ``|v_t - v_f| |x|``,
    large here, so a bound that forgot it would drop aligned pairs.
    """
    n = draw(st.integers(1, max_size))
    far = draw(st.sampled_from([1.0, 1e2, 1e4]))
    x = st.floats(-1, 1, allow_nan=False, width=64)
    base = np.array(draw(st.lists(x, min_size=3, max_size=3))) + [0, 0, 1.5]
    base /= np.linalg.norm(base)
    tilt = draw(st.sampled_from([0.0, 1e-4, 3e-3, 5e-3]))
    jitter = np.array(draw(st.lists(st.floats(-1, 1), min_size=3 * n, max_size=3 * n))).reshape(n, 3)
    dirs = base + tilt * jitter
    lateral = far * np.array(draw(st.lists(x, min_size=3 * n, max_size=3 * n))).reshape(n, 3)
    along = np.array(draw(st.lists(st.floats(-2, 2), min_size=n, max_size=n))).reshape(n, 1)
    length = np.array(draw(st.lists(st.sampled_from([0.5, 1.0, 1.0 + 1e-9]), min_size=n, max_size=n)))
    distal = lateral + along * base
    return distal, distal + length.reshape(n, 1) * dirs


def _cell_of(starts: np.ndarray, positions: np.ndarray) -> np.ndarray:
    return np.searchsorted(starts, positions, side="right") - 1


@settings(max_examples=150, deadline=None)
@given(ref=st.one_of(far_touching(), float_digit(12), dyadic_digit(12)),
       part=st.one_of(far_touching(), float_digit(12), dyadic_digit(12)), opts=options)
def test_pruned_cell_pairs_hold_every_aligned_pair(ref, part, opts):
    # Every pair that passes the exact test lies in a cell pair ``candidate_cells`` keeps.
    from handpinch.detect._index import bucket, candidate_cells, cell_size, chord_radius, pair_test
    from handpinch.detect.alignment import _index_partners

    eps, closed = opts["eps"], opts["overlap"] == "closed"
    cell = cell_size(chord_radius(eps))
    P = _index_partners({"f": part}, cell)
    vt = unit_directions(*ref)
    rc = bucket(vt, cell)
    if rc.starts.size == 0 or P.tree is None:
        return
    a1, a2 = dot3(vt, ref[0]), dot3(vt, ref[1])
    lo, hi = np.minimum(a1, a2)[rc.order], np.maximum(a1, a2)[rc.order]
    gi, gj = candidate_cells(rc, lo, hi, P, cell, eps)
    kept = set(zip(gi.tolist(), gj.tolist(), strict=True))
    ia = np.arange(rc.order.size)[:, None]
    ib = np.flatnonzero(P.order[:-1] < P.pad)[None, :]  # the partner's members
    hit = pair_test(np.hstack([rc.v_sorted.T, np.full((3, 1), np.nan)]), np.append(lo, np.nan),
                    np.append(hi, np.nan), P.table, ia, ib, eps, closed)
    ti, fi = np.nonzero(hit)
    for a, b in zip(_cell_of(rc.starts, ti), _cell_of(P.starts, ib[0, fi]), strict=True):
        assert (int(a), int(b)) in kept


@settings(max_examples=100, deadline=None)
@given(ref=far_touching(), a=far_touching(), b=float_digit(12), opts=options)
def test_fast_equals_brute_force_far_from_the_origin(ref, a, b, opts):
    partners = {"index": a, "middle": b}
    assert_same(detect_alignment(*ref, partners, **opts), detect_alignment_reference(*ref, partners, **opts))


def test_pruning_drops_parallel_segments_that_cannot_overlap():
    # Parallel segments one apart along their axis: the direction index pairs every cell, the
    # interval bound none.
    from handpinch.detect._index import bucket, candidate_cells, cell_size, chord_radius
    from handpinch.detect.alignment import _index_partners

    ref = stack(*(seg([0.1 * k, 0, 0], Z) for k in range(5)))
    part = stack(*(seg([0, 0.1 * k, 3.0], Z) for k in range(5)))
    cell = cell_size(chord_radius(1e-5))
    P = _index_partners({"f": part}, cell)
    vt = unit_directions(*ref)
    rc = bucket(vt, cell)
    a1, a2 = dot3(vt, ref[0]), dot3(vt, ref[1])
    lo, hi = np.minimum(a1, a2)[rc.order], np.maximum(a1, a2)[rc.order]
    assert P.tree.count_neighbors(P.tree, 1e-3) > 0
    gi, _ = candidate_cells(rc, lo, hi, P, cell, 1e-5)
    assert gi.size == 0
    near = stack(*(seg([0, 0.1 * k, 0.5], Z) for k in range(5)))
    gi, _ = candidate_cells(rc, lo, hi, _index_partners({"f": near}, cell), cell, 1e-5)
    assert gi.size > 0


# --- partners indexed one by one --------------------------------------------------------------


@settings(max_examples=60, deadline=None)
@given(ref=dyadic_digit(), a=dyadic_digit(), b=float_digit(), opts=options, data=st.data())
def test_partners_indexed_apart_and_joined_in_any_order_equal_brute_force(ref, a, b, opts, data):
    from handpinch.detect.alignment import AlignmentIndex, index_partner
    from handpinch.detect.blocks import run_whole

    partners = {"index": a, "middle": b}
    parts = [(n, index_partner(*p, eps=opts["eps"], name=n)) for n, p in partners.items()]
    rows = {n: p[0].shape[0] for n, p in partners.items()}
    index = AlignmentIndex.from_parts(rows, data.draw(st.permutations(parts)), **opts)
    assert_same(run_whole(index, *ref), detect_alignment_reference(*ref, partners, **opts))


def test_partners_indexed_in_worker_processes_give_the_same_masks():
    from handpinch.detect.alignment import AlignmentIndex, index_partner
    from handpinch.detect.blocks import run_whole
    from handpinch.parallel import map_blocks

    rng = np.random.default_rng(5)
    ref = (d := rng.normal(size=(400, 3))), d + [0, 0, 1] + 0.002 * rng.normal(size=(400, 3))
    partners = {f"f{k}": ((d := rng.normal(size=(300, 3))), d + [0, 0, 1] + 0.002 * rng.normal(size=(300, 3)))
                for k in range(3)}
    rows = {n: 300 for n in partners}
    index = AlignmentIndex.from_parts(
        rows, map_blocks(lambda n: (n, index_partner(*partners[n], eps=1e-4)), list(partners), jobs=2), eps=1e-4)
    got = run_whole(index, *ref)
    assert_same(got, detect_alignment_reference(*ref, partners, eps=1e-4))
    assert got.reference_mask.any()


def test_parts_must_match_the_index():
    from handpinch.detect.alignment import AlignmentIndex, index_partner

    part = seg([0, 0, 0], Z)
    with pytest.raises(ValueError, match="another eps"):
        AlignmentIndex({"f": index_partner(*part, eps=1e-3)}, eps=1e-5)
    with pytest.raises(ValueError, match="expected"):
        AlignmentIndex.from_parts({"f": 2}, [("f", index_partner(*part))])
    with pytest.raises(ValueError, match="expected"):
        AlignmentIndex.from_parts({"f": 1, "g": 1}, [("f", index_partner(*part))])

"""Streamed, parallel evaluation: the masks of the whole grid in memory, bit for bit."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

import handpinch
from handpinch.detect.alignment import AlignmentIndex, detect_alignment
from handpinch.detect.lateral import LateralIndex, detect_lateral
from handpinch.detect.tip import TipIndex, detect_tip
from handpinch.errors import MemoryBudgetError
from handpinch.grid import JointGrid
from handpinch.kinematics import grid_blocks, sample_digit
from handpinch.paper_measure import partner_groups
from handpinch.stream import parts, stream


def _in_memory(hand, res, reference="thumb"):
    grids = {d: JointGrid.for_digit(hand.digit(d), res) for d in hand.digits}
    s = {d: sample_digit(hand, d, g, frames=[hand.digit(d).distal, hand.digit(d).tip]) for d, g in grids.items()}
    partners = [d for d in hand.fingers if d != reference]
    return detect_alignment(s[reference].distal, s[reference].tip, {f: (s[f].distal, s[f].tip) for f in partners},
                            reference=reference, workers=1), grids


def _assert_masks(ev, expected, reference):
    digits = ev.pinches["alignment" if reference == "thumb" else "no_thumb"].digits
    for f, m in expected.reference_masks.items():
        np.testing.assert_array_equal(digits[reference].by_partner[f], m)
        np.testing.assert_array_equal(digits[f].mask, expected.partner_masks[f])
    np.testing.assert_array_equal(digits[reference].mask, expected.reference_mask)


def test_streamed_res3_equals_the_whole_grid_in_memory(case1, monkeypatch):
    """Case 1 at Res 3 (810,000 thumb configurations), in blocks of at most 65,536 over two
    processes (one process is the Res 2 test's)."""
    jobs = 2
    monkeypatch.setattr("handpinch.stream.MAX_BLOCK", 1 << 16)
    expected, _ = _in_memory(case1, "res3")
    ev = handpinch.evaluate(case1, resolution="res3", pinches=("alignment",), jobs=jobs)
    _assert_masks(ev, expected, "thumb")


def test_streamed_res2_both_alignment_pinches_any_jobs(case4):
    expected = {ref: _in_memory(case4, "res2", ref)[0] for ref in ("thumb", "index")}
    one = handpinch.evaluate(case4, resolution="res2", pinches=("alignment", "no_thumb"), jobs=1)
    two = handpinch.evaluate(case4, resolution="res2", pinches=("alignment", "no_thumb"), jobs=2)
    for ev in (one, two):
        _assert_masks(ev, expected["thumb"], "thumb")
        _assert_masks(ev, expected["index"], "index")


def test_a_grid_past_the_memory_budget_is_streamed(case4, monkeypatch):
    """A budget too small for the thumb's positions (60 MB at Res 2) or for one index of every
    partner: the thumb is streamed, the partners indexed one group at a time."""
    expected, grids = _in_memory(case4, "res2")
    monkeypatch.setenv("HANDPINCH_MEMORY_LIMIT", str(40 * 2**20))
    with pytest.raises(MemoryBudgetError, match="may be used"):
        sample_digit(case4, "thumb", grids["thumb"])
    assert len(partner_groups({f: grids[f].size for f in case4.fingers}, 40 * 2**20)) > 1
    ev = handpinch.evaluate(case4, resolution="res2", pinches=("alignment",), jobs=2)
    _assert_masks(ev, expected, "thumb")


def test_masks_that_cannot_fit_even_streamed_are_refused(case4):
    grid = JointGrid.for_digit(case4.digit("thumb"), "res2")
    s = sample_digit(case4, "index", JointGrid.for_digit(case4.digit("index"), "res1"))
    index = AlignmentIndex({"index": (s.distal, s.tip)})
    with pytest.raises(MemoryBudgetError, match="thumb masks"):
        stream(case4, "thumb", grid, index, memory_limit=grid.size // 2)


def test_grid_blocks_cover_the_grid_with_the_positions_of_sample_digit(case4):
    grid = JointGrid.for_digit(case4.digit("thumb"), "res1")
    whole = sample_digit(case4, "thumb", grid)
    blocks = grid_blocks(case4, "thumb", grid, block_bytes=1)
    assert blocks.ranges[0][0] == 0 and blocks.ranges[-1][1] == grid.size
    assert all(a[1] == b[0] for a, b in zip(blocks.ranges[:-1], blocks.ranges[1:], strict=True))
    for i in reversed(range(len(blocks))):  # any order
        start, stop = blocks.ranges[i]
        for frame, p in blocks.positions(i).items():
            np.testing.assert_array_equal(p, whole.positions[frame][start:stop])


@pytest.mark.parametrize("measure", ["paper", "converged"])
def test_every_pinch_is_the_same_on_two_processes(case1, measure):
    options = {"measure": measure}
    if measure == "converged":
        options.update(samples=256, replicates=2)
    one = handpinch.evaluate(case1, jobs=1, **options)
    two = handpinch.evaluate(case1, jobs=2, **options)
    for pinch, p in one.pinches.items():
        for digit, r in p.digits.items():
            q = two.pinches[pinch].digits[digit]
            np.testing.assert_array_equal(r.mask, q.mask, err_msg=f"{pinch} {digit}")
            for name in ("possible", "by_span", "by_segment", "possible_by_span"):
                a, b = getattr(r, name), getattr(q, name)
                assert (a is None) == (b is None)
                if a is not None:
                    np.testing.assert_array_equal(a, b, err_msg=f"{pinch} {digit} {name}")
            for partner, pq in r.partner_q.items():
                np.testing.assert_array_equal(pq, q.partner_q[partner], err_msg=f"{pinch} {digit} {partner}")


def test_a_grid_sample_set_past_the_budget_is_refused_before_allocating(case4, monkeypatch):
    from handpinch.measure.samples import grid_samples

    grid = JointGrid.for_digit(case4.digit("thumb"), "res2")  # 1.26 M configurations, 5 joints: 70 MB
    monkeypatch.setenv("HANDPINCH_MEMORY_LIMIT", str(50 * 2**20))
    with pytest.raises(MemoryBudgetError, match="--samples N"):
        grid_samples(grid)
    monkeypatch.setenv("HANDPINCH_MEMORY_LIMIT", str(100 * 2**20))
    assert grid_samples(grid).size == grid.size


@given(st.lists(st.integers(1, 70_000), min_size=1, max_size=4), st.integers(1, 20_000))
@settings(max_examples=60, deadline=None)
def test_parts_cut_every_kinematic_block_into_near_equal_pieces(sizes, size):
    bounds = np.cumsum([0, *sizes])
    ranges = tuple((int(a), int(b)) for a, b in zip(bounds[:-1], bounds[1:], strict=True))
    cut = parts(ranges, size)
    for i, (lo, hi) in enumerate(ranges):
        mine = [(a, b) for j, a, b in cut if j == i]
        assert mine[0][0] == 0 and mine[-1][1] == hi - lo
        assert all(p[1] == q[0] for p, q in zip(mine[:-1], mine[1:], strict=True))
        lengths = [b - a for a, b in mine]
        assert max(lengths) - min(lengths) <= 1 and min(lengths) >= 1
        assert len(mine) == -(-(hi - lo) // size)
    assert [j for j, _, _ in cut] == sorted(j for j, _, _ in cut)


@pytest.mark.parametrize("pinch", ["lateral", "tip"])
@pytest.mark.parametrize("jobs", [1, 2])
def test_a_one_unit_grid_streams_in_parts_with_the_masks_of_the_whole(case1, monkeypatch, pinch, jobs):
    """Case 1's Res 1 thumb is one kinematic unit; its parts (many, with a small ``min_block``)
    on one or two processes give the in-memory detector's masks."""
    grids = {d: JointGrid.for_digit(case1.digit(d), "res1") for d in case1.digits}
    s = {d: sample_digit(case1, d, g, frames=list(dict.fromkeys(
        [case1.digit(d).distal, case1.digit(d).tip, *case1.digit(d).points]))) for d, g in grids.items()}
    thumb = s["thumb"]
    assert len(grid_blocks(case1, "thumb", grids["thumb"]).ranges) == 1
    if pinch == "lateral":
        points = s["index"].phalanx_points()
        index = LateralIndex(points)
        whole = detect_lateral(thumb.distal, thumb.tip, points)
        pairs = [(whole.thumb, "thumb"), (whole.index, "index")]
    else:
        fingers = {f: (s[f].distal, s[f].tip) for f in case1.fingers}
        index = TipIndex(fingers)
        whole = detect_tip(thumb.distal, thumb.tip, fingers)
        pairs = [(np.stack(list(whole.thumb.values())), "thumb"), (np.concatenate(list(whole.finger.values()), 1),
                                                                   "finger")]
    monkeypatch.setattr(index, "min_block", 500, raising=False)
    calls = []
    block = index.block
    monkeypatch.setattr(index, "block", lambda d, t: calls.append(len(t)) or block(d, t))
    got = stream(case1, "thumb", grids["thumb"], index, jobs=jobs)
    if jobs == 1:
        assert len(calls) == -(-thumb.size // 820) and max(calls) <= 821  # 6,561 / 8 per part
    if pinch == "lateral":
        np.testing.assert_array_equal(got.thumb, pairs[0][0])
        np.testing.assert_array_equal(got.index, pairs[1][0])
    else:
        np.testing.assert_array_equal(np.stack(list(got.thumb.values())), pairs[0][0])
        np.testing.assert_array_equal(np.concatenate(list(got.finger.values()), 1), pairs[1][0])


def test_a_detector_with_no_min_block_gets_its_kinematic_blocks_whole(case1, monkeypatch):
    grid = JointGrid.for_digit(case1.digit("thumb"), "res1")
    s = sample_digit(case1, "index", JointGrid.for_digit(case1.digit("index"), "res1"))
    index = AlignmentIndex({"index": (s.distal, s.tip)})
    assert index.min_block is None
    calls = []
    block = index.block
    monkeypatch.setattr(index, "block", lambda d, t: calls.append(len(t)) or block(d, t))
    stream(case1, "thumb", grid, index, jobs=1)
    assert calls == [grid.size]  # one kinematic unit, one call

"""Batched frame positions against Pinocchio, one configuration at a time."""

from __future__ import annotations

import io
import pickle
import time
import zlib

import numpy as np
import pinocchio as pin
import pytest
from hypothesis import given, settings
from hypothesis import strategies as st

from handpinch.errors import FrameNotFound, MemoryBudgetError, ModelError, OptionError
from handpinch.grid import JointGrid
from handpinch.hand import Hand
from handpinch.kinematics import (
    DigitSamples,
    check_memory,
    configuration,
    estimate_bytes,
    frame_positions,
    iter_blocks,
    sample_digit,
)
from handpinch.load import build_hand
from handpinch.paper import CASES
from handpinch.spec import DigitSpec, HandSpec
from hands_catalog import erd_allegro, shared

TOL = 1e-12
N_RANDOM = 1000
INSPIRE = "inspire_hand_dexurdf/inspire_hand_right.urdf"


def _pinocchio(
    hand: Hand, digit: str, angles: np.ndarray, frames: list[str]
) -> dict[str, np.ndarray]:
    """Hand-frame positions from pin.framesForwardKinematics, one configuration at a time."""
    data = hand.model.createData()
    hand_from_world = np.linalg.inv(hand.world_from_hand)
    ids = [hand.frame_id(f) for f in frames]
    out = {f: np.empty((len(angles), 3)) for f in frames}
    for n, a in enumerate(angles):
        pin.framesForwardKinematics(hand.model, data, configuration(hand, digit, a))
        for f, fid in zip(frames, ids, strict=True):
            out[f][n] = hand_from_world[:3, :3] @ data.oMf[fid].translation + hand_from_world[:3, 3]
    return out


def _chain_frames(hand: Hand, digit: str) -> list[str]:
    """Every joint frame on the digit's chain (mimic joints included), the points and the tip."""
    d = hand.digit(digit)
    return list(
        dict.fromkeys([hand.model.names[j] for j in d.chain] + [d.distal, *d.points, d.tip])
    )


def _check_random_points(
    hand: Hand, digit: str, grid: JointGrid, frames: list[str], seed: int
) -> None:
    samples = sample_digit(hand, digit, grid, frames=frames)
    rng = np.random.default_rng(seed)
    idx = rng.integers(0, grid.size, size=N_RANDOM)
    idx[:2] = (0, grid.size - 1)  # both corners of the grid
    expected = _pinocchio(hand, digit, grid.angles(idx), frames)
    for f in frames:
        err = np.abs(samples.positions[f][idx] - expected[f]).max()
        assert err <= TOL, f"{hand.name} {digit} frame {f}: max error {err:.3e}"


@pytest.fixture(params=list(CASES))
def case_hand(request, paper_hands) -> Hand:
    return paper_hands[request.param]


@pytest.mark.parametrize("digit", ["thumb", "index", "middle", "ring", "little"])
def test_paper_cases_match_pinocchio(case_hand: Hand, digit: str) -> None:
    d = case_hand.digit(digit)
    grid = JointGrid.for_digit(d, "res2")
    assert grid.size >= N_RANDOM
    _check_random_points(
        case_hand, digit, grid, _chain_frames(case_hand, digit), seed=zlib.crc32(digit.encode())
    )


def _inspire() -> Hand:
    path = shared(INSPIRE)
    model = pin.buildModelFromUrdf(str(path), mimic=True)
    names = {
        "thumb": "thumb",
        "index": "index",
        "middle": "middle",
        "ring": "ring",
        "little": "pinky",
    }
    digits = {}
    for digit, prefix in names.items():
        joints = (
            ("thumb_proximal_yaw_joint", "thumb_proximal_pitch_joint")
            if digit == "thumb"
            else (f"{prefix}_proximal_joint",)
        )
        digits[digit] = DigitSpec(name=digit, joints=joints, tip=f"{prefix}_tip")
    return build_hand(model, HandSpec(digits=digits, name="inspire_right"), source=path)


def _allegro() -> Hand:
    found = erd_allegro()
    assert found is not None, "example-robot-data ships no allegro_right_hand.urdf"
    path = found[0]
    model = pin.buildModelFromUrdf(str(path), mimic=True)
    first = {"index": 0, "middle": 4, "ring": 8, "thumb": 12}
    digits = {
        digit: DigitSpec(
            name=digit,
            joints=tuple(f"joint_{k}.0" for k in range(j, j + 4)),
            tip=f"link_{j + 3}.0_tip",
        )
        for digit, j in sorted(first.items(), key=lambda kv: kv[0] != "thumb")
    }
    # A hand frame that is not the model's world frame, so the change of frame is exercised.
    rotation = pin.rpy.rpyToMatrix(0.3, -0.5, 1.1)
    spec = HandSpec(
        digits=digits,
        hand_rotation=tuple(map(tuple, rotation)),
        hand_origin=(0.01, -0.02, 0.03),
        name="allegro_right",
    )
    return build_hand(model, spec, source=path)


def test_inspire_hand_with_mimic_joints_matches_pinocchio() -> None:
    hand = _inspire()
    assert len(hand.model.mimicking_joints) == 6
    for digit in hand.digits:
        d = hand.digit(digit)
        # Fine steps so that one- and two-joint digits still have >= 1,000 grid points.
        grid = JointGrid.for_digit(d, step_deg=0.05 if d.dof == 1 else 1.0)
        assert grid.size >= N_RANDOM
        _check_random_points(hand, digit, grid, _chain_frames(hand, digit), seed=7)


def test_allegro_hand_matches_pinocchio() -> None:
    hand = _allegro()
    for digit in hand.digits:
        grid = JointGrid.for_digit(hand.digit(digit), "res1")
        _check_random_points(hand, digit, grid, _chain_frames(hand, digit), seed=11)


def test_frame_positions_equal_grid_positions(case_hand: Hand) -> None:
    for digit in case_hand.digits:
        d = case_hand.digit(digit)
        grid = JointGrid.for_digit(d, "res1")
        frames = _chain_frames(case_hand, digit)
        samples = sample_digit(case_hand, d, grid, frames=frames)
        idx = np.random.default_rng(3).integers(0, grid.size, 200)
        paired = frame_positions(case_hand, digit, grid.angles(idx), frames)
        for f in frames:
            np.testing.assert_allclose(paired[f], samples.positions[f][idx], rtol=0, atol=TOL)


@pytest.mark.parametrize("block_bytes", [1, 24 * 7, 5000, 10**6, 10**8])
def test_iter_blocks_equal_sample_digit(block_bytes: int, case4: Hand) -> None:
    hand = case4
    # Uneven, non-paper sample counts (thumb 384,160, index 126,711 configurations), so that
    # units do not divide the axes evenly and there are several of them.
    for digit, step in (("thumb", 7.0), ("index", 5.0)):
        grid = JointGrid.for_digit(hand.digit(digit), step_deg=step)
        assert grid.size > 2**16
        frames = _chain_frames(hand, digit)
        whole = sample_digit(hand, digit, grid, frames=frames)
        stops = [0]
        for start, stop, block in iter_blocks(
            hand, digit, grid, frames=frames, block_bytes=block_bytes, progress=stops.append
        ):
            assert start == stops[-1] and stop > start
            # About block_bytes, but never less than one unit of work.
            assert (stop - start) * 24 * len(frames) <= max(block_bytes, 2**16 * 24 * len(frames))
            for f in frames:
                assert block[f].shape == (stop - start, 3)
                np.testing.assert_array_equal(block[f], whole.positions[f][start:stop])
        assert stops[-1] == grid.size


def test_positions_do_not_depend_on_the_other_frames_asked_for(paper_hands) -> None:
    hand = paper_hands["case3"]
    d = hand.digit("index")
    grid = JointGrid.for_digit(d, "res2")
    every = sample_digit(hand, d, grid)
    alone = sample_digit(hand, d, grid, frames=[d.tip])
    np.testing.assert_array_equal(alone.tip, every.tip)


def test_one_long_axis_through_a_mimic_joint() -> None:
    # A single axis longer than a unit of work, and a tip that moves through a mimic joint
    # following an axis the chain has already reached.
    hand = _inspire()
    d = hand.digit("index")
    grid = JointGrid.from_ranges(d.joints, d.lower, d.upper, samples={d.joints[0]: 150_001})
    frames = _chain_frames(hand, "index")
    samples = sample_digit(hand, "index", grid, frames=frames)
    idx = np.random.default_rng(5).integers(0, grid.size, 300)
    expected = _pinocchio(hand, "index", grid.angles(idx), frames)
    for f in frames:
        np.testing.assert_allclose(samples.positions[f][idx], expected[f], rtol=0, atol=TOL)


def test_digit_samples_accessors(case1: Hand) -> None:
    hand = case1
    d = hand.digit("index")
    s = sample_digit(hand, "index")
    assert isinstance(s, DigitSamples)
    assert s.size == s.grid.size == JointGrid.for_digit(d, "res1").size
    assert s.distal.shape == s.tip.shape == (s.size, 3)
    assert s.distal_frame == d.distal and s.tip_frame == d.tip
    points = s.phalanx_points()
    assert points.shape == (s.size, len(d.points), 3)
    np.testing.assert_array_equal(points[:, -1], s.tip)


def test_frame_off_the_chain_is_refused(case1: Hand) -> None:
    hand = case1
    with pytest.raises(ModelError, match="thumb_tip.*not on the digit's chain") as info:
        sample_digit(hand, "index", frames=["thumb_tip"])
    assert info.value.path == "case1" and info.value.joint == "thumb_ip_fe"
    with pytest.raises(FrameNotFound, match="no frame 'index_nail'") as missing:
        sample_digit(hand, "index", frames=["index_nail"])
    assert missing.value.name == "index_nail" and "index_tip" in missing.value.valid


def test_bad_angles_and_memory_limit_are_option_errors(case1: Hand, monkeypatch: pytest.MonkeyPatch) -> None:
    with pytest.raises(OptionError, match=r"digit index has 3 joints, got angles of shape \(2, 2\)") as info:
        frame_positions(case1, "index", np.zeros((2, 2)))
    assert info.value.option == "angles"
    monkeypatch.setenv("HANDPINCH_MEMORY_LIMIT", "lots")
    with pytest.raises(OptionError, match="expected a number of bytes, got 'lots'") as env:
        sample_digit(case1, "index")
    assert env.value.option == "HANDPINCH_MEMORY_LIMIT"


def test_check_memory_says_how_much_and_what_to_do() -> None:
    with pytest.raises(MemoryBudgetError) as info:
        check_memory(3 * 2**30, "thumb positions", limit=1000)
    message = str(info.value)
    assert "thumb positions needs 3.00 GiB" in message
    assert "1000 B" in message
    assert "coarser grid" in message and "iter_blocks" in message
    check_memory(1000, "fits", limit=1000)  # at the limit is fine


def test_request_over_budget_fails_before_allocating(case4: Hand) -> None:
    hand = case4
    d = hand.digit("thumb")
    grid = JointGrid.for_digit(d, step_deg=0.01)  # about 1e21 configurations
    assert estimate_bytes(grid, 2) > 10**20
    t0 = time.perf_counter()
    with pytest.raises(MemoryBudgetError, match=r"needs .* but only 1.00 MiB may be used"):
        sample_digit(hand, "thumb", grid, frames=[d.distal, d.tip], memory_limit=2**20)
    with pytest.raises(MemoryBudgetError, match="HANDPINCH_MEMORY_LIMIT"):
        sample_digit(hand, "thumb", grid)  # the default budget is the machine's memory
    assert time.perf_counter() - t0 < 1.0


def test_memory_limit_from_environment(monkeypatch: pytest.MonkeyPatch, case1: Hand) -> None:
    hand = case1
    monkeypatch.setenv("HANDPINCH_MEMORY_LIMIT", "1e3")
    with pytest.raises(MemoryBudgetError):
        sample_digit(hand, "index")
    monkeypatch.setenv("HANDPINCH_MEMORY_LIMIT", "1e9")
    assert sample_digit(hand, "index").size == 594


def test_large_outputs_are_ordinary_arrays() -> None:
    from handpinch import kinematics

    n = kinematics._OWN_MAPPING_BYTES // 24 + 1  # large enough for its own mapping
    a = kinematics._empty_points(n)
    assert a.shape == (n, 3) and a.dtype == np.float64
    assert a.flags.c_contiguous and a.flags.writeable and a.flags.aligned
    a[...] = 1.5
    buffer = io.BytesIO()
    np.save(buffer, a[:10])
    buffer.seek(0)
    np.testing.assert_array_equal(np.load(buffer), np.full((10, 3), 1.5))
    assert pickle.loads(pickle.dumps(a[-2:])).sum() == 9.0


def test_no_frames_gives_no_positions(case1: Hand) -> None:
    hand = case1
    assert sample_digit(hand, "index", frames=[]).positions == {}
    assert [
        b
        for _, _, b in iter_blocks(
            hand, "index", JointGrid.for_digit(hand.digit("index")), frames=[]
        )
    ] == [{}]
    assert frame_positions(hand, "index", np.zeros((4, 3)), frames=[]) == {}


@settings(max_examples=40, deadline=None)
@given(data=st.data())
def test_property_random_small_grids_match_pinocchio(data, paper_hands) -> None:
    """Any small grid (random sub-ranges, 1-4 samples per joint): every configuration, every frame."""
    hand = paper_hands[data.draw(st.sampled_from(["case2", "case3"]))]
    digit = hand.digit(data.draw(st.sampled_from(list(hand.digits))))
    values = []
    for lo, hi in zip(digit.lower, digit.upper, strict=True):
        a = data.draw(st.floats(lo, hi, allow_nan=False))
        b = data.draw(st.floats(lo, hi, allow_nan=False))
        n = data.draw(st.integers(1, 4))
        values.append(np.linspace(min(a, b), max(a, b), n))
    grid = JointGrid(digit.joints, tuple(values))
    frames = _chain_frames(hand, digit.name)
    samples = sample_digit(hand, digit, grid, frames=frames)
    expected = _pinocchio(hand, digit.name, grid.angles(np.arange(grid.size)), frames)
    for f in frames:
        assert np.abs(samples.positions[f] - expected[f]).max() <= TOL, f

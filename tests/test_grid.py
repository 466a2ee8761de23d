"""Joint grids: the paper's sample counts (Table 11), sampling rules and flat indexing."""

from __future__ import annotations

import json
import math

import numpy as np
import pytest

from handpinch.cli import main
from handpinch.errors import NotFoundError, OptionError
from handpinch.grid import JointGrid, samples_for_range, samples_for_step
from handpinch.load import load_hand
from handpinch.paper import CASES

DEG = math.pi / 180

# Table 11 and Section 5.2: configurations per digit kind (finger DoF / thumb DoF).
PAPER_COUNTS = {
    "res1": {"finger3": 594, "finger4": 5_346, "thumb4": 6_561, "thumb5": 39_366},
    "res3": {"finger3": 19_800, "finger4": 594_000, "thumb4": 810_000, "thumb5": 16_200_000},
}


def _expected(case: str, digit: str, res: str) -> int:
    c = CASES[case]
    kind = f"thumb{c.thumb_dof}" if digit == "thumb" else f"finger{c.finger_dof}"
    return PAPER_COUNTS[res][kind]


@pytest.mark.parametrize("res", list(PAPER_COUNTS))
@pytest.mark.parametrize("case", list(CASES))
def test_paper_counts_from_joint_grids(case: str, res: str, paper_hands) -> None:
    hand = paper_hands[case]
    assert list(hand.digits) == ["thumb", "index", "middle", "ring", "little"]
    for digit, d in hand.digits.items():
        assert JointGrid.for_digit(d, res).size == _expected(case, digit, res), digit


@pytest.mark.parametrize("res", list(PAPER_COUNTS))
@pytest.mark.parametrize("case", list(CASES))
def test_paper_counts_from_the_info_command(
    case: str, res: str, capsys: pytest.CaptureFixture
) -> None:
    assert main(["info", case, "--res", res, "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["grid"]["resolution"] == res
    for digit, entry in info["digits"].items():
        assert entry["samples"] == _expected(case, digit, res), digit
        assert entry["samples"] == math.prod(j["samples"] for j in entry["joints"])


@pytest.mark.parametrize(
    ("degrees", "counts"), [(90, (9, 18, 30)), (60, (6, 12, 20)), (130, (11, 22, 33))]
)
def test_samples_for_the_papers_ranges(degrees: int, counts: tuple[int, int, int]) -> None:
    for res, n in zip(("res1", "res2", "res3"), counts, strict=True):
        assert samples_for_range(0.0, degrees * DEG, res) == n
        assert samples_for_range(-degrees * DEG / 2, degrees * DEG / 2, res) == n
    # Table 9's MCP range, -pi/2 to 2 pi/9, is 130 degrees up to rounding.
    assert samples_for_range(-math.pi / 2, 2 * math.pi / 9, "res3") == 33



@pytest.mark.parametrize(("degrees", "res3", "res4", "res5"), [(90, 30, 45, 60), (60, 20, 30, 40), (130, 33, 50, 66)])
def test_res4_and_res5_refine_res3_by_one_and_a_half_and_two(degrees: int, res3: int, res4: int, res5: int) -> None:
    """Past the paper: 1.5 and 2 times the Res 3 samples of each range, endpoints included."""
    assert samples_for_range(0.0, degrees * DEG, "res3") == res3
    assert samples_for_range(0.0, degrees * DEG, "res4") == res4 == math.floor(1.5 * res3 + 0.5)
    assert samples_for_range(0.0, degrees * DEG, "res5") == res5 == 2 * res3
    # Other ranges get steps of 2 and 1.5 degrees: 120 deg -> 60 and 80 samples.
    assert samples_for_range(0.0, 120 * DEG, "res4") == 60
    assert samples_for_range(0.0, 120 * DEG, "res5") == 80


def test_res5_grid_of_case4_is_counted_before_it_is_sampled(case4) -> None:
    thumb = JointGrid.for_digit(case4.digit("thumb"), "res5")
    assert thumb.shape == (60, 60, 40, 60, 60) and thumb.size == 518_400_000


def test_samples_for_other_ranges() -> None:
    assert samples_for_range(0.0, 0.0, "res1") == 1  # a fixed joint
    assert samples_for_range(0.3, 0.3 + 1e-13, "res3") == 1
    assert samples_for_range(0.0, 1 * DEG, "res1") == 2  # never fewer than both ends
    assert samples_for_range(0.0, 120 * DEG, "res1") == 12
    assert samples_for_range(0.0, 120 * DEG, "res2") == 24
    assert samples_for_range(0.0, 120 * DEG, "res3") == 40
    assert samples_for_range(0.0, 97 * DEG, "res1") == 10
    assert samples_for_range(0.0, (90 + 1e-7) * DEG, "res3") == 30  # within 1e-6 deg of 90
    assert samples_for_range(0.0, 91 * DEG, "res3") == 30  # round(91 / 3)


def test_samples_for_range_rejects_bad_input() -> None:
    with pytest.raises(OptionError, match="inverted") as info:
        samples_for_range(1.0, 0.0, "res1")
    assert info.value.option == "range"
    with pytest.raises(NotFoundError, match="res6.*res1, res2, res3, res4, res5") as unknown:
        samples_for_range(0.0, 1.0, "res6")
    assert (unknown.value.kind, unknown.value.name) == ("resolution", "res6")


def test_samples_for_step() -> None:
    assert samples_for_step(0.0, 90 * DEG, 10.0) == 10  # a multiple: 0, 10, ..., 90
    assert samples_for_step(0.0, 90 * DEG, 30.0) == 4
    assert samples_for_step(0.0, 95 * DEG, 10.0) == 11  # spacing 9.5 deg <= 10
    assert samples_for_step(0.0, 5 * DEG, 10.0) == 2  # a step wider than the range
    assert samples_for_step(0.2, 0.2, 1.0) == 1
    for bad in (0.0, -1.0, float("nan")):
        with pytest.raises(OptionError, match="positive") as info:
            samples_for_step(0.0, 1.0, bad)
        assert info.value.option == "step_deg"


@pytest.mark.parametrize("step", [0.7, 3.0, 7.5, 45.0])
def test_step_grids_never_exceed_the_step(step: float, case4) -> None:
    d = case4.digit("thumb")
    grid = JointGrid.for_digit(d, step_deg=step)
    for v, lo, hi in zip(grid.values, d.lower, d.upper, strict=True):
        assert v[0] == lo and v[-1] == hi  # endpoints included
        gaps = np.degrees(np.diff(v))
        assert gaps.max() <= step + 1e-9
        assert (
            v.size == 2 or gaps.max() > step * (v.size - 2) / (v.size - 1) - 1e-9
        )  # not finer than needed


def test_from_ranges_overrides_and_validation() -> None:
    grid = JointGrid.from_ranges(
        ("a", "b"), np.array([0.0, -1.0]), np.array([1.0, 1.0]), resolution="res1", samples={"b": 3}
    )
    assert grid.shape == (round(math.degrees(1.0) / 10), 3)
    np.testing.assert_array_equal(grid.values[1], [-1.0, 0.0, 1.0])
    with pytest.raises(OptionError, match="'b'.*>= 1") as info:
        JointGrid.from_ranges(("a", "b"), np.zeros(2), np.ones(2), samples={"b": 0})
    assert info.value.option == "samples"
    with pytest.raises(ValueError, match="2 joints but 1") as mismatch:  # an OptionError is a ValueError
        JointGrid(("a", "b"), (np.zeros(3),))
    assert isinstance(mismatch.value, OptionError) and mismatch.value.option == "values"
    with pytest.raises(OptionError, match="'a'") as info:
        JointGrid(("a",), (np.array([0.0, np.nan]),))
    assert info.value.option == "values"


def test_for_digit_range_override(case1) -> None:
    d = case1.digit("index")
    grid = JointGrid.for_digit(d, "res1", ranges={"index_mcp_fe": (-math.pi / 2, 0.0)})
    assert grid.shape == (6, 9, 9)
    assert grid.values[1][-1] == 0.0
    with pytest.raises(NotFoundError, match="no joint 'thumb_ip_fe'") as info:
        JointGrid.for_digit(d, "res1", ranges={"thumb_ip_fe": (0.0, 1.0)})
    assert (info.value.kind, info.value.name, info.value.valid) == ("joint", "thumb_ip_fe", sorted(d.joints))


def test_angles_and_index_round_trip(case4) -> None:
    d = case4.digit("thumb")
    grid = JointGrid.for_digit(d, "res3")
    rng = np.random.default_rng(0)
    flat = rng.integers(0, grid.size, 5000)
    flat[:2] = (0, grid.size - 1)
    angles = grid.angles(flat)
    assert angles.shape == (flat.size, grid.ndim)
    per_joint = np.stack(
        [np.searchsorted(v, angles[:, k]) for k, v in enumerate(grid.values)], axis=-1
    )
    for k, v in enumerate(grid.values):
        np.testing.assert_array_equal(v[per_joint[:, k]], angles[:, k])
    np.testing.assert_array_equal(grid.index(per_joint), flat)
    # C order: the last joint varies fastest.
    np.testing.assert_array_equal(
        grid.angles(1), [v[0] for v in grid.values[:-1]] + [grid.values[-1][1]]
    )
    assert grid.angles(7).shape == (grid.ndim,)
    with pytest.raises(IndexError):
        grid.angles(grid.size)
    with pytest.raises(IndexError):
        grid.angles(np.array([0, -1]))


def test_describe(paper_hands) -> None:
    d = paper_hands["case2"].digit("thumb")
    described = JointGrid.for_digit(d, "res1").describe()
    assert [j["joint"] for j in described] == list(d.joints)
    assert [j["samples"] for j in described] == [9, 9, 6, 9, 9]
    assert described[0]["lower"] == 0.0 and described[0]["upper"] == pytest.approx(math.pi / 2)


PRISMATIC_HAND = """<robot name="slider">
  <link name="palm"/>
  <joint name="thumb_j1" type="revolute"><parent link="palm"/><child link="thumb_l1"/>
    <origin xyz="0.02 0.03 0"/><axis xyz="1 0 0"/><limit lower="0" upper="1.5708" effort="1" velocity="1"/></joint>
  <link name="thumb_l1"/>
  <joint name="thumb_tip_joint" type="fixed"><parent link="thumb_l1"/><child link="thumb_tip"/><origin xyz="0 0 0.05"/></joint>
  <link name="thumb_tip"/>
  <joint name="index_slide" type="prismatic"><parent link="palm"/><child link="index_l1"/>
    <origin xyz="0 0 0.08"/><axis xyz="0 0 1"/><limit lower="0" upper="0.02" effort="1" velocity="1"/></joint>
  <link name="index_l1"/>
  <joint name="index_tip_joint" type="fixed"><parent link="index_l1"/><child link="index_tip"/><origin xyz="0 0 0.05"/></joint>
  <link name="index_tip"/>
</robot>
"""


def test_prismatic_joints_are_sized_like_a_quarter_turn(tmp_path, capsys):
    path = tmp_path / "slider.urdf"
    path.write_text(PRISMATIC_HAND)
    hand = load_hand(path)
    assert hand.digit("index").units == ("m",) and hand.digit("thumb").units == ("rad",)
    for res, n in (("res1", 9), ("res3", 30)):
        assert JointGrid.for_digit(hand.digit("index"), res).shape == (n,)
    assert JointGrid.for_digit(hand.digit("index"), step_deg=10).shape == (10,)
    assert main(["info", str(path), "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["digits"]["index"]["joints"][0]["unit"] == "m"

"""The generated URDFs are the paper's hands: in sync with xacro/, and equal to its DH tables.

The URDF files are read by Pinocchio once per session (the ``paper_hands`` fixture).
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin
import pytest

from handpinch.build import build_cases, case_urdf_text, render_xacro
from handpinch.errors import ModelError, OptionError
from handpinch.paper import CASES, case_urdf, data_dir

PI = math.pi
TOL = 1e-12
N_RANDOM = 1000

# Constants of the paper's Tables 3 and 4 (read as in docs/reproduction.md), in hand lengths.
KNUCKLE_HEIGHT, SPACING = 0.55, 0.18
FINGER_LINKS = {3: (0.23, 0.22), 4: (0.23, 0.12, 0.10)}
A0, A1, A2, A3, A4 = 0.1, 0.1, 0.24, 0.16, 0.11  # a0'..a2', a3' = a6', a4' = a7'
FINGERS = ("index", "middle", "ring", "little")

# Ranges (Tables 9 and 10 as read in docs/reproduction.md).
AA, MCP, FE, OR = (-PI / 6, PI / 6), (-PI / 2, 2 * PI / 9), (-PI / 2, 0.0), (0.0, PI / 2)


def _finger_rows(f: str, dof: int) -> list[tuple]:
    """Rows (alpha_{i-1}, a_{i-1}, theta_i (a number, or (joint, range)), frame of row i)."""
    links = FINGER_LINKS[dof]
    rows = [
        (PI / 2, 0.0, PI / 2, f"{f}_knuckle"),
        (PI / 2, 0.0, (f"{f}_mcp_aa", AA), f"{f}_mcp"),  # a1 = d2 = 0: see the base shift
        (-PI / 2, 0.0, (f"{f}_mcp_fe", MCP), f"{f}_proximal"),
        (0.0, links[0], (f"{f}_pip_fe", FE), f"{f}_middle" if dof == 4 else f"{f}_distal"),
    ]
    if dof == 4:
        rows.append((0.0, links[1], (f"{f}_dip_fe", FE), f"{f}_distal"))
    return [*rows, (0.0, links[-1], 0.0, f"{f}_tip")]


def _thumb_rows(dof: int) -> list[tuple]:
    if dof == 4:  # Table 7
        return [
            (0.0, A0, ("thumb_cmc_or", OR), "thumb_metacarpal_base"),
            (-PI / 2, A1, ("thumb_cmc_aa", FE), "thumb_metacarpal"),
            (PI / 2, A2, ("thumb_mcp_fe", FE), "thumb_proximal"),
            (0.0, A3, ("thumb_ip_fe", FE), "thumb_distal"),
            (0.0, A4, 0.0, "thumb_tip"),
        ]
    return [  # Table 5
        (0.0, A0, ("thumb_cmc_or", OR), "thumb_metacarpal_base"),
        (-PI / 2, A1, ("thumb_cmc_fe", FE), "thumb_metacarpal"),
        (PI / 2, A2, PI / 2, "thumb_mcp_base"),
        (PI / 2, 0.0, ("thumb_mcp_aa", AA), "thumb_mcp"),
        (-PI / 2, 0.0, -PI / 2, "thumb_mcp_fe_base"),
        (-PI / 2, 0.0, ("thumb_mcp_fe", FE), "thumb_proximal"),
        (0.0, A3, ("thumb_ip_fe", FE), "thumb_distal"),
        (0.0, A4, 0.0, "thumb_tip"),
    ]


def _digit_rows(case: str) -> dict[str, tuple[np.ndarray, list[tuple]]]:
    """Per digit: the base placement in the hand frame, then its DH rows."""
    c = CASES[case]
    out = {"thumb": (np.eye(4), _thumb_rows(c.thumb_dof))}
    for k, f in enumerate(FINGERS):
        base = np.eye(4)
        base[:3, 3] = (0.0, -k * SPACING, KNUCKLE_HEIGHT)
        out[f] = (base, _finger_rows(f, c.finger_dof))
    return out


def _rot_x(alpha: float) -> np.ndarray:
    c, s = math.cos(alpha), math.sin(alpha)  # no snapping of cos(pi/2) to 0
    return np.array([[1, 0, 0, 0], [0, c, -s, 0], [0, s, c, 0], [0, 0, 0, 1.0]])


def _trans_x(a: float) -> np.ndarray:
    t = np.eye(4)
    t[0, 3] = a
    return t


def _rot_z(theta: np.ndarray) -> np.ndarray:
    theta = np.asarray(theta, dtype=float)
    t = np.zeros(theta.shape + (4, 4))
    c, s = np.cos(theta), np.sin(theta)
    t[..., 0, 0], t[..., 0, 1], t[..., 1, 0], t[..., 1, 1] = c, -s, s, c
    t[..., 2, 2] = t[..., 3, 3] = 1.0
    return t


def _dh_frames(
    base: np.ndarray, rows: list[tuple], angles: dict[str, np.ndarray], n: int
) -> dict[str, np.ndarray]:
    """Frames (n, 4, 4) of modified DH: T_{i-1,i} = RotX(alpha) TransX(a) RotZ(theta) TransZ(d).

    d = 0 in every row used here.
    """
    t = base
    frames = {}
    for alpha, a, theta, name in rows:
        value = angles[theta[0]] if isinstance(theta, tuple) else theta
        t = t @ _rot_x(alpha) @ _trans_x(a) @ _rot_z(value)
        frames[name] = np.broadcast_to(t, (n, 4, 4))
    return frames


def _random_angles(case: str, rng: np.random.Generator, n: int) -> dict[str, np.ndarray]:
    angles = {}
    for _, rows in _digit_rows(case).values():
        for _, _, theta, _ in rows:
            if isinstance(theta, tuple):
                joint, (lo, hi) = theta
                angles[joint] = rng.uniform(lo, hi, n)
    return angles


def _q(model: pin.Model, angles: dict[str, np.ndarray], n: int) -> np.ndarray:
    q = np.zeros(model.nq)
    for joint, values in angles.items():
        q[model.joints[model.getJointId(joint)].idx_q] = values[n]
    return q


@pytest.mark.parametrize("case", list(CASES))
def test_committed_urdf_is_regenerated_byte_for_byte(case: str) -> None:
    assert case_urdf_text(case).encode("utf-8") == case_urdf(case).read_bytes()


@pytest.mark.parametrize("case", list(CASES))
def test_joint_ranges_are_the_papers(case: str, paper_hands) -> None:
    model = paper_hands[case].model  # the committed URDF as Pinocchio reads it
    expected = {}
    for _, rows in _digit_rows(case).values():
        expected.update({t[0]: t[1] for _, _, t, _ in rows if isinstance(t, tuple)})
    movable = {model.names[j] for j in range(1, model.njoints)}
    assert movable == set(expected)
    for joint, (lo, hi) in expected.items():
        iq = model.joints[model.getJointId(joint)].idx_q
        assert model.lowerPositionLimit[iq] == pytest.approx(lo, abs=1e-15), joint
        assert model.upperPositionLimit[iq] == pytest.approx(hi, abs=1e-15), joint


@pytest.mark.parametrize("case", list(CASES))
def test_pinocchio_placements_equal_the_dh_tables(case: str, paper_hands) -> None:
    model = paper_hands[case].model  # the committed URDF as Pinocchio reads it
    data = model.createData()
    angles = _random_angles(case, np.random.default_rng(int(case[-1])), N_RANDOM)
    digits = _digit_rows(case)
    expected = {d: _dh_frames(base, rows, angles, N_RANDOM) for d, (base, rows) in digits.items()}
    worst = 0.0
    for n in range(N_RANDOM):
        pin.framesForwardKinematics(model, data, _q(model, angles, n))
        for digit, (_, rows) in digits.items():
            for _, _, theta, frame in rows:
                want = expected[digit][frame][n]
                # The link frame of every row (full 4x4), and the joint frame of actuated rows.
                assert model.existFrame(frame), frame
                got = [data.oMf[model.getFrameId(frame)].homogeneous]
                if isinstance(theta, tuple):
                    got.append(data.oMi[model.getJointId(theta[0])].homogeneous)
                for g in got:
                    worst = max(worst, float(np.abs(g - want).max()))
    assert worst <= TOL, f"{case}: largest difference from the DH tables {worst:.3e}"


@pytest.mark.parametrize("case", list(CASES))
def test_zero_posture_and_flexion_direction(case: str, paper_hands) -> None:
    model = paper_hands[case].model  # the committed URDF as Pinocchio reads it
    data = model.createData()
    pin.framesForwardKinematics(model, data, np.zeros(model.nq))
    for k, f in enumerate(FINGERS):
        knuckle = data.oMi[model.getJointId(f"{f}_mcp_aa")].translation
        tip = data.oMf[model.getFrameId(f"{f}_tip")].translation
        np.testing.assert_allclose(knuckle, (0.0, -k * SPACING, KNUCKLE_HEIGHT), atol=TOL)
        # Fingers point along +z_o and end at the hand length: HL = d1 + l_f = 0.55 + 0.45.
        np.testing.assert_allclose(tip, (0.0, -k * SPACING, 1.0), atol=TOL)
    for joint in ("index_mcp_fe", "index_pip_fe"):
        q = np.zeros(model.nq)
        q[model.joints[model.getJointId(joint)].idx_q] = -0.4  # flexion is a negative angle
        pin.framesForwardKinematics(model, data, q)
        tip = data.oMf[model.getFrameId("index_tip")].translation
        assert tip[0] > 0.05, f"{case}: flexing {joint} moved the tip to x = {tip[0]:.3f}"
        assert abs(tip[1]) < TOL and tip[2] < 1.0


def _lengths(root: ET.Element) -> list[float]:
    """Every length in a URDF, in document order: origins and geometry sizes."""
    values = []
    for el in root.iter():
        for attr in ("xyz", "size", "radius", "length"):
            if attr in el.attrib and el.tag not in ("limit", "axis"):  # axes are directions
                values.extend(float(v) for v in el.attrib[attr].split())
    return values


@pytest.mark.parametrize("case", ["case1", "case4"])
def test_hand_length_scales_every_position(case: str) -> None:
    args = CASES[case].xacro_args
    unit = render_xacro(data_dir("xacro") / "hand.xacro", args)
    metric = render_xacro(data_dir("xacro") / "hand.xacro", {**args, "hand_length": "0.19"})
    a, b = _lengths(ET.fromstring(unit)), _lengths(ET.fromstring(metric))
    assert len(a) == len(b) > 100
    np.testing.assert_allclose(b, 0.19 * np.array(a), rtol=1e-14, atol=1e-15)
    # The same through Pinocchio: positions scale, rotations do not.
    m1, m2 = pin.buildModelFromXML(unit), pin.buildModelFromXML(metric)
    d1, d2 = m1.createData(), m2.createData()
    rng = np.random.default_rng(1)
    for _ in range(50):
        q = rng.uniform(m1.lowerPositionLimit, m1.upperPositionLimit)
        pin.framesForwardKinematics(m1, d1, q)
        pin.framesForwardKinematics(m2, d2, q)
        for f1, f2 in zip(d1.oMf, d2.oMf, strict=True):
            np.testing.assert_allclose(f2.translation, 0.19 * f1.translation, atol=TOL)
            np.testing.assert_allclose(f2.rotation, f1.rotation, atol=TOL)


def test_build_refuses_an_output_that_is_a_file(tmp_path) -> None:
    target = tmp_path / "urdf"
    target.write_text("not a folder")
    with pytest.raises(OptionError, match="exists and is not a folder") as info:
        build_cases(target)
    assert info.value.option == "--out" and str(target) in str(info.value)


def test_render_xacro_names_the_file(tmp_path) -> None:
    with pytest.raises(ModelError, match="no such xacro file") as info:
        render_xacro(tmp_path / "none.xacro")
    assert info.value.path == str(tmp_path / "none.xacro")
    bad = tmp_path / "bad.xacro"
    bad.write_text('<robot xmlns:xacro="http://www.ros.org/wiki/xacro"><xacro:call macro="none"/></robot>')
    with pytest.raises(ModelError, match="xacro failed") as info:
        render_xacro(bad)
    assert info.value.path == str(bad)

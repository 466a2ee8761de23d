"""Damaged model files found by the fuzz (tests/test_fuzz.py), one case each, and the capture
of C++ parser output they rely on.

Each case edits a fixture in a way the fuzz found to end in a traceback, in a message full of
C++ text, or in a model Pinocchio misread without a word; where MuJoCo is the authority (MJCF)
the test checks that MuJoCo refuses the file too.
"""

from __future__ import annotations

import ctypes
import os
import subprocess
import sys
import warnings
from dataclasses import replace

import mujoco
import numpy as np
import pytest

from handpinch.cli import main
from handpinch.errors import MemoryBudgetError, ModelError
from handpinch.grid import JointGrid, samples_for_step
from handpinch.load import load_hand
from handpinch.loaders.capture import capture_stderr, first_message
from hands_catalog import MODELS, REPO

# --------------------------------------------------------------------------- capture


def test_capture_reads_what_c_code_writes_to_descriptor_2(capfd):
    with capture_stderr() as err:
        os.write(2, b"Error:   from C\n")
    assert err.text == "Error:   from C\n"
    assert capfd.readouterr().err == ""


def test_capture_of_stdout_includes_c_stdio_output(capfd):
    libc = ctypes.CDLL(None)
    with capture_stderr(stdout=True) as err:
        libc.printf(b"Warning - buffered by C\n")  # C stdio: flushed before the restore
        os.write(2, b"Error: on 2\n")
    assert err.text == "Error: on 2\nWarning - buffered by C\n"
    assert capfd.readouterr() == ("", "")


def test_capture_restores_descriptor_2_after_an_exception(capfd):
    before = os.fstat(2).st_ino
    with pytest.raises(RuntimeError), capture_stderr() as err:
        os.write(2, b"before the failure\n")
        raise RuntimeError
    assert err.text == "before the failure\n"
    assert os.fstat(2).st_ino == before
    os.write(2, b"after\n")
    assert capfd.readouterr().err == "after\n"


def test_capture_of_megabytes_does_not_block():
    chunk = b"x" * 65536  # a pipe would fill after one chunk and block the writer
    with capture_stderr() as err:
        for _ in range(48):
            os.write(2, chunk)
    assert len(err.text) >= 16 * len(chunk) and set(err.text) == {"x"}


def test_capture_with_descriptor_2_closed_leaves_it_closed():
    code = ("import os\nfrom handpinch.loaders.capture import capture_stderr\nos.close(2)\n"
            "with capture_stderr() as err:\n    os.write(2, b'Error: x\\n')\nprint(repr(err.text))\n"
            "try:\n    os.fstat(2)\n    print('open')\nexcept OSError:\n    print('closed')\n")
    env = {**os.environ, "PYTHONPATH": str(REPO / "src")}
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, env=env,
                          timeout=60, check=True)
    assert done.stdout.splitlines() == ["'Error: x\\n'", "closed"]


@pytest.mark.parametrize(("text", "expected"), [
    ("Error:   Joint [j0] has no known type [bogus]\n         at line 566 in /x/joint.cpp\n"
     "Error:   joint xml is not initialized correctly\n         at line 243 in /x/model.cpp\n",
     "Joint [j0] has no known type [bogus]"),
    ("Warning: Geometry tag contains no child element.\n         at line 9 in /x/link.cpp\n",
     "Geometry tag contains no child element."),
    ("From file: /x/mjcf-graph.cpp\nin function: void f()\nat line: 1079\nmessage:\nUnknown joint type\n",
     "Unknown joint type"),
    ("The XML stream does not contain a valid URDF model.", "The XML stream does not contain a valid URDF model."),
    ("\n  \n", ""),
])
def test_first_message(text, expected):
    assert first_message(text) == expected


def test_first_message_prefers_errors_to_warnings():
    text = "Warning: first a warning\n at line 1 in /a.cpp\nError:   then the error\n at line 2 in /b.cpp\n"
    assert first_message(text) == "then the error"
    assert first_message("Warning: only a warning\n", level="Error:") == ""


# --------------------------------------------------------------------------- damaged files


def _edit(tmp_path, fixture: str, old: str, new: str):
    text = (MODELS / fixture).read_text(encoding="utf-8")
    assert old in text, old
    path = tmp_path / fixture
    path.write_text(text.replace(old, new, 1), encoding="utf-8")
    return path


L0 = '<body name="l0" pos="0 0.02 0.08">'
# fixture, old text, new text, part of the message, MuJoCo refuses it too
MJCF_CASES = {
    # Pinocchio read these as 1, as uninitialised memory and as the largest double.
    "comma decimal": (L0, L0.replace("0.08", "1,5"), "pos='0 0.02 1,5': '1,5' is not a number", True),
    "short position": (L0, L0.replace("0 0.02 0.08", "0 0.02"), "pos='0 0.02' has 2 numbers, expected 3", True),
    "overflowing number": (L0, L0.replace("0.08", "1e400"), "1e400 is not a finite number", True),
    "NaN position": (L0, L0.replace("0.08", "nan"), "nan is not a finite number", False),
    # Once an OverflowError in the grid (a range of 1e308 rad has no sample count).
    "huge range": ('range="0 1.5"', 'range="0 1e308"', "<joint name='j0'> range='0 1e308'", False),
    "zero axis": ('axis="0 1 0"', 'axis="0 0 0"', "axis='0 0 0' is a zero vector", True),
    # Pinocchio: "Unknown joint type", "geomType does not exist", "unordered_map::at".
    "joint type": ('<joint name="j0"', '<joint name="j0" type="bogus"', "<joint name='j0'> has an unknown type 'bogus'", True),
    "geom type": ('<geom name="palm"', '<geom name="palm" type="plate"', "<geom name='palm'> has an unknown type 'plate'", True),
    "default class": ('<geom pos="0 0 0.015"/>', '<geom class="ghost" pos="0 0 0.015"/>', "unknown default class class='ghost'", True),
    # Pinocchio: "Model does not have any body named ..." or a lost joint.
    "repeated joint": ('<joint name="j1"', '<joint name="j0"', "<joint name='j0'> repeats the name", True),
    "repeated body": ('<body name="l1"', '<body name="l0"', "<body name='l0'> repeats the name", True),
}


@pytest.mark.parametrize("case", sorted(MJCF_CASES))
def test_damaged_mjcf_is_refused_naming_what_is_wrong(case, tmp_path, capfd):
    old, new, expected, mujoco_refuses = MJCF_CASES[case]
    path = _edit(tmp_path, "mini_hand.xml", old, new)
    with pytest.raises(ModelError) as info:
        load_hand(path)
    assert str(info.value).startswith(f"{path}: ") and expected in str(info.value)
    assert "\n" not in str(info.value)
    assert capfd.readouterr() == ("", "")
    if mujoco_refuses:
        with pytest.raises(ValueError):
            mujoco.MjModel.from_xml_path(str(path))


def test_empty_mjcf_attribute_reads_as_absent_like_mujoco(tmp_path):
    # Pinocchio read pos="" as whatever was in memory (1e243 and the like).
    path = _edit(tmp_path, "mini_hand.xml", L0, L0.replace("0 0.02 0.08", ""))
    hand = load_hand(path)
    placement = hand.model.jointPlacements[hand.model.getJointId("j0")].translation
    authority = mujoco.MjModel.from_xml_path(str(path))
    assert np.array_equal(placement, authority.body("l0").pos)


@pytest.mark.parametrize(("text", "expected"), [
    ('<mujoco><worldbody><geom size="1"/></worldbody></mujoco>', "has no <body> in its <worldbody>"),
    ('<mujoco><include/><worldbody/></mujoco>', "an <include> has no file name"),
])
def test_mjcf_without_a_robot_is_refused(text, expected, tmp_path):
    path = tmp_path / "scene.xml"
    path.write_text(text, encoding="utf-8")
    with pytest.raises(ModelError, match=expected):
        load_hand(path)


URDF_CASES = {
    # urdfdom dropped the collision and handpinch's own geometry reader raised ValueError.
    "comma decimal in a collision": ('<collision><origin xyz="0 0 0.015"/>', '<collision><origin xyz="0 0 0,015"/>',
                                     "<origin> of <link name='l1'> xyz='0 0 0,015': '0,015' is not a number"),
    "huge origin": ('<origin xyz="0 0 0.04"', '<origin xyz="0 0 1e300"', "<origin> of <joint name='j1'> xyz='0 0 1e300'"),
    "zero axis": ('<axis xyz="0 1 0"/>', '<axis xyz="0 0 0"/>', "<axis> of <joint name='j0'> xyz='0 0 0' is a zero vector"),
    "child without a link": ('<child link="l1"/>', "<child/>", "joint 'j1' has a <child> without a link name"),
    # urdfdom's reason was on stderr, above "The XML stream does not contain a valid URDF model".
    "unknown joint type": ('type="revolute"', 'type="bogus"', "Pinocchio cannot read this URDF: Joint [j0] has no known type [bogus]"),
}


@pytest.mark.parametrize("case", sorted(URDF_CASES))
def test_damaged_urdf_exits_2_with_one_line(case, tmp_path, capfd):
    old, new, expected = URDF_CASES[case]
    path = _edit(tmp_path, "mini_hand.urdf", old, new)
    assert main(["info", str(path)]) == 2
    out, err = capfd.readouterr()
    assert out == "" and expected in err, err
    assert len(err.splitlines()) == 1 and err.startswith(f"handpinch: error: {path}: ")
    assert ".cpp" not in err and "at line" not in err


def test_urdf_parser_complaint_about_a_model_that_loads_is_one_warning(tmp_path, capfd):
    # urdfdom drops a <geometry> with no shape and says so on stderr; the model still loads.
    path = _edit(tmp_path, "mini_hand.urdf", '<box size="0.01 0.01 0.03"/>', "")
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        hand = load_hand(path)
    assert hand.digits
    assert capfd.readouterr() == ("", "")
    messages = [str(w.message) for w in caught]
    assert messages == [f"{path}: the URDF parser reported (the model loaded anyway): "
                        "Geometry tag contains no child element."]


def test_mjcf_parser_warning_on_stdout_is_one_warning(tmp_path, capfd, monkeypatch):
    # Pinocchio's MJCF reader (used without MuJoCo) printed "Warning - Only texture with files
    # are supported" on stdout.
    from handpinch.loaders import mujoco as compiled

    monkeypatch.setattr(compiled, "available", lambda: False)
    path = _edit(tmp_path, "mini_hand.xml", "<default>",
                 '<asset><texture name="t" type="2d" width="8" height="8"/></asset><default>')
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        load_hand(path)
    assert capfd.readouterr() == ("", "")
    assert [str(w.message) for w in caught] == [
        f"{path}: the MJCF parser reported (the model loaded anyway): Only texture with files are supported"]


def test_range_too_wide_to_sample_names_the_joint(tmp_path, capfd):
    path = _edit(tmp_path, "mini_hand.urdf", 'upper="1.5"', 'upper="1e300"')
    assert main(["info", str(path)]) == 2
    err = capfd.readouterr().err
    assert len(err.splitlines()) == 1 and "joint 'j0': range [0, 1e+300] would need" in err
    with pytest.raises(MemoryBudgetError, match="joint 'j': range"):
        JointGrid.from_ranges(("j",), np.array([0.0]), np.array([1e308]))
    with pytest.raises(MemoryBudgetError, match="more than 1,000,000"):
        samples_for_step(0.0, 1.5, 1e-300)


def test_viewer_geometry_failure_is_one_warning_without_parser_noise(tmp_path, capfd):
    from handpinch.viz.viewer import _visual_model

    hand = load_hand(MODELS / "mini_hand.urdf")
    bad = _edit(tmp_path, "mini_hand.urdf", 'type="revolute"', 'type="bogus"')
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert _visual_model(replace(hand, source=bad), {}) is None
    assert capfd.readouterr() == ("", "")
    assert len(caught) == 1 and "Joint [j0] has no known type [bogus]" in str(caught[0].message)


def test_texture_without_files_does_not_stop_mujoco(tmp_path, capfd):
    # MuJoCo refuses a 2D texture with neither file nor builtin; kinematics reads no texture.
    path = _edit(tmp_path, "mini_hand.xml", "<default>",
                 '<asset><texture name="t" type="2d" width="8" height="8"/></asset><default>')
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        hand = load_hand(path)
    assert hand.digits and capfd.readouterr() == ("", "")

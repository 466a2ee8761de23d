"""Broken and hostile model and spec files give exit code 2 and one clear line, no traceback."""

from __future__ import annotations

import pytest

from handpinch.cli import main
from handpinch.results_io import load_results
from hands_catalog import MODELS, SPECS

# (arguments after "info", text the message must contain)
CASES = {
    "truncated XML": (["truncated.urdf"], "malformed XML"),
    "billion laughs": (["laughs.urdf"], "DOCTYPE/ENTITY"),
    "external entity": (["external_entity.urdf"], "DOCTYPE/ENTITY"),
    "mesh outside the model folder": (["mesh_outside.urdf"], "outside the model folder"),
    "NaN limit": (["nan_limit.urdf"], "joint 'j3' has a non-finite limit"),
    "inverted limit": (["inverted_limit.urdf"], "joint 'j0' has an inverted limit"),
    "mimic of a missing joint": (["mimic_missing.urdf"], "missing joint 'ghost_joint'"),
    "continuous joint without range": (["continuous.urdf"], "joint 'j1' has no finite range"),
    "empty file": (["empty.urdf"], "empty file"),
    "binary file": (["binary.urdf"], "binary"),
    "not a robot": (["not_a_robot.xml"], "neither URDF <robot> nor MJCF <mujoco>"),
    "chain without movable joint": (["one_chain.urdf"], "digit chain"),
    "MJCF unknown include": (["unknown_include.xml"], "include 'hands/not_there.xml' not found"),
    "MJCF include outside": (["include_outside.xml"], "outside the model folder"),
    "missing file": (["no_such_hand.urdf"], "no such file"),
    "unknown extension": (["mini_hand.stl"], "no such file"),
    "spec names a missing joint": (["mini_hand.urdf", "--spec", "missing_joint.yaml"], "no joint 'no_such_joint'"),
    "spec with a python tag": (["mini_hand.urdf", "--spec", "python_tag.yaml"], "not a valid YAML hand spec"),
    "spec with an unknown key": (["mini_hand.urdf", "--spec", "unknown_key.yaml"], "unknown key 'tipp'"),
    "missing spec file": (["mini_hand.urdf", "--spec", "nope.yaml"], "no such hand spec file"),
    "unknown root link": (["mini_hand.urdf", "--root", "wrist"], "no link 'wrist'"),
    "limit not a number": (["bad_number.urdf"], "joint 'j0' lower limit: 'zero' is not a number"),
    "spec names a missing frame": (["mini_hand.urdf", "--spec", "missing_frame.yaml"],
                                   "no frame 'fingernail'"),
}


def _resolve(args: list[str]) -> list[str]:
    out = [str(MODELS / args[0])]
    for i, a in enumerate(args[1:], 1):
        out.append(str(SPECS / a) if args[i - 1] == "--spec" else a)
    return out


@pytest.mark.parametrize("case", sorted(CASES))
def test_bad_input_exits_2_with_one_line(case, capfd):
    args, expected = CASES[case]
    code = main(["info", *_resolve(args)])
    out, err = capfd.readouterr()
    assert code == 2, (case, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith("handpinch: error: ")
    assert expected in lines[0]
    assert "Traceback" not in err and "owned" not in out


def test_message_names_the_file(capfd):
    path = MODELS / "truncated.urdf"
    main(["info", str(path)])
    assert str(path) in capfd.readouterr().err


def test_directory_is_refused(tmp_path, capfd):
    assert main(["info", str(tmp_path)]) == 2
    err = capfd.readouterr().err
    assert "is a folder" in err and str(tmp_path) in err


def test_unknown_extension_is_refused(tmp_path, capfd):
    bad = tmp_path / "hand.stl"
    bad.write_bytes(b"solid x\nendsolid x\n")
    assert main(["info", str(bad)]) == 2
    assert "unknown model type '.stl'" in capfd.readouterr().err


# (spec text, text the message must contain): bad value types in a YAML spec.
SPEC_CASES = {
    "joints a number": ("digits:\n  index: {joints: 5}\n", "digits.index.joints: must be a list of names"),
    "joints a string": ("digits:\n  thumb: {joints: thumb_ip_fe}\n", "digits.thumb.joints: must be a list of names"),
    "joints holding a list": ("digits:\n  index: {joints: [j0, [j1]]}\n", "digits.index.joints[1]: must be a name"),
    "points a number": ("digits:\n  index: {points: 5}\n", "digits.index.points: must be a list of names"),
    "tip a list": ("digits:\n  index: {tip: [l1]}\n", "digits.index.tip: must be a name"),
    "distal a number": ("digits:\n  index: {distal: 3}\n", "digits.index.distal: must be a name"),
    "rotation flat": ("hand_frame:\n  rotation: [1, 2, 3]\n", "hand_frame.rotation[0]: must be a list of 3"),
    "rotation ragged": ("hand_frame:\n  rotation: [[1, 0, 0], [0, 1], [0, 0, 1]]\n",
                        "hand_frame.rotation[1]: must be a list of 3"),
    "rotation text": ("hand_frame:\n  rotation: [[1, 0, 0], [0, 1, 0], [0, 0, x]]\n",
                      "hand_frame.rotation[2]: must be a number"),
    "rotation two rows": ("hand_frame:\n  rotation: [[1, 0, 0], [0, 1, 0]]\n",
                          "hand_frame.rotation: must be a list of 3 rows"),
    "couplings a list": ("couplings: [1]\n", "couplings: must be a mapping"),
    "coupling a number": ("couplings:\n  j1: 5\n", "couplings.j1: must be a mapping"),
    "follows a list": ("couplings:\n  j1: {follows: [j0]}\n", "couplings.j1.follows: must be a name"),
    "name a list": ("name: [1]\n", "name: must be a name"),
    "root a list": ("root: [1]\n", "root: must be a name"),
    "no digits": ("digits: {}\n", "the spec lists no digits"),
}


@pytest.mark.parametrize("case", sorted(SPEC_CASES))
def test_bad_spec_value_exits_2_naming_file_and_key(case, tmp_path, capfd):
    text, expected = SPEC_CASES[case]
    spec = tmp_path / "bad.yaml"
    spec.write_text(text)
    code = main(["info", str(MODELS / "mini_hand.urdf"), "--spec", str(spec)])
    out, err = capfd.readouterr()
    assert code == 2, (case, err)
    lines = err.strip().splitlines()
    assert len(lines) == 1, err
    assert lines[0].startswith(f"handpinch: error: {spec}: ")
    assert expected in lines[0]
    assert "Traceback" not in err


def test_results_file_that_is_text_exits_with_our_message(tmp_path):
    """A text file given as results: our message, never numpy's advice to load it with pickle."""
    from handpinch.errors import HandpinchError

    bad = tmp_path / "r.npz"
    bad.write_text("hello, I am not an archive\n")
    with pytest.raises(HandpinchError) as info:
        load_results(bad)
    message = str(info.value)
    assert message == f"{bad}: not a handpinch results file (.npz written by handpinch evaluate --out)"
    assert "pickle" not in message

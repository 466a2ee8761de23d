"""URDF checks: errors name the joint and link at fault; a valid file reads as Pinocchio reads it."""

from __future__ import annotations

import pinocchio as pin
import pytest

from handpinch.errors import ModelError
from handpinch.loaders import build_model, open_model
from hands_catalog import MODELS

ROBOT = """<robot name="r">
  <link name="base"/><link name="l1"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="{child}"/>
    <axis xyz="0 1 0"/><limit lower="{lower}" upper="1" effort="1" velocity="1"/>{mimic}</joint>
</robot>
"""


def _write(tmp_path, child="l1", lower="0", mimic=""):
    path = tmp_path / "r.urdf"
    path.write_text(ROBOT.format(child=child, lower=lower, mimic=mimic))
    return path


@pytest.mark.parametrize(("name", "joint", "match"), [
    ("nan_limit.urdf", "j3", "joint 'j3' has a non-finite limit"),
    ("inverted_limit.urdf", "j0", "joint 'j0' has an inverted limit"),
    ("mimic_missing.urdf", None, "follows a missing joint 'ghost_joint'"),
])
def test_model_files_with_bad_joints(name, joint, match):
    with pytest.raises(ModelError, match=match) as info:
        open_model(MODELS / name)
    assert info.value.path == str(MODELS / name)
    if joint is not None:
        assert info.value.joint == joint
    else:
        assert info.value.joint is not None


def test_missing_child_link_names_joint_and_link(tmp_path):
    path = _write(tmp_path, child="l9")
    with pytest.raises(ModelError, match="joint 'j1' names a missing child link 'l9'") as info:
        open_model(path)
    assert (info.value.joint, info.value.link) == ("j1", "l9")


def test_limit_that_is_not_a_number(tmp_path):
    path = _write(tmp_path, lower="zero")
    with pytest.raises(ModelError, match="'zero' is not a number") as info:
        open_model(path)
    assert info.value.joint == "j1" and info.value.path == str(path)


def test_mimic_of_a_missing_joint_names_the_mimic(tmp_path):
    path = _write(tmp_path, mimic='<mimic joint="nope"/>')
    with pytest.raises(ModelError, match="mimic joint 'j1' follows a missing joint 'nope'") as info:
        open_model(path)
    assert info.value.joint == "j1"


def test_valid_urdf_builds_as_pinocchio_builds_it():
    """Pinocchio is the authority: the checked, rebuilt model is the one it reads from the file."""
    ours = build_model(open_model(MODELS / "mini_hand.urdf"))
    theirs = pin.buildModelFromUrdf(str(MODELS / "mini_hand.urdf"), mimic=True)
    assert list(ours.names) == list(theirs.names)
    assert [f.name for f in ours.frames] == [f.name for f in theirs.frames]
    for a, b in zip(ours.jointPlacements, theirs.jointPlacements, strict=True):
        assert a.isApprox(b)
    assert (ours.lowerPositionLimit == theirs.lowerPositionLimit).all()

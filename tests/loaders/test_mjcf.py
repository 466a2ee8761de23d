"""MJCF: includes expanded inside the model folder, checks, free joints, equality couplings."""

from __future__ import annotations

import warnings

import mujoco
import pytest

from handpinch.errors import ModelError
from handpinch.loaders import build_model, open_model
from handpinch.loaders.mjcf import MAX_INCLUDE_DEPTH
from hands_catalog import MODELS

HAND = """<mujoco model="m">
  {include}
  <worldbody>
    <body name="palm">
      {free}
      <body name="a" pos="0 0 0.05"><joint name="a0" axis="0 1 0" range="{range}"/>
        <geom type="box" size="0.01 0.01 0.02"/>
        <body name="a1" pos="0 0 0.04"><joint name="a1" axis="0 1 0" range="0 1.5"/>
          <geom type="box" size="0.01 0.01 0.02"/></body></body>
    </body>
  </worldbody>
  {equality}
</mujoco>
"""


def _write(tmp_path, *, include="", free="", range_="0 1.5", equality="", name="m.xml"):
    path = tmp_path / name
    path.write_text(HAND.format(include=include, free=free, range=range_, equality=equality))
    return path


def test_includes_expand_as_mujoco_reads_them(tmp_path):
    """MuJoCo is the authority: the expanded tree has the joints MuJoCo compiles from the file."""
    (tmp_path / "parts").mkdir()
    hand = HAND.format(include='<default><joint damping="0.1"/></default>', free="", range="0 1.5",
                       equality="")
    (tmp_path / "parts" / "hand.xml").write_text(hand)
    path = tmp_path / "scene.xml"
    path.write_text('<mujoco model="scene"><default><geom rgba="1 0 0 1"/></default>'
                    '<include file="parts/hand.xml"/></mujoco>')
    mf = open_model(path)
    assert not list(mf.root.iter("include"))
    assert len(mf.root.findall("default")) == 1  # sections of the included file merged
    ours = build_model(mf)
    theirs = mujoco.MjModel.from_xml_path(str(path))
    names = [mujoco.mj_id2name(theirs, mujoco.mjtObj.mjOBJ_JOINT, k) for k in range(theirs.njnt)]
    assert [ours.names[j] for j in range(1, ours.njoints)] == names == ["a0", "a1"]


@pytest.mark.parametrize(("name", "match"), [
    ("unknown_include.xml", "include 'hands/not_there.xml' not found"),
    ("include_outside.xml", "outside the model folder"),
])
def test_includes_that_are_missing_or_outside(name, match):
    with pytest.raises(ModelError, match=match) as info:
        open_model(MODELS / name)
    assert info.value.path == str(MODELS / name)


def test_include_nesting_is_bounded(tmp_path):
    (tmp_path / "self.xml").write_text('<mujoco><include file="self.xml"/></mujoco>')
    path = _write(tmp_path, include='<include file="self.xml"/>')
    with pytest.raises(ModelError, match=f"deeper than {MAX_INCLUDE_DEPTH}"):
        open_model(path)


def test_included_file_must_be_mujoco(tmp_path):
    (tmp_path / "r.xml").write_text("<robot name='r'/>")
    with pytest.raises(ModelError, match="not <mujoco>") as info:
        open_model(_write(tmp_path, include='<include file="r.xml"/>'))
    assert info.value.path == str((tmp_path / "r.xml").resolve())


def test_bad_joint_range_names_the_joint(tmp_path):
    with pytest.raises(ModelError, match="joint 'a0' has an inverted limit") as info:
        open_model(_write(tmp_path, range_="1 0"))
    assert info.value.joint == "a0"
    with pytest.raises(ModelError, match="'x' is not a number") as info:
        open_model(_write(tmp_path, range_="0 x"))
    assert info.value.joint == "a0"


def test_free_joints_are_dropped(tmp_path):
    for free in ("<freejoint/>", '<joint name="float" type="free"/>'):
        model = build_model(open_model(_write(tmp_path, free=free)))
        assert [model.names[j] for j in range(1, model.njoints)] == ["a0", "a1"]


def test_equality_constraints_become_couplings(tmp_path):
    linear = '<equality><joint joint1="a1" joint2="a0" polycoef="0.1 0.5 0 0 0"/></equality>'
    assert open_model(_write(tmp_path, equality=linear)).couplings == {"a1": ("a0", 0.5, 0.1)}
    lock = '<equality><joint joint1="a1"/></equality>'
    assert open_model(_write(tmp_path, equality=lock)).couplings == {}
    square = '<equality><joint joint1="a1" joint2="a0" polycoef="0 1 0.3 0 0"/></equality>'
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        assert open_model(_write(tmp_path, equality=square)).couplings == {"a1": ("a0", 1.0, 0.0)}
    assert any("nonlinear" in str(w.message) for w in caught)


def test_equality_errors_name_the_joint(tmp_path):
    ghost = '<equality><joint joint1="a1" joint2="ghost"/></equality>'
    with pytest.raises(ModelError, match="missing joint 'ghost'") as info:
        open_model(_write(tmp_path, equality=ghost))
    assert info.value.joint == "ghost"
    bad = '<equality><joint joint1="a1" joint2="a0" polycoef="0 one"/></equality>'
    with pytest.raises(ModelError, match="<joint joint1='a1' joint2='a0'> polycoef='0 one': 'one' is not a number") as info:
        open_model(_write(tmp_path, equality=bad))
    assert info.value.joint == "a1"

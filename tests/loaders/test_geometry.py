"""Link geometry for tip estimates: box corners in the joint frame; bad numbers name the link."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from handpinch.errors import ModelError
from handpinch.loaders import build_model, open_model
from handpinch.loaders.geometry import distal_points, mjcf_body_points
from hands_catalog import MODELS


def test_urdf_box_corners_in_the_joint_frame():
    mf = open_model(MODELS / "mini_hand.urdf")
    model = build_model(mf)
    points = distal_points(model, mf, model.getJointId("j1"))
    assert points.shape == (8, 3)
    np.testing.assert_allclose(points.min(axis=0), [-0.005, -0.005, 0.0])
    np.testing.assert_allclose(points.max(axis=0), [0.005, 0.005, 0.03])
    assert distal_points(model, None, model.getJointId("j1")) is None


def test_bad_geometry_number_names_the_link(tmp_path):
    text = (MODELS / "mini_hand.urdf").read_text().replace('size="0.01 0.01 0.03"', 'size="0.01 wide 0.03"', 1)
    path = tmp_path / "m.urdf"
    path.write_text(text)
    # Every number of the file is checked when it is opened, before any geometry is read.
    with pytest.raises(ModelError, match="<box> of <link name='l1'> size='0.01 wide 0.03': 'wide' is not a number") as info:
        open_model(path)
    assert info.value.path == str(path)


def test_mjcf_primitives_with_defaults_and_rotation(tmp_path):
    path = tmp_path / "m.xml"
    path.write_text("""<mujoco><default><default class="fat"><geom size="0.02 0.03"/></default></default>
      <worldbody><body name="b" childclass="fat"><joint name="j" axis="0 1 0" range="0 1"/>
        <geom type="capsule" pos="0 0 0.1" quat="0.7071068 0.7071068 0 0"/>
      </body></worldbody></mujoco>""")
    points = mjcf_body_points(open_model(path), "b")
    # Capsule of radius 0.02, half length 0.03 (+ radius) along z, turned 90 deg about x.
    rot = pin.Quaternion(0.7071068, 0.7071068, 0, 0).normalized().matrix()
    expected = np.abs(rot @ np.array([0.02, 0.02, 0.05]))
    np.testing.assert_allclose(points.max(axis=0), expected + [0, 0, 0.1], atol=1e-6)

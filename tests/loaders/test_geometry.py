"""Link geometry for tip estimates: box corners and mesh vertices in the joint frame, URDF read by
yourdfpy, MJCF placed by MuJoCo; bad numbers name the link; meshes stay in the allowed folders."""

from __future__ import annotations

import re

import numpy as np
import pinocchio as pin
import pytest

from handpinch.autodetect import detect
from handpinch.errors import ModelError
from handpinch.loaders import ModelFile, build_model, open_model
from handpinch.loaders.compiled_geometry import compiled_mesh_geoms
from handpinch.loaders.geometry import (
    _MAX_VERTICES,
    LinkGeometry,
    _mjcf_mesh_points,
    distal_points,
    mesh_vertices,
    mjcf_body_points,
    urdf_link_points,
)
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


# --------------------------------------------------------------------------- URDF through yourdfpy

# tests/models/meshes/rod.stl (ASCII STL) and tests/models/mjcf/parts/rod.obj: one rod, x in
# [0, length], y and z in [-half, half].
ROD = (0.03, 0.002)


def _rod_corners(x_range) -> np.ndarray:
    """Corners of the rod box with its x extent replaced by ``x_range``."""
    half = ROD[1]
    return np.array([[x, y, z] for x in x_range for y in (-half, half) for z in (-half, half)])


def _old_urdf_primitives(mf, link_name: str) -> np.ndarray | None:
    """The reading the yourdfpy path replaces, kept as the reference for primitives:
    box, cylinder and sphere corners from the XML, rpy origins by Pinocchio."""
    from handpinch.loaders.xmlsafe import numbers

    def vec(text, n):
        return np.array(numbers(text, n, str(mf.path), "x"), dtype=float)

    def box(half):
        return np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float) * half

    link = next((lk for lk in mf.root.iter("link") if lk.get("name") == link_name), None)
    for tag in ("collision", "visual"):
        pts = []
        for el in link.findall(tag) if link is not None else ():
            shape = el.find("geometry")[0]
            if shape.tag == "box":
                local = box(vec(shape.get("size"), 3) / 2)
            elif shape.tag == "cylinder":
                r, h = float(shape.get("radius")), float(shape.get("length"))
                local = box(np.array([r, r, h / 2]))
            elif shape.tag == "sphere":
                local = box(np.full(3, float(shape.get("radius"))))
            else:
                continue
            origin = el.find("origin")
            xyz = vec(origin.get("xyz") if origin is not None else None, 3)
            rpy = vec(origin.get("rpy") if origin is not None else None, 3)
            pts.append(local @ pin.rpy.rpyToMatrix(*rpy).T + xyz)
        if pts:
            return np.concatenate(pts)
    return None


@pytest.mark.parametrize("source", ["mini_hand", "case1", "case2", "case3", "case4"])
def test_yourdfpy_reading_equals_the_old_primitive_reading(source):
    from handpinch import paper

    path = MODELS / "mini_hand.urdf" if source == "mini_hand" else paper.case_urdf(source)
    mf = open_model(path)
    compared = 0
    for link in mf.root.iter("link"):
        old = _old_urdf_primitives(mf, link.get("name"))
        new = urdf_link_points(mf, link.get("name"))
        assert (old is None) == (new is None), link.get("name")
        if old is not None:
            np.testing.assert_allclose(new, old, atol=1e-12)
            compared += 1
    assert compared >= 3


def test_urdf_mesh_only_distal_link_tip_is_the_mesh_farthest_point():
    """l1 is only the rod mesh, scaled 1.5 along x and turned onto z at 2 mm: its tip is the
    mesh end, 2 + 45 mm beyond joint j1 along the phalanx direction (+z)."""
    mf = open_model(MODELS / "mesh_tip.urdf")
    model = build_model(mf)
    points = distal_points(model, mf, model.getJointId("j1"))
    rot = pin.rpy.rpyToMatrix(0, -np.pi / 2, 0)
    expected = _rod_corners((0.0, 1.5 * ROD[0])) @ rot.T + [0, 0, 0.002]
    np.testing.assert_allclose(points.min(axis=0), expected.min(axis=0), atol=1e-12)
    np.testing.assert_allclose(points.max(axis=0), expected.max(axis=0), atol=1e-12)
    found = detect(model, mf)
    chain = next(c for c in found.digits.values() if c.joints[-1] == model.getJointId("j1"))
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    tip_local = data.oMi[model.getJointId("j1")].actInv(chain.tip)
    np.testing.assert_allclose(tip_local, [0, 0, 0.002 + 1.5 * ROD[0]], atol=1e-12)
    guess = detect(model, None).digits
    assert not np.allclose(guess[_digit_of(found, chain)].tip, chain.tip)  # the mesh changed the tip


def _digit_of(found, chain) -> str:
    return next(name for name, c in found.digits.items() if c is chain)


def test_missing_mesh_warns_and_the_tip_falls_back_to_the_joint_offset(tmp_path):
    text = (MODELS / "mesh_tip.urdf").read_text().replace("meshes/rod.stl", "none/rod.stl")
    path = tmp_path / "m.urdf"
    path.write_text(text)
    mf = open_model(path)
    model = build_model(mf)
    with pytest.warns(UserWarning, match=r"mesh 'none/rod.stl' not found") as record:
        assert distal_points(model, mf, model.getJointId("j1")) is None
    assert all("\n" not in str(w.message) for w in record)
    with pytest.warns(UserWarning, match="not found"):
        found = detect(model, mf)
    guess = detect(model, None)
    name, chain = next((n, c) for n, c in found.digits.items() if c.joints[-1] == model.getJointId("j1"))
    np.testing.assert_allclose(chain.tip, guess.digits[name].tip, atol=1e-12)


def test_unreadable_mesh_warns_and_is_ignored(tmp_path):
    (tmp_path / "bad.stl").write_text("solid nothing here\n garbage\n")
    text = (MODELS / "mesh_tip.urdf").read_text().replace("meshes/rod.stl", "bad.stl")
    path = tmp_path / "m.urdf"
    path.write_text(text)
    mf = open_model(path)
    with pytest.warns(UserWarning, match=r"mesh 'bad.stl' unreadable"):
        assert urdf_link_points(mf, "l1") is None


def test_mesh_outside_the_allowed_folders_is_refused_by_the_reader(tmp_path):
    """Even on a tree changed after the file's checks, the reader resolves meshes only through
    the allowed folders."""
    mf = open_model(MODELS / "mesh_tip.urdf")
    next(mf.root.iter("mesh")).set("filename", "../../../../../../etc/passwd")
    with pytest.raises(ModelError, match="outside the model folder"):
        urdf_link_points(mf, "l1")
    with pytest.raises(ModelError, match="outside the model folder"):
        open_model(MODELS / "mesh_outside.urdf")


def test_large_meshes_are_strided_to_a_bounded_sample(tmp_path):
    trimesh = pytest.importorskip("trimesh")
    sphere = trimesh.creation.icosphere(subdivisions=6, radius=0.01)
    (tmp_path / "ball.stl").write_bytes(sphere.export(file_type="stl"))
    mf = ModelFile(tmp_path / "x.urdf", "urdf", None, tmp_path.resolve())
    vertices = mesh_vertices(mf, "ball.stl")
    assert len(sphere.faces) * 3 > 2 * _MAX_VERTICES and len(vertices) <= _MAX_VERTICES + 1
    assert np.all(vertices.max(axis=0) > 0.01 - 1e-4)  # the extremes survive


# --------------------------------------------------------------------------- MJCF meshes

MESH_TIP = MODELS / "mjcf" / "mesh_tip.xml"


def test_mjcf_mesh_geom_on_an_euler_turned_distal_body():
    """rod on a_dist at pos (0, 0, 2 mm), euler 0 -90 0 (degrees): Ry(-90) takes x onto z, so
    the corners are x, y in +-2 mm and z in [2, 32] mm. rod_long on b_dist: refpos 10 mm and
    scale 2 along x make its x extent [-20, 40] mm, then z by the same turn."""
    pytest.importorskip("mujoco")
    mf = open_model(MESH_TIP)
    geometry = LinkGeometry(mf)
    h = ROD[1]
    a = np.array([[x, y, z] for x in (-h, h) for y in (-h, h) for z in (0.002, 0.002 + ROD[0])])
    b = np.array([[x, y, z] for x in (-h, h) for y in (-h, h) for z in (-0.02, 0.04)])
    for body, expected in (("a_dist", a), ("b_dist", b)):
        points = geometry.points(body)
        np.testing.assert_allclose(points.min(axis=0), expected.min(axis=0), atol=1e-9)
        np.testing.assert_allclose(points.max(axis=0), expected.max(axis=0), atol=1e-9)
        # every mesh vertex is a box corner: 8 distinct points
        assert len(np.unique(points.round(9), axis=0)) == 8
    model = build_model(mf)
    found = detect(model, mf)
    data = model.createData()
    pin.framesForwardKinematics(model, data, pin.neutral(model))
    for joint, reach in (("a2", 0.002 + ROD[0]), ("b2", 0.04)):
        jid = model.getJointId(joint)
        chain = next(c for c in found.digits.values() if c.joints[-1] == jid)
        np.testing.assert_allclose(data.oMi[jid].actInv(chain.tip), [0, 0, reach], atol=1e-9)


def test_mjcf_mesh_points_agree_with_mujoco_reading_the_real_mesh():
    """MuJoCo compiling the fixture with its real mesh file (trusted test data) is the
    authority: every mesh geom's vertices, placed by MuJoCo, span the same box as ours
    (scale, refpos, refquat and a three-angle euler included)."""
    mujoco = pytest.importorskip("mujoco")
    from handpinch.loaders import mujoco as compiled

    mf = open_model(MESH_TIP)
    real = mujoco.MjModel.from_xml_path(str(MESH_TIP))
    ours = compiled_mesh_geoms(compiled.compile_model(mf))
    theirs = [g for g in range(real.ngeom) if int(real.geom_type[g]) == int(mujoco.mjtGeom.mjGEOM_MESH)]
    assert len(ours) == len(theirs) == 3
    for mesh_geom, g in zip(ours, theirs, strict=True):
        k = int(real.geom_dataid[g])
        vertices = real.mesh_vert[real.mesh_vertadr[k]:real.mesh_vertadr[k] + real.mesh_vertnum[k]]
        rot = pin.Quaternion(*(float(v) for v in real.geom_quat[g])).normalized().matrix()
        placed = vertices @ rot.T + real.geom_pos[g]
        points = _mjcf_mesh_points(mf, mesh_geom)
        np.testing.assert_allclose(points.min(axis=0), placed.min(axis=0), atol=1e-9)
        np.testing.assert_allclose(points.max(axis=0), placed.max(axis=0), atol=1e-9)
    assert LinkGeometry(mf).points("palm") is not None


def test_mjcf_inline_mesh_uses_the_compiled_vertices(tmp_path):
    pytest.importorskip("mujoco")
    path = tmp_path / "m.xml"
    path.write_text('<mujoco><asset><mesh name="t" vertex="0 0 0  0.05 0 0  0 0.01 0  0 0 0.01"/></asset>'
                    '<worldbody><body name="b"><joint name="j" axis="0 1 0" range="0 1"/>'
                    '<geom type="mesh" mesh="t" pos="0 0 0.1" zaxis="1 0 0"/></body></worldbody></mujoco>')
    points = LinkGeometry(open_model(path)).points("b")
    # zaxis 1 0 0 turns z onto x and x onto -z: the 5 cm edge ends at z = 0.1 - 0.05
    np.testing.assert_allclose(points.min(axis=0)[2], 0.05, atol=1e-9)
    np.testing.assert_allclose(points.max(axis=0)[0], 0.01, atol=1e-9)


def test_mjcf_missing_mesh_warns_and_leaves_the_primitives(tmp_path):
    pytest.importorskip("mujoco")
    (tmp_path / "parts").mkdir()
    text = MESH_TIP.read_text().replace('<mesh file="rod.obj"/>', '<mesh name="rod" file="gone.obj"/>')
    (tmp_path / "m.xml").write_text(text)
    (tmp_path / "parts" / "rod.obj").write_bytes((MODELS / "mjcf" / "parts" / "rod.obj").read_bytes())
    geometry = LinkGeometry(open_model(tmp_path / "m.xml"))
    with pytest.warns(UserWarning, match=r"mesh 'gone.obj' not found"):
        assert geometry.points("a_dist") is None
    assert geometry.points("b_dist") is not None


def test_mjcf_mesh_outside_the_allowed_folders_is_refused_by_the_reader():
    pytest.importorskip("mujoco")
    mf = open_model(MESH_TIP)
    next(m for m in mf.root.iter("mesh") if m.get("name") == "rod_long").set("file", "../../../../../etc/passwd")
    with pytest.raises(ModelError, match="outside the model folder"):
        LinkGeometry(mf).points("b_dist")


def test_without_mujoco_mjcf_falls_back_to_the_xml_primitives(monkeypatch):
    from handpinch.loaders import mujoco as compiled

    monkeypatch.setattr(compiled, "mujoco", None)
    geometry = LinkGeometry(open_model(MESH_TIP))
    assert geometry.points("a_dist") is None  # mesh only: unread without MuJoCo
    np.testing.assert_allclose(geometry.points("a_prox").max(axis=0), [0.005, 0.005, 0.035])


@pytest.mark.parametrize(("old", "new", "message"), [
    # Numbers are checked when the file is opened (loaders/validate.py) ...
    ('size="0.01 0.01 0.03"', 'size="0.01 0.01"', "<box> of <link name='l1'> size='0.01 0.01' has 2 numbers, expected 3"),
    ('<origin xyz="0 0 0.015"/>', '<origin xyz="0 0 0.015" rpy="1 x 2"/>',
     "<origin> of <link name='l1'> rpy='1 x 2': 'x' is not a number"),
    ('<origin xyz="0 0 0.015"/>', '<origin xyz="0 0"/>', "<origin> of <link name='l1'> xyz='0 0' has 2 numbers, expected 3"),
    # ... and a shape without its size when its geometry is read.
    ('<box size="0.01 0.01 0.03"/>', "<box/>", "link 'l1' <box> has no 'size'"),
])
def test_malformed_shapes_name_the_link(tmp_path, old, new, message):
    path = tmp_path / "m.urdf"
    path.write_text((MODELS / "mini_hand.urdf").read_text().replace(old, new, 1))
    with pytest.raises(ModelError, match=re.escape(message)) as info:
        urdf_link_points(open_model(path), "l1")
    assert info.value.path == str(path) and "\n" not in str(info.value)

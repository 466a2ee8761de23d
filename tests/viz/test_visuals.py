"""The hand's visual geometry, read link by link from the checked model file.

MuJoCo is the authority on where an MJCF geom is (it compiles the file with its real meshes);
Pinocchio's frames are the authority on where a URDF link is.
"""

from __future__ import annotations

import shutil
import warnings
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from viz_coarse import CHROMIUM

from handpinch.load import load_hand
from handpinch.viz import HandViewer
from handpinch.viz.recorder import decode_commands
from handpinch.viz.visuals import visual_model
from hands_catalog import HANDS, SHARED, SHARED_MJCF, needs_shared

MODELS = Path(__file__).resolve().parents[1] / "models"
ABILITY = HANDS / "ability_hand_psyonic" / "mjcf" / "scene.xml"
LEAP_LEFT = HANDS / "leap_hand_dexurdf" / "leap_hand_left.urdf"
VISUALS = "/handpinch/hand/visuals/"


def _model(hand, **kw):
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        geometry = visual_model(hand, kw)
    return geometry, [str(w.message) for w in caught]


def _drawn_transforms(viewer: HandViewer) -> dict[str, np.ndarray]:
    """The last transform the page gives each visual of the hand (4x4, model world)."""
    out = {}
    for c in decode_commands(viewer.static_html()):
        if c["type"] == "set_transform" and c["path"].startswith(VISUALS):
            out[c["path"][len(VISUALS):]] = np.asarray(c["matrix"], dtype=float).reshape(4, 4).T
    return out


def _mesh_tip_copy(tmp_path: Path, extra: str, old: str = '<link name="l3">') -> Path:
    """mesh_tip.urdf with its mesh folder, and ``extra`` visuals added to link l3."""
    shutil.copytree(MODELS / "meshes", tmp_path / "meshes")
    text = (MODELS / "mesh_tip.urdf").read_text(encoding="utf-8").replace(old, old + extra)
    path = tmp_path / "hand.urdf"
    path.write_text(text, encoding="utf-8")
    return path


def test_a_missing_mesh_leaves_out_that_visual_alone_with_one_warning(tmp_path):
    extra = ('<visual><geometry><mesh filename="meshes/gone.stl"/></geometry></visual>'
             '<visual><geometry><mesh filename="meshes/gone_too.stl"/></geometry></visual>'
             '<visual><origin xyz="0 0 0.015"/><geometry><box size="0.01 0.01 0.03"/></geometry>'
             '<material name="red"><color rgba="1 0 0 1"/></material></visual>')
    hand = load_hand(_mesh_tip_copy(tmp_path, extra))
    geometry, messages = _model(hand)
    assert [g.name for g in geometry.geometryObjects] == ["l1_0", "l3_2"]
    assert len(messages) == 1
    assert "2 visuals not drawn" in messages[0] and "meshes/gone.stl" in messages[0]
    assert "package-dir" not in messages[0]
    box = geometry.geometryObjects[1]
    np.testing.assert_allclose(box.meshColor, [1, 0, 0, 1])
    # Attached where Pinocchio's frame of l3 is, at the visual's origin.
    frame = hand.model.frames[hand.model.getFrameId("l3", pin.BODY)]
    assert box.parentJoint == frame.parentJoint
    np.testing.assert_allclose(box.placement.translation, frame.placement.act(np.array([0, 0, 0.015])))
    # The rod mesh is drawn with its scale: 30 mm along x, scaled 1.5.
    rod = geometry.geometryObjects[0].geometry
    assert np.ptp(rod.vertices()[:, 0]) == pytest.approx(0.045)


def test_package_meshes_are_found_through_the_package_index(tmp_path):
    # The package sits in ws/src/rod_description: Pinocchio's resolver looks in ws/rod_description only.
    package = tmp_path / "ws" / "src" / "rod_description"
    (package / "meshes").mkdir(parents=True)
    shutil.copy(MODELS / "meshes" / "rod.stl", package / "meshes" / "rod.stl")
    (package / "package.xml").write_text("<package><name>rod_description</name></package>", encoding="utf-8")
    robot = tmp_path / "robot"
    robot.mkdir()
    text = (MODELS / "mesh_tip.urdf").read_text(encoding="utf-8")
    (robot / "hand.urdf").write_text(text.replace("meshes/rod.stl", "package://rod_description/meshes/rod.stl"),
                                     encoding="utf-8")
    hand = load_hand(robot / "hand.urdf", package_dirs=(str(tmp_path / "ws"),))
    geometry, messages = _model(hand)
    assert messages == [] and [g.name for g in geometry.geometryObjects] == ["l1_0"]


def _check_against_mujoco(path: Path, shared: bool = False) -> None:
    """Every drawn geom of an MJCF hand at q0 and a random q is where MuJoCo puts it."""
    import mujoco

    from handpinch.viz.visuals_mjcf import drawn_geoms

    hand = load_hand(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)
        viewer = HandViewer(hand)
    m = mujoco.MjModel.from_xml_path(str(path))  # real meshes, read by MuJoCo itself
    d = mujoco.MjData(m)
    # The fixtures keep no separate visual geoms: every geom of a body is drawn.
    drawn = drawn_geoms(m) if shared else [g for g in range(m.ngeom) if m.geom_bodyid[g] > 0
                                           and m.geom_type[g] != mujoco.mjtGeom.mjGEOM_PLANE]
    objects = viewer._hand_viz.visual_model.geometryObjects
    assert len(objects) == len(drawn) > 0
    rng = np.random.default_rng(3)
    lo, hi = hand.model.lowerPositionLimit, hand.model.upperPositionLimit
    for q in (hand.q0, np.where(np.isfinite(hi - lo), lo + rng.random(hand.model.nq) * (hi - lo), hand.q0)):
        viewer.pose(q)
        placed = _drawn_transforms(viewer)
        for j in range(1, hand.model.njoints):  # the same configuration in MuJoCo's terms
            d.qpos[m.jnt_qposadr[m.joint(hand.model.names[j]).id]] = q[hand.model.joints[j].idx_q]
        mujoco.mj_kinematics(m, d)
        for obj, g in zip(objects, drawn, strict=True):
            T = placed[obj.name]
            if m.geom_type[g] != mujoco.mjtGeom.mjGEOM_MESH:
                np.testing.assert_allclose(T[:3, 3], d.geom_xpos[g], atol=1e-9)
                np.testing.assert_allclose(T[:3, :3], d.geom_xmat[g].reshape(3, 3), atol=1e-9)
                continue
            k = m.geom_dataid[g]
            ours = obj.geometry.vertices() @ T[:3, :3].T + T[:3, 3]
            verts = m.mesh_vert[m.mesh_vertadr[k]:m.mesh_vertadr[k] + m.mesh_vertnum[k]]
            theirs = verts @ d.geom_xmat[g].reshape(3, 3).T + d.geom_xpos[g]
            np.testing.assert_allclose(ours.min(axis=0), theirs.min(axis=0), atol=1e-6)
            np.testing.assert_allclose(ours.max(axis=0), theirs.max(axis=0), atol=1e-6)


@pytest.mark.parametrize("name", ["mjcf/mesh_tip.xml", "mini_hand.xml"])
def test_mjcf_geoms_are_drawn_where_mujoco_puts_them(name):
    _check_against_mujoco(MODELS / name)


@needs_shared
@pytest.mark.parametrize("name", SHARED_MJCF)
def test_shared_mjcf_hands_are_drawn_where_mujoco_puts_them(name):
    _check_against_mujoco(HANDS / SHARED[name][0], shared=True)


@needs_shared
def test_shared_ability_mjcf_draws_its_visual_meshes_only():
    hand = load_hand(ABILITY)
    geometry, messages = _model(hand)
    assert messages == []
    names = [g.name for g in geometry.geometryObjects]
    assert len(names) >= 6 and not any(n.startswith("world") for n in names)  # no floor
    # The file keeps collision hulls too; only its contype=0 conaffinity=0 meshes are drawn.
    import mujoco

    m = mujoco.MjModel.from_xml_path(str(ABILITY))
    visual = [g for g in range(m.ngeom) if m.geom_bodyid[g] > 0 and m.geom_contype[g] == 0
              and m.geom_conaffinity[g] == 0]
    assert len(names) == len(visual)


@needs_shared
def test_shared_leap_left_draws_all_but_its_missing_palm():
    hand = load_hand(LEAP_LEFT)
    geometry, messages = _model(hand)
    import xml.etree.ElementTree as ET

    n_visuals = sum(len(link.findall("visual")) for link in ET.parse(LEAP_LEFT).getroot().iter("link"))
    assert len(messages) == 1 and "palm_lower_left.obj" in messages[0]
    assert geometry.ngeoms == n_visuals - 1


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install chromium)")
@needs_shared
@pytest.mark.parametrize("path", [ABILITY, LEAP_LEFT], ids=["ability", "leap_left"])
def test_the_hand_renders_in_headless_chromium(path, tmp_path):
    from test_browser import _chromium

    hand = load_hand(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", UserWarning)  # LEAP's missing palm
        shots = []
        for show in (True, False):
            page = HandViewer(hand, show_hand=show).save_html(tmp_path / f"{show}.html").resolve()
            shots.append(_chromium(page.as_uri(), tmp_path / f"{show}.png", tmp_path / f"{show}.json"))
    scene = (slice(100, 600), slice(0, 800))  # below the legend
    changed = np.abs(shots[0][scene] - shots[1][scene]).max(axis=-1) > 0.1
    assert changed.sum() > 5000  # the hand covers a good part of the view


def _signed_volume(mesh) -> float:
    v = mesh.vertices()
    faces = [[mesh.tri_indices(k)[i] for i in range(3)] for k in range(mesh.num_tris)]
    tris = v[np.array(faces)]
    return float(np.einsum("ij,ij->i", tris[:, 0], np.cross(tris[:, 1], tris[:, 2])).sum() / 6)


@pytest.mark.parametrize("scale", ["1.5 1 1", "-1.5 1 1"])
def test_a_mirroring_scale_keeps_the_mesh_outside_out(tmp_path, scale):
    path = _mesh_tip_copy(tmp_path, "", old='scale="1.5 1 1"')
    path.write_text(path.read_text(encoding="utf-8").replace('scale="1.5 1 1"', f'scale="{scale}"'),
                    encoding="utf-8")
    geometry, _ = _model(load_hand(path))
    rod = geometry.geometryObjects[0].geometry
    assert np.sign(rod.vertices()[:, 0].sum()) == np.sign(float(scale.split()[0]))
    assert _signed_volume(rod) > 0  # triangles wound counter-clockwise seen from outside

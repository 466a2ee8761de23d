"""MJCF read as MuJoCo reads it: every body and site where ``mujoco.mj_kinematics`` puts it.

MuJoCo is the authority: each model is compiled by MuJoCo straight from its file (meshes and
all) and posed at 200 seeded random in-range configurations; joints that a joint equality drives
follow it as MuJoCo's ``y - y0 = a0 + a1 (x - x0)`` says. The handpinch model is given the same
independent joint values, so a wrong body placement, joint reference, axis, range or coupling
shows as a position error.
"""

from __future__ import annotations

import shutil
import tempfile
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from handpinch.errors import ModelError
from handpinch.load import load_hand
from handpinch.loaders import apply_couplings, build_model, lock_outside, open_model
from hands_catalog import HANDS, MODELS, SHARED, SHARED_MJCF, shared

mujoco = pytest.importorskip("mujoco")
from handpinch.loaders import compiled_geometry as cg  # noqa: E402
from handpinch.loaders import mujoco as compiled  # noqa: E402

FIXTURES = MODELS / "mjcf"
FIXTURE_FILES = sorted(p.name for p in FIXTURES.glob("*.xml"))
TOL = 1e-9
N_CONFIGS = 200
_ONE_DOF = {int(mujoco.mjtJoint.mjJNT_HINGE), int(mujoco.mjtJoint.mjJNT_SLIDE)}


def _loaded(path: Path) -> pin.Model:
    """The model as handpinch's loader builds it (couplings applied, ball joints locked)."""
    mf = open_model(path)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # ball joints held at their reference warn
        model = build_model(mf)
    model = apply_couplings(model, mf.couplings, str(path))
    return lock_outside(model, None, str(path))


def _followers(m) -> dict[int, tuple[int, np.ndarray]]:
    """joint1 -> (joint2, polycoef) of each active two-joint equality of a compiled model."""
    out = {}
    for e in range(m.neq):
        if int(m.eq_type[e]) == int(mujoco.mjtEq.mjEQ_JOINT) and m.eq_active0[e] and m.eq_obj2id[e] >= 0:
            out[int(m.eq_obj1id[e])] = (int(m.eq_obj2id[e]), m.eq_data[e][:5].copy())
    return out


def _configurations(m, n: int, seed: int = 0):
    """MuJoCo qpos vectors: hinges and slides uniform in range, followers by the equalities,
    free and ball joints at qpos0 (handpinch holds them there)."""
    rng = np.random.default_rng(seed)
    follow = _followers(m)
    movable = [j for j in range(m.njnt) if int(m.jnt_type[j]) in _ONE_DOF]
    for _ in range(n):
        qpos = m.qpos0.copy()
        for j in movable:
            if j in follow:
                continue
            lo, hi = m.jnt_range[j] if m.jnt_limited[j] else (-np.pi, np.pi)
            qpos[m.jnt_qposadr[j]] = rng.uniform(lo, hi)
        assert movable and not np.allclose(qpos, m.qpos0)
        for j1, (j2, coef) in follow.items():
            a1, a2 = m.jnt_qposadr[j1], m.jnt_qposadr[j2]
            dx = qpos[a2] - m.qpos0[a2]
            qpos[a1] = m.qpos0[a1] + sum(c * dx**k for k, c in enumerate(coef))
        yield qpos


def _pin_configuration(model: pin.Model, m, qpos: np.ndarray) -> np.ndarray:
    """Pinocchio configuration with each independent joint at MuJoCo's value of that joint."""
    q = pin.neutral(model)
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        if joint.nq == 0:
            continue  # a mimic joint: Pinocchio derives it from the joint it follows
        assert joint.nq == 1, model.names[jid]
        mj = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, model.names[jid])
        assert mj >= 0, model.names[jid]
        q[joint.idx_q] = qpos[m.jnt_qposadr[mj]]
    return q


def _max_error(model: pin.Model, m, n: int = N_CONFIGS, relative: bool = False,
               with_sites: bool = True) -> float:
    """Largest distance between a MuJoCo body or site and the frame of that name, over ``n``
    configurations; ``relative`` compares positions in the first body's frame."""
    d, data = mujoco.MjData(m), model.createData()
    bodies = [(b, mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_BODY, b)) for b in range(1, m.nbody)]
    sites = [(s, mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_SITE, s)) for s in range(m.nsite)]
    for _, name in bodies:
        assert model.existFrame(name, pin.BODY), f"no body frame '{name}'"
    sites = [(s, name) for s, name in sites if name and with_sites]
    for _, name in sites:
        assert model.existFrame(name, pin.OP_FRAME), f"no site frame '{name}'"
    body_ids = [(b, model.getFrameId(name, pin.BODY)) for b, name in bodies]
    site_ids = [(s, model.getFrameId(name, pin.OP_FRAME)) for s, name in sites]
    root = body_ids[0][1]
    worst = 0.0
    for qpos in _configurations(m, n):
        d.qpos[:] = qpos
        mujoco.mj_kinematics(m, d)
        pin.framesForwardKinematics(model, data, _pin_configuration(model, m, qpos))
        ours = [data.oMf[f].translation for _, f in body_ids + site_ids]
        theirs = [d.xpos[b] for b, _ in body_ids] + [d.site_xpos[s] for s, _ in site_ids]
        if relative:
            r0, p0 = d.xmat[1].reshape(3, 3), d.xpos[1]
            ours = [data.oMf[root].actInv(p) for p in ours]
            theirs = [r0.T @ (p - p0) for p in theirs]
        worst = max(worst, max(float(np.max(np.abs(a - b))) for a, b in zip(ours, theirs, strict=True)))
    return worst


@pytest.mark.parametrize("name", FIXTURE_FILES)
def test_fixture_bodies_and_sites_are_where_mujoco_puts_them(name):
    path = FIXTURES / name
    assert _max_error(_loaded(path), mujoco.MjModel.from_xml_path(str(path))) < TOL


@pytest.mark.parametrize("name", SHARED_MJCF)
def test_shared_hand_bodies_and_sites_are_where_mujoco_puts_them(name):
    rel = SHARED[name][0]
    path = shared(rel)
    hand = load_hand(path, package_dirs=(str(path.parent), str(HANDS / rel.split("/")[0])))
    assert _max_error(hand.model, mujoco.MjModel.from_xml_path(str(path))) < TOL


@pytest.mark.parametrize("name", SHARED_MJCF)
def test_shared_hand_keeps_the_names_pinocchio_gave(name):
    """Joint names and every frame of Pinocchio's own reader survive (detection relies on them)."""
    mf = open_model(shared(SHARED[name][0]))
    ours = build_model(mf)
    theirs = _pinocchio_reader(mf)
    assert list(ours.names) == list(theirs.names)
    assert {(f.name, f.type) for f in theirs.frames} <= {(f.name, f.type) for f in ours.frames}


@pytest.mark.parametrize("name", ["ref_range.xml", "defaults.xml", "quat.xml", "equality.xml"])
def test_ranges_are_mujoco_ranges_in_qpos_units(name):
    path = FIXTURES / name
    model, m = build_model(open_model(path)), mujoco.MjModel.from_xml_path(str(path))
    checked = 0
    for j in range(m.njnt):
        jname = mujoco.mj_id2name(m, mujoco.mjtObj.mjOBJ_JOINT, j)
        if m.jnt_limited[j] and int(m.jnt_type[j]) in _ONE_DOF:
            i = model.joints[model.getJointId(jname)].idx_q
            np.testing.assert_allclose([model.lowerPositionLimit[i], model.upperPositionLimit[i]],
                                       m.jnt_range[j], rtol=0, atol=1e-15)
            checked += 1
    assert checked >= 2
    np.testing.assert_allclose(model.referenceConfigurations["qpos0"], m.qpos0, atol=0)


def test_equalities_become_couplings_and_inactive_ones_do_not():
    mf = open_model(FIXTURES / "equality.xml")
    build_model(mf)
    assert set(mf.couplings) == {"dip", "th_rot"}
    model = apply_couplings(build_model(mf), mf.couplings, "equality.xml")
    mimics = {model.names[j] for j in model.mimicking_joints}
    assert mimics == {"dip", "th_flex"}  # th_rot is proximal: the relation is inverted


def _pinocchio_reader(mf) -> pin.Model:
    """The model Pinocchio's own MJCF reader makes of a checked file (the old way)."""
    with tempfile.TemporaryDirectory() as tmp:
        target = Path(tmp) / "model.xml"
        target.write_text(ET.tostring(mf.root, encoding="unicode"), encoding="utf-8")
        return pin.buildModelFromMJCF(str(target))


def test_pinocchio_reader_misplaces_eulerseq_XYZ_and_the_test_sees_it():
    """The comparison fails on the old reader for XYZ and passes it for the same file in xyz."""
    upper, lower = FIXTURES / "euler_xyz_upper.xml", FIXTURES / "euler_xyz.xml"
    for path, bad in ((upper, True), (lower, False)):
        old = _pinocchio_reader(open_model(path))
        m = mujoco.MjModel.from_xml_path(str(path))
        # Bodies only, in the root body's frame: the old reader also drops the root's pose and
        # misplaces sites on jointless bodies, which would hide what this test is about.
        error = _max_error(old, m, n=20, relative=True, with_sites=False)
        assert (error > 1e-3) if bad else (error < TOL), (path.name, error)


@pytest.mark.parametrize("name", [*FIXTURE_FILES, *SHARED_MJCF])
def test_without_mujoco_only_what_pinocchio_reads_right_is_accepted(name, monkeypatch):
    path = FIXTURES / name if name.endswith(".xml") else shared(SHARED[name][0])
    monkeypatch.setattr(compiled, "mujoco", None)
    mf = open_model(path)
    try:
        model = build_model(mf)
    except ModelError as exc:
        assert "needs MuJoCo to be read right: pip install handpinch[mjcf]" in str(exc)
        assert str(path) in str(exc) and "\n" not in str(exc)
        return
    monkeypatch.undo()
    model = apply_couplings(model, mf.couplings, name)
    m = mujoco.MjModel.from_xml_path(str(path))
    # In the root body's frame: Pinocchio's reader drops the root's pose (a rigid motion).
    assert _max_error(lock_outside(model, None, name), m, n=20, relative=True) < TOL


def test_without_mujoco_eulerseq_XYZ_is_refused(monkeypatch):
    monkeypatch.setattr(compiled, "mujoco", None)
    with pytest.raises(ModelError, match=r"eulerseq=\"XYZ\".*pip install handpinch\[mjcf\]"):
        build_model(open_model(FIXTURES / "euler_xyz_upper.xml"))


def test_meshes_are_not_read(tmp_path):
    """MuJoCo gets no file name; a missing mesh file changes nothing in the kinematics."""
    mf = open_model(FIXTURES / "mesh_ball.xml")
    assert not [el for el in compiled.fileless_copy(mf).iter() if "file" in el.attrib]
    shutil.copy(FIXTURES / "mesh_ball.xml", tmp_path / "mesh_ball.xml")  # parts/wedge.obj absent
    m = mujoco.MjModel.from_xml_path(str(FIXTURES / "mesh_ball.xml"))
    assert _max_error(_loaded(tmp_path / "mesh_ball.xml"), m, n=20) < TOL


def test_ball_joint_is_held_at_its_reference_with_a_warning():
    with pytest.warns(UserWarning, match="ball joint 'wrist_ball'"):
        build_model(open_model(FIXTURES / "mesh_ball.xml"))


def test_compile_error_is_one_line_naming_the_file(tmp_path):
    path = tmp_path / "bad.xml"
    path.write_text('<mujoco><worldbody><body name="a"><joint name="j"/>'
                    '<geom size="0.1" material="nope"/></body></worldbody></mujoco>')
    with pytest.raises(ModelError) as info:
        build_model(open_model(path))
    text = str(info.value)
    assert str(path) in text and "MuJoCo cannot compile it" in text and "nope" in text and "\n" not in text


def test_elements_reading_other_files_are_refused(tmp_path):
    path = tmp_path / "attach.xml"
    path.write_text('<mujoco><asset><model name="m" file="other.xml"/></asset>'
                    '<worldbody><body name="a"><geom size="0.1"/></body></worldbody></mujoco>')
    with pytest.raises(ModelError, match="<model file='other.xml'> is not supported"):
        build_model(open_model(path))


@pytest.mark.parametrize("name", SHARED_MJCF)
def test_compiled_geometry_gives_the_points_autodetect_reads_from_the_xml(name):
    """On the shared hands (primitive geoms placed by pos and quat, where the XML reading is
    right) the compiled geometry gives autodetect's tip geometry point for point."""
    from handpinch.loaders.geometry import mjcf_body_points as _mjcf_body_points

    mf = open_model(shared(SHARED[name][0]))
    geometry = cg.compiled_geometry(compiled.compile_model(mf))
    compared = 0
    for body in mf.root.iter("body"):
        xml_points = _mjcf_body_points(mf, body.get("name"))
        ours = cg.body_points(geometry, body.get("name"))
        assert (xml_points is None) == (ours is None), body.get("name")
        if ours is not None:
            np.testing.assert_allclose(np.sort(ours, axis=0), np.sort(xml_points, axis=0), atol=1e-9)
            compared += 1
    assert compared >= 1


def test_compiled_geometry_resolves_euler_geoms_the_xml_reading_skips():
    path = FIXTURES / "euler_xyz_upper.xml"
    m = mujoco.MjModel.from_xml_path(str(path))
    geometry = cg.compiled_geometry(compiled.compile_model(open_model(path)))
    k = geometry.body.index("link2")
    g = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "link2")
    geom = int(m.body_geomadr[g])
    assert geometry.kind[k] == "capsule"
    np.testing.assert_allclose(geometry.quat[k], m.geom_quat[geom], atol=0)
    assert abs(geometry.quat[k][0]) < 0.99  # the euler angles were applied


def test_unnamed_elements_get_the_names_pinocchio_gives_them(tmp_path):
    path = tmp_path / "unnamed.xml"
    path.write_text('<mujoco><compiler angle="radian"/><worldbody><body name="a"><geom size="0.01"/>'
                    '<body pos="0 0 0.1"><joint axis="1 0 0"/><geom size="0.01"/><site pos="0 0 0.01"/>'
                    '<body pos="0 0 0.1"><joint axis="0 1 0"/><geom size="0.01"/></body></body></body>'
                    '</worldbody></mujoco>')
    mf = open_model(path)
    ours, theirs = build_model(mf), _pinocchio_reader(mf)
    assert list(ours.names) == list(theirs.names)
    assert [(f.name, f.type) for f in ours.frames] == [(f.name, f.type) for f in theirs.frames]


def test_a_massless_skeleton_compiles(tmp_path):
    """Kinematics needs no mass: a file of bare joints loads although MuJoCo would refuse to
    simulate it."""
    path = tmp_path / "skeleton.xml"
    path.write_text('<mujoco><worldbody><body name="a"><joint name="j" axis="1 0 0" range="0 1"/>'
                    '<body name="b" pos="0 0 0.1"><joint name="k" range="0 1"/></body></body>'
                    '</worldbody></mujoco>')
    model = build_model(open_model(path))
    assert [model.names[j] for j in range(1, model.njoints)] == ["j", "k"]


def test_without_mujoco_inactive_equalities_couple_nothing(tmp_path, monkeypatch):
    text = (FIXTURES / "equality.xml").read_text()
    for ref in ('ref="0.2"', 'ref="0.1"', 'ref="-0.15"', 'ref="0.3"'):
        text = text.replace(ref, "")
    path = tmp_path / "equality.xml"
    path.write_text(text)
    monkeypatch.setattr(compiled, "mujoco", None)
    mf = open_model(path)
    build_model(mf)
    assert set(mf.couplings) == {"dip", "th_rot"}

"""MJCF read as MuJoCo reads it: MuJoCo's own compiler, then a Pinocchio model of the result.

MJCF leaves much to its compiler: orientations in five forms (``quat``, ``euler`` in any of 24
``eulerseq`` orders, ``axisangle``, ``xyaxes``, ``zaxis``), degrees or radians, ``<default>``
classes, ``<frame>`` elements, joint ``ref``. Pinocchio's MJCF reader re-implements part of this
and silently gets some of it wrong (an ``eulerseq="XYZ"`` hand comes out with links centimetres
away from where MuJoCo puts them). Here MuJoCo compiles the file and the Pinocchio model is built
from the compiled arrays, where every body placement is a plain position and unit quaternion.

Meshes. Kinematics needs no mesh, so the copy given to MuJoCo reads no file at all: each
``<mesh file=...>`` becomes a small inline tetrahedron of the same name, textures and height
fields lose their files, skins are removed, and any other element that would read a file is
refused. Replacing a mesh rather than deleting the geoms that use it keeps every reference
valid whatever default class gave a geom its mesh, so no default resolution is repeated here.
Handing MuJoCo the real mesh bytes was the other choice; it was rejected because it would make
kinematics fail on a missing or corrupt mesh, feed untrusted binary files to a C parser, and
spend seconds on convex hulls nobody uses. The price: compiled positions and sizes of mesh
geoms are those of the stand-in, so ``loaders.compiled_geometry`` reads primitives only from
the compiled arrays and undoes each stand-in's re-centring to give the placement the file
gives each mesh geom.

Joint values. MuJoCo places bodies at the reference configuration ``qpos0`` (the joints'
``ref``) and moves a joint by ``qpos - qpos0``. The Pinocchio model built here takes MuJoCo's
``qpos`` itself: each joint placement carries the rotation (or shift) by ``-ref``, so joint
values, ranges and the file's ``polycoef`` mean what they mean in MuJoCo, and
``model.referenceConfigurations["qpos0"]`` is MuJoCo's ``qpos0``. Equality couplings
``y - y0 = a0 + a1 (x - x0)`` become ``y = a1 x + (a0 + y0 - a1 x0)``.
"""

from __future__ import annotations

import copy
import warnings
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

from ..errors import ModelError
from .capture import capture_stderr, first_message

try:  # MuJoCo is optional: without it the Pinocchio reader is used where it is known to be right
    import mujoco
except ImportError:  # pragma: no cover - exercised by monkeypatching in the tests
    mujoco = None

_INSTALL = "needs MuJoCo to be read right: pip install handpinch[mjcf]"
# A regular tetrahedron of 1 cm: positive volume and inertia, so mass checks pass as before.
_STAND_IN = "0 0 0  0.01 0 0  0 0.01 0  0 0 0.01"
_HINGE, _SLIDE, _BALL, _FREE = 3, 2, 1, 0
_EQ_JOINT = 2


def available() -> bool:
    """Whether MuJoCo can be imported (``pip install handpinch[mjcf]``)."""
    return mujoco is not None


# --------------------------------------------------------------------------- compiling


def fileless_copy(mf) -> ET.Element:
    """A copy of the model's (expanded, checked) tree that makes MuJoCo read no file."""
    root = copy.deepcopy(mf.root)
    compiler = root.find("compiler")
    if compiler is None:
        compiler = ET.Element("compiler")
        root.insert(0, compiler)
    # Fusing static bodies would remove the bodies whose names the hand frames carry.
    compiler.set("fusestatic", "false")
    # A kinematic skeleton without geoms has no mass, which MuJoCo refuses for moving bodies;
    # kinematics does not depend on mass, so a floor is set where the file sets none.
    compiler.attrib.setdefault("boundmass", "1e-6")
    compiler.attrib.setdefault("boundinertia", "1e-12")
    # Kinematics reads no texture: every one becomes a small built-in, whether it names files
    # (``file``, ``fileright`` ...) or nothing at all (which MuJoCo itself refuses).
    for texture in root.iter("texture"):
        for key in [k for k in texture.attrib if k.startswith("file") or k in ("gridsize", "gridlayout", "content_type")]:
            del texture.attrib[key]
        if texture.get("builtin", "none") == "none":
            texture.attrib.update({"builtin": "flat", "width": "2", "height": "2"})
    for parent in list(root.iter()):
        for child in list(parent):
            if "file" not in child.attrib:
                continue
            if child.tag == "mesh":
                name = mesh_asset_name(child)
                keep = {k: v for k, v in child.attrib.items() if k in ("class",)}
                child.attrib.clear()
                child.attrib.update({**keep, "name": name, "vertex": _STAND_IN})
            elif child.tag == "hfield":
                del child.attrib["file"]
                child.attrib.pop("content_type", None)
                child.attrib.update({"nrow": "2", "ncol": "2"})
            elif child.tag == "skin":
                parent.remove(child)
            else:
                raise ModelError(mf.path, f"<{child.tag} file='{child.get('file')}'> is not supported "
                                 "(only meshes, textures, height fields and skins may name files)")
    return root


def mesh_asset_name(mesh: ET.Element) -> str:
    """The name MuJoCo gives a ``<mesh>`` asset: its ``name``, else its file name without
    folder and extension."""
    return mesh.get("name") or (mesh.get("file") or "").replace("\\", "/").rsplit("/", 1)[-1].rsplit(".", 1)[0]


def compile_model(mf):
    """MuJoCo's compiled model of a checked MJCF ``ModelFile``; ModelError on any compile error."""
    if mujoco is None:
        raise ModelError(mf.path, _INSTALL)
    text = ET.tostring(fileless_copy(mf), encoding="unicode")
    try:
        # MuJoCo prints its warnings (``XML contains a 'NaN'``) on the terminal itself.
        with capture_stderr(stdout=True) as err:
            compiled = mujoco.MjModel.from_xml_string(text, {})
    except Exception as exc:  # MuJoCo raises ValueError with its compiler's message
        lines = [line.strip() for line in str(exc).splitlines() if line.strip()]
        raise ModelError(mf.path, f"MuJoCo cannot compile it: {lines[0] if lines else type(exc).__name__}") from None
    if first_message(err.text):
        warnings.warn(f"{mf.path}: MuJoCo reported (the model compiled anyway): {first_message(err.text)}",
                      stacklevel=2)
    return compiled


def _name(m, kind, index: int) -> str:
    return mujoco.mj_id2name(m, kind, index) or ""


# --------------------------------------------------------------------------- Pinocchio model


def _se3(pos, quat_wxyz) -> pin.SE3:
    w, x, y, z = (float(v) for v in quat_wxyz)
    return pin.SE3(pin.Quaternion(w, x, y, z).normalized().matrix(), np.asarray(pos, dtype=float).copy())


def _joint_model(kind: int, axis: np.ndarray):
    """A Pinocchio 1-DoF joint about (hinge) or along (slide) a unit axis."""
    for k, unit in enumerate(np.eye(3)):
        if np.array_equal(axis, unit):
            if kind == _HINGE:
                return (pin.JointModelRX, pin.JointModelRY, pin.JointModelRZ)[k]()
            return (pin.JointModelPX, pin.JointModelPY, pin.JointModelPZ)[k]()
    if kind == _HINGE:
        return pin.JointModelRevoluteUnaligned(axis)
    return pin.JointModelPrismaticUnaligned(axis)


def _reference_motion(kind: int, axis: np.ndarray, ref: float) -> pin.SE3:
    """The joint motion by ``-ref``: joint placement x this = placement at MuJoCo's qpos = 0."""
    if kind == _HINGE:
        return pin.SE3(pin.AngleAxis(-ref, axis).matrix(), np.zeros(3))
    return pin.SE3(np.eye(3), -ref * axis)


def _inertia(m, b: int) -> pin.Inertia:
    rot = pin.Quaternion(*(float(v) for v in m.body_iquat[b])).normalized().matrix()
    return pin.Inertia(float(m.body_mass[b]), m.body_ipos[b].copy(), rot @ np.diag(m.body_inertia[b]) @ rot.T)


def _add_joint(model: pin.Model, m, j: int, parent: int, placement: pin.SE3, name: str, where: str) -> int:
    """Add MuJoCo joint ``j`` at ``placement`` (its anchor, in the parent joint's frame)."""
    kind = int(m.jnt_type[j])
    if kind == _BALL:
        warnings.warn(f"{where}: ball joint '{name}' is held at its reference orientation "
                      "(handpinch samples hinge and slide joints)", stacklevel=4)
        return model.addJoint(parent, pin.JointModelSpherical(), placement, name)
    axis = m.jnt_axis[j].astype(float)
    axis = axis / np.linalg.norm(axis)
    ref = float(m.qpos0[m.jnt_qposadr[j]])
    lo, hi = m.jnt_range[j] if m.jnt_limited[j] else (-np.inf, np.inf)
    free = np.array([np.inf])  # no effort or velocity bounds: kinematics only
    return model.addJoint(parent, _joint_model(kind, axis), placement * _reference_motion(kind, axis, ref),
                          name, free, free, np.array([float(lo)]), np.array([float(hi)]))


def model_from_compiled(m, where: str) -> pin.Model:
    """The Pinocchio model of a compiled ``mujoco.MjModel`` (hinge and slide joints; ball
    joints as spherical joints, which the loader holds at their reference orientation).

    Joint and frame names follow Pinocchio's MJCF reader: a JOINT frame per joint, a BODY
    frame per body (a ``<body>_fixed`` FIXED_JOINT frame before it when the body has no joint
    below the world), an OP_FRAME per site.
    """
    model = pin.Model()
    model.name = _name(m, mujoco.mjtObj.mjOBJ_BODY, 0) or "model"
    joint_of = {0: 0}  # body -> Pinocchio joint it moves with
    frame_of = {0: 0}  # body -> its BODY frame (the universe for the world)
    rest = {0: pin.SE3.Identity()}  # body -> placement of the body frame in its joint's frame
    refs = []  # (Pinocchio joint, MuJoCo qpos0) of each hinge and slide
    sites: dict[int, list[int]] = {}
    for s in range(m.nsite):
        sites.setdefault(int(m.site_bodyid[s]), []).append(s)
    names = {0: _name(m, mujoco.mjtObj.mjOBJ_BODY, 0) or "world"}
    for b in range(1, m.nbody):
        parent = int(m.body_parentid[b])
        # Unnamed elements get the names Pinocchio's reader gives them.
        name = _name(m, mujoco.mjtObj.mjOBJ_BODY, b) or f"{names[parent]}Bis"
        names[b] = name
        parent_joint, previous = joint_of[parent], frame_of[parent]
        placement = rest[parent] * _se3(m.body_pos[b], m.body_quat[b])
        anchor_before = np.zeros(3)
        jid = parent_joint
        for k in range(int(m.body_jntnum[b])):
            j = int(m.body_jntadr[b]) + k
            if int(m.jnt_type[j]) == _FREE:
                continue  # a floating hand is a fixed hand for kinematics: placed at qpos0
            anchor = m.jnt_pos[j].astype(float)
            jname = _name(m, mujoco.mjtObj.mjOBJ_JOINT, j) or f"{name}Joint_{k}"
            jid = _add_joint(model, m, j, jid, placement * pin.SE3(np.eye(3), anchor - anchor_before),
                             jname, where)
            previous = model.addJointFrame(jid, previous)
            if int(m.jnt_type[j]) != _BALL:
                refs.append((jid, float(m.qpos0[m.jnt_qposadr[j]])))
            placement, anchor_before = pin.SE3.Identity(), anchor
        body_placement = placement * pin.SE3(np.eye(3), -anchor_before)
        if jid == parent_joint and parent != 0:
            previous = model.addFrame(pin.Frame(f"{name}_fixed", jid, previous, body_placement, pin.FIXED_JOINT))
        model.appendBodyToJoint(jid, _inertia(m, b), body_placement)
        frame_of[b] = model.addBodyFrame(name, jid, body_placement, previous)
        joint_of[b], rest[b] = jid, body_placement
        for k, s in enumerate(sites.get(b, ())):
            placement = body_placement * _se3(m.site_pos[s], m.site_quat[s])
            sname = _name(m, mujoco.mjtObj.mjOBJ_SITE, s) or f"{name}Site_{k}"
            model.addFrame(pin.Frame(sname, jid, frame_of[b], placement, pin.OP_FRAME))
    reference = pin.neutral(model)
    for jid, value in refs:
        reference[model.joints[jid].idx_q] = value
    model.referenceConfigurations["qpos0"] = reference
    return model


def couplings_from_compiled(m) -> dict[str, tuple[str, float, float]]:
    """Active joint equalities as ``joint1 -> (joint2, multiplier, offset)`` in qpos values.

    MuJoCo's ``y - y0 = a0 + a1 (x - x0) + a2 (x - x0)^2 + ...`` (``y0``, ``x0`` from qpos0) is
    kept to its linear part (reading the file already warns when higher terms are not zero).
    An equality without ``joint2`` fixes ``joint1`` and couples nothing.
    """
    out = {}
    for e in range(m.neq):
        if int(m.eq_type[e]) != _EQ_JOINT or not m.eq_active0[e]:
            continue
        j1, j2 = int(m.eq_obj1id[e]), int(m.eq_obj2id[e])
        if j2 < 0:
            continue
        coef = m.eq_data[e][:5].astype(float)
        n1, n2 = (_name(m, mujoco.mjtObj.mjOBJ_JOINT, j) for j in (j1, j2))
        y0, x0 = float(m.qpos0[m.jnt_qposadr[j1]]), float(m.qpos0[m.jnt_qposadr[j2]])
        out[n1] = (n2, float(coef[1]), float(coef[0] + y0 - coef[1] * x0))
    return out


def build_model(mf) -> pin.Model:
    """The Pinocchio model of a checked MJCF ``ModelFile``, as MuJoCo compiles it.

    ``mf.couplings`` is replaced by the compiled joint equalities (reference positions applied).
    Raises ModelError when MuJoCo is not installed or cannot compile the file.
    """
    m = compile_model(mf)
    model = model_from_compiled(m, str(mf.path))
    mf.couplings.clear()
    mf.couplings.update(couplings_from_compiled(m))
    return model


# --------------------------------------------------------------------------- without MuJoCo


def pinocchio_misreads(root: ET.Element) -> str | None:
    """The first construct of an MJCF tree that Pinocchio's reader is known to get wrong.

    Measured against MuJoCo on ``tests/models/mjcf`` and the shared hands: euler angles in an
    upper-case (intrinsic) ``eulerseq`` (other orders than ``xyz`` are refused too, since not
    all 24 were measured), ``axisangle`` in degrees, ``<frame>``, joint ``ref``, joint ``pos``
    and site placements from ``<default>`` classes, sites on a jointless body below another
    body. Quaternions, ``xyaxes``, ``zaxis``, joint axes and ranges from classes and includes
    read right. Pinocchio also drops the placement of the bodies directly in ``<worldbody>``:
    a rigid motion of the whole hand, on which nothing handpinch computes in the hand frame
    depends, so it is not refused.
    """
    compiler = root.find("compiler")
    seq = compiler.get("eulerseq", "xyz") if compiler is not None else "xyz"
    angle = compiler.get("angle", "degree") if compiler is not None else "degree"
    parents = {child: parent for parent in root.iter() for child in parent}
    placing = {"pos", "quat", "euler", "axisangle", "xyaxes", "zaxis"}
    for default in root.iter("default"):
        site = default.find("site")
        if site is not None and placing & set(site.attrib):
            return "site placement from a <default> class"
        joint = default.find("joint")
        if joint is not None and not _zeros(joint.get("pos", "0")):
            return "joint pos from a <default> class"
    for el in root.iter():
        if "euler" in el.attrib and seq != "xyz":
            return f'euler angles with <compiler eulerseq="{seq}">'
        if "axisangle" in el.attrib and angle != "radian":
            return "axisangle in degrees"
        if el.tag == "frame":
            return "<frame>"
        body = parents.get(el)
        if el.tag == "joint" and not _zeros(el.get("ref", "0")):
            return f"joint '{el.get('name', '?')}' with a ref"
        if (el.tag == "site" and body is not None and body.tag == "body" and body.find("joint") is None
                and body.find("freejoint") is None and parents.get(body) is not None
                and parents[body].tag == "body"):
            return f"site '{el.get('name', '?')}' on the jointless body '{body.get('name', '?')}'"
    return None


def _zeros(text: str) -> bool:
    try:
        return all(float(v) == 0.0 for v in text.split())
    except ValueError:
        return False


def prepare_for_pinocchio(mf) -> None:
    """Ready a file for Pinocchio's reader when MuJoCo is absent, or refuse it.

    Raises ModelError when the file uses a construct Pinocchio misreads; otherwise drops the
    couplings of equalities marked ``active="false"``, which MuJoCo does not enforce.
    """
    found = pinocchio_misreads(mf.root)
    if found is not None:
        raise ModelError(mf.path, f"{found} {_INSTALL}")
    for equality in mf.root.iter("equality"):
        for c in equality.findall("joint"):
            if c.get("active", "true").strip().lower() == "false":
                mf.couplings.pop(c.get("joint1"), None)

"""The geoms of an MJCF model as MuJoCo compiled it, as shapes to draw per body.

Every default class, orientation form, ``fromto`` and ``<frame>`` is resolved by MuJoCo.
Primitives (box, capsule, cylinder, sphere, ellipsoid) come from the compiled sizes; a mesh geom
is placed where the file puts it (``loaders.compiled_geometry.compiled_mesh_geoms``) and its
mesh file read by trimesh with the asset's ``scale``, ``refpos`` and ``refquat``, as the
fingertip estimates read it (``loaders.geometry``). Colours are the compiled ``rgba`` (the
geom's material's when it has one).

Which geoms are visual: MuJoCo has no visual tag, but models that keep separate visual and
collision geoms give the visual ones ``contype="0" conaffinity="0"``. A body with such geoms
is drawn with those alone; a body without any is drawn with all its geoms. Geoms of the world
body (floors, scenery) are not part of the hand and are left out.
"""

from __future__ import annotations

import numpy as np
import pinocchio as pin

from ..loaders import compiled_geometry as cg
from ..loaders import mujoco as compiled
from ..loaders.geometry import _mesh_dir, _mesh_file, _mjcf_defaults, _vector
from ..loaders.meshes import read_mesh, resolve_mesh
from ..loaders.modelfile import ModelFile
from .visual_shapes import Skipped, Visual, bvh, coal_module


def mjcf_visuals(mf: ModelFile, skipped: Skipped) -> list[Visual]:
    """The visual geoms of every body, named ``<body>_<k>`` (k counts the body's geoms drawn).

    Raises
    ------
    ModelError
        MuJoCo cannot compile the file.
    """
    mujoco = compiled.mujoco
    m = compiled.compile_model(mf)
    names = body_names(m)
    mesh_type = int(mujoco.mjtGeom.mjGEOM_MESH)
    mesh_ids = [g for g in range(m.ngeom) if int(m.geom_type[g]) == mesh_type and int(m.geom_bodyid[g]) > 0]
    placed = dict(zip(mesh_ids, cg.compiled_mesh_geoms(m), strict=True))
    out: list[Visual] = []
    counts: dict[str, int] = {}
    for g in drawn_geoms(m):
        body = names[int(m.geom_bodyid[g])]
        label = f"{body}_{counts.get(body, 0)}"
        try:
            if g in placed:
                placement, shape = _mesh(mf, m, g, placed[g])
            else:
                placement, shape = compiled._se3(m.geom_pos[g], m.geom_quat[g]), _primitive(m, g)
        except Exception as exc:  # trimesh and its loaders raise many kinds for bad files
            skipped.add(_asset_file(mf, placed[g].mesh) if g in placed else label, _reason(exc))
            continue
        if shape is None:
            continue
        counts[body] = counts.get(body, 0) + 1
        out.append(Visual(body, label, placement, shape, _rgba(m, g)))
    return out


def body_names(m) -> list[str]:
    """Body names as handpinch's model names its BODY frames (an unnamed body: parent + Bis)."""
    mujoco = compiled.mujoco
    names = [compiled._name(m, mujoco.mjtObj.mjOBJ_BODY, 0) or "world"]
    for b in range(1, m.nbody):
        names.append(compiled._name(m, mujoco.mjtObj.mjOBJ_BODY, b) or f"{names[int(m.body_parentid[b])]}Bis")
    return names


def drawn_geoms(m) -> list[int]:
    """Geoms to draw: per body, its visual-only geoms (no contacts) if it has any, else all."""
    by_body: dict[int, list[int]] = {}
    for g in range(m.ngeom):
        if int(m.geom_bodyid[g]) > 0:
            by_body.setdefault(int(m.geom_bodyid[g]), []).append(g)
    out = []
    for geoms in by_body.values():
        visual = [g for g in geoms if int(m.geom_contype[g]) == 0 and int(m.geom_conaffinity[g]) == 0]
        out += visual or geoms
    return sorted(out)


def _reason(exc: Exception) -> str:
    message = getattr(exc, "message", None) or str(exc).strip()
    return message.splitlines()[0] if message else type(exc).__name__


def _rgba(m, g: int) -> np.ndarray:
    mat = int(m.geom_matid[g])
    rgba = m.mat_rgba[mat] if mat >= 0 else m.geom_rgba[g]
    return np.asarray(rgba, dtype=float).clip(0.0, 1.0)


def _primitive(m, g: int):
    """The coal shape of a compiled primitive geom; None for planes and height fields."""
    coal = coal_module()
    mujoco = compiled.mujoco
    kind, s = int(m.geom_type[g]), m.geom_size[g].astype(float)
    t = mujoco.mjtGeom
    if kind == int(t.mjGEOM_BOX):
        return coal.Box(*(2 * s))
    if kind == int(t.mjGEOM_SPHERE):
        return coal.Sphere(s[0])
    if kind == int(t.mjGEOM_CAPSULE):  # MuJoCo sizes are half-lengths, coal's full lengths
        return coal.Capsule(s[0], 2 * s[1])
    if kind == int(t.mjGEOM_CYLINDER):
        return coal.Cylinder(s[0], 2 * s[1])
    if kind == int(t.mjGEOM_ELLIPSOID):
        return coal.Ellipsoid(s)
    return None


def _asset(mf: ModelFile, name: str):
    return next((el for a in mf.root.iter("asset") for el in a.findall("mesh")
                 if compiled.mesh_asset_name(el) == name), None)


def _asset_file(mf: ModelFile, name: str) -> str:
    asset = _asset(mf, name)
    return (asset.get("file") if asset is not None else None) or name


def _mesh(mf: ModelFile, m, g: int, geom: cg.MeshGeom) -> tuple[pin.SE3, object]:
    """Placement and triangle mesh of a compiled mesh geom, in its body frame."""
    placement = pin.SE3(pin.Quaternion(*(float(v) for v in geom.quat)).normalized().matrix(),
                        np.asarray(geom.pos, dtype=float))
    asset = _asset(mf, geom.mesh)
    k = int(m.geom_dataid[g])
    if asset is None or not asset.get("file"):  # an inline mesh: MuJoCo's vertices are its own
        start, count = int(m.mesh_faceadr[k]), int(m.mesh_facenum[k])
        return placement, bvh(geom.vertices, m.mesh_face[start:start + count].astype(np.int64))
    attrs = {**_mjcf_defaults(mf, "mesh").get(asset.get("class", "main"), {}), **asset.attrib}
    path = resolve_mesh(mf, _mesh_file(mf, attrs["file"]), mf.folder / _mesh_dir(mf))
    if path is None:
        raise ValueError("not found")
    vertices, faces = read_mesh(path)
    what = f"mesh '{geom.mesh}'"
    turn = pin.Quaternion(*_vector(mf, attrs.get("refquat", "1 0 0 0"), 4, f"{what} refquat")).normalized().matrix()
    # MuJoCo: v' = scale * (conj(refquat) * (v - refpos)), elementwise scale last.
    vertices = (vertices - _vector(mf, attrs.get("refpos"), 3, f"{what} refpos")) @ turn
    return placement, bvh(vertices, faces, _vector(mf, attrs.get("scale"), 3, f"{what} scale", 1.0))

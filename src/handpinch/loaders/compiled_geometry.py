"""Geometry of an MJCF model as MuJoCo compiled it, for fingertip estimates.

Primitive geoms (box, capsule, cylinder, sphere, ellipsoid) come straight from the compiled
arrays, so every orientation form, class and ``<frame>`` counts. Mesh geoms were compiled with
small stand-ins (``loaders.mujoco.fileless_copy``): :func:`compiled_mesh_geoms` undoes MuJoCo's
re-centring of each stand-in so the real mesh file, read by trimesh, can be placed where the
model file puts it (``loaders.geometry``).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from .mujoco import _name, _se3, mujoco


@dataclass(frozen=True)
class Geometry:
    """Compiled primitive geoms (mesh geoms left out), per geom, in their body's frame.

    Attributes
    ----------
    body : body name per geom; kind : MuJoCo geom type name (``box``, ``capsule``, ...).
    pos : (n, 3) positions; quat : (n, 4) orientations (w, x, y, z); size : (n, 3) MuJoCo sizes.
    """

    body: tuple[str, ...]
    kind: tuple[str, ...]
    pos: np.ndarray
    quat: np.ndarray
    size: np.ndarray


def compiled_geometry(m) -> Geometry:
    """The primitive geoms of a compiled model: defaults, frames, fromto and orientations
    resolved by MuJoCo, which reading the XML cannot match."""
    keep = [g for g in range(m.ngeom) if int(m.geom_type[g]) != int(mujoco.mjtGeom.mjGEOM_MESH)
            and int(m.geom_bodyid[g]) > 0]
    names = {int(t): key[len("mjGEOM_"):].lower() for key, t in mujoco.mjtGeom.__members__.items()}
    return Geometry(
        tuple(_name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g])) for g in keep),
        tuple(names.get(int(m.geom_type[g]), "?") for g in keep),
        m.geom_pos[keep].copy(), m.geom_quat[keep].copy(), m.geom_size[keep].copy(),
    )


def body_points(geometry: Geometry, body: str) -> np.ndarray | None:
    """Corners of the bounding boxes of a body's primitive geoms, in the body frame."""
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    pts = []
    for k, name in enumerate(geometry.body):
        if name != body:
            continue
        r, s = geometry.size[k][0], geometry.size[k]
        half = {"box": s, "ellipsoid": s, "sphere": np.full(3, r),
                "capsule": np.array([r, r, s[1] + r]), "cylinder": np.array([r, r, s[1]])}.get(geometry.kind[k])
        if half is None:
            continue
        rot = pin.Quaternion(*(float(v) for v in geometry.quat[k])).normalized().matrix()
        pts.append((signs * half) @ rot.T + geometry.pos[k])
    return np.concatenate(pts) if pts else None


@dataclass(frozen=True)
class MeshGeom:
    """A compiled mesh geom, placed as the file places it (MuJoCo's re-centring undone).

    Attributes
    ----------
    body : its body's name; mesh : the mesh asset's name (:func:`mesh_asset_name`).
    pos, quat : (3,), (4,) placement (w, x, y, z) in the body frame of the mesh asset's own
        coordinates (after its ``scale``, ``refpos``, ``refquat``), every orientation form,
        class and ``<frame>`` resolved.
    vertices : (n, 3) the compiled mesh's vertices in those coordinates (the real vertices of
        an inline ``vertex=`` mesh; a stand-in's for a mesh read from a file).
    """

    body: str
    mesh: str
    pos: np.ndarray
    quat: np.ndarray
    vertices: np.ndarray


def _rotation(quat_wxyz) -> np.ndarray:
    return pin.Quaternion(*(float(v) for v in quat_wxyz)).normalized().matrix()


def compiled_mesh_geoms(m) -> list[MeshGeom]:
    """The mesh geoms of a compiled model with the placement the file gives them.

    MuJoCo moves a mesh's vertices into the mesh's inertial frame (``mesh_pos``, ``mesh_quat``)
    and folds that motion into the geom: ``geom_pos = pos + R(quat) mesh_pos``, ``geom_quat =
    quat * mesh_quat``. Undoing the recorded motion gives ``pos`` and ``quat`` back exactly,
    whatever mesh (the stand-in here) was centred, so a mesh read from its file by other means
    is placed where MuJoCo would place it.
    """
    out = []
    for g in range(m.ngeom):
        if int(m.geom_type[g]) != int(mujoco.mjtGeom.mjGEOM_MESH) or int(m.geom_bodyid[g]) <= 0:
            continue
        k = int(m.geom_dataid[g])
        centring = pin.SE3(_rotation(m.mesh_quat[k]), m.mesh_pos[k].astype(float))
        placement = _se3(m.geom_pos[g], m.geom_quat[g]) * centring.inverse()
        start, count = int(m.mesh_vertadr[k]), int(m.mesh_vertnum[k])
        vertices = m.mesh_vert[start:start + count].astype(float) @ centring.rotation.T + centring.translation
        quat = pin.Quaternion(placement.rotation).coeffs()  # x, y, z, w
        out.append(MeshGeom(_name(m, mujoco.mjtObj.mjOBJ_BODY, int(m.geom_bodyid[g])),
                            _name(m, mujoco.mjtObj.mjOBJ_MESH, k), placement.translation.copy(),
                            np.array([quat[3], quat[0], quat[1], quat[2]]), vertices))
    return out

"""Link geometry read from the model file: points that bound each link, for tip estimates.

Collision geometry is used when a link has any, else visual geometry. URDF boxes, cylinders,
spheres and meshes (read with trimesh) count; MJCF primitives count but MJCF meshes do not
(MuJoCo re-centres them at compile time). Only the extremes matter, so shapes are reduced to
the corners of their bounding boxes.
"""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

from .meshes import resolve_mesh
from .modelfile import ModelFile
from .xmlsafe import number, numbers

# Meshes with more vertices are strided down to about this many.
_MAX_VERTICES = 20000


def distal_points(model: pin.Model, mf: ModelFile | None, joint_id: int) -> np.ndarray | None:
    """Points of the geometry of the links moved by a joint, in that joint's frame.

    None when nothing is known (no model file, or links without usable geometry).
    """
    if mf is None:
        return None
    out = []
    for frame in model.frames:
        if frame.parentJoint != joint_id or frame.type != pin.BODY:
            continue
        local = urdf_link_points(mf, frame.name) if mf.kind == "urdf" else mjcf_body_points(mf, frame.name)
        if local is not None and len(local):
            out.append(local @ frame.placement.rotation.T + frame.placement.translation)
    return np.concatenate(out) if out else None


def _box(half: np.ndarray) -> np.ndarray:
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    return signs * half


def _vector(mf: ModelFile, text: str | None, n: int, what: str, default: float = 0.0) -> np.ndarray:
    return np.array(numbers(text, n, str(mf.path), what, default), dtype=float)


def _urdf_shape(mf: ModelFile, shape: ET.Element, link: str) -> np.ndarray | None:
    where, what = str(mf.path), f"link '{link}' <{shape.tag}>"
    if shape.tag == "box":
        return _box(_vector(mf, shape.get("size"), 3, what) / 2)
    if shape.tag == "cylinder":
        r = number(shape.get("radius"), 0.0, where, what)
        h = number(shape.get("length"), 0.0, where, what)
        return _box(np.array([r, r, h / 2]))
    if shape.tag == "sphere":
        return _box(np.full(3, number(shape.get("radius"), 0.0, where, what)))
    if shape.tag == "mesh":
        local = mesh_vertices(mf, shape.get("filename", ""))
        if local is not None and shape.get("scale"):
            local = local * _vector(mf, shape.get("scale"), 3, what, 1.0)
        return local
    return None


def urdf_link_points(mf: ModelFile, link_name: str) -> np.ndarray | None:
    """Bounding points of a URDF link's collision (else visual) geometry, in the link frame."""
    link = next((lk for lk in mf.root.iter("link") if lk.get("name") == link_name), None)
    if link is None:
        return None
    for tag in ("collision", "visual"):
        pts = []
        for el in link.findall(tag):
            geom = el.find("geometry")
            if geom is None or not len(geom):
                continue
            local = _urdf_shape(mf, geom[0], link_name)
            if local is None:
                continue
            origin = el.find("origin")
            what = f"link '{link_name}' <{tag}> origin"
            xyz = _vector(mf, origin.get("xyz") if origin is not None else None, 3, what)
            rpy = _vector(mf, origin.get("rpy") if origin is not None else None, 3, what)
            pts.append(local @ pin.rpy.rpyToMatrix(*rpy).T + xyz)
        if pts:
            return np.concatenate(pts)
    return None


def mesh_vertices(mf: ModelFile, filename: str) -> np.ndarray | None:
    """Vertices of a mesh file (strided when large); None, with a warning, when unreadable."""
    path = resolve_mesh(mf, filename, mf.folder)
    if path is None:
        warnings.warn(f"{mf.path}: mesh '{filename}' not found; tip estimated without it", stacklevel=3)
        return None
    try:
        import trimesh

        mesh = trimesh.load(str(path), force="mesh", process=False)
        if not isinstance(mesh, trimesh.Trimesh):  # force="mesh" gives one unless unreadable
            raise ValueError("not a triangle mesh")
        vertices = np.asarray(mesh.vertices, dtype=np.float64)
    except Exception as exc:  # trimesh raises many kinds for unreadable meshes
        warnings.warn(f"{mf.path}: mesh '{filename}' unreadable ({exc}); ignored", stacklevel=3)
        return None
    if len(vertices) > _MAX_VERTICES:  # the extreme along one direction survives a strided sample
        vertices = vertices[:: len(vertices) // _MAX_VERTICES + 1]
    return vertices


def _mjcf_defaults(mf: ModelFile) -> dict[str, dict[str, str]]:
    """Geom attributes per default class, inherited down the ``<default>`` tree."""
    out: dict[str, dict[str, str]] = {}

    def walk(node: ET.Element, inherited: dict[str, str]) -> None:
        geom = node.find("geom")
        attrs = {**inherited, **(geom.attrib if geom is not None else {})}
        out[node.get("class", "main")] = attrs
        for child in node.findall("default"):
            walk(child, attrs)

    for top in mf.root.findall("default"):
        walk(top, {})
    return out


def _mjcf_geom(mf: ModelFile, attrs: dict[str, str], body: str) -> np.ndarray | None:
    """Bounding points of one MJCF geom in its body's frame; None for meshes and planes."""
    what = f"body '{body}' geom"
    kind, size = attrs.get("type", "sphere"), _vector(mf, attrs.get("size"), 3, what)
    if kind in ("capsule", "cylinder") and attrs.get("fromto"):
        ends = _vector(mf, attrs["fromto"], 6, what).reshape(2, 3)
        return np.concatenate([ends + d for d in _box(np.full(3, size[0]))])
    if kind == "box":
        local = _box(size)
    elif kind in ("capsule", "cylinder"):
        local = _box(np.array([size[0], size[0], size[1] + (size[0] if kind == "capsule" else 0)]))
    elif kind in ("sphere", "ellipsoid"):
        local = _box(size if kind == "ellipsoid" else np.full(3, size[0]))
    else:
        return None
    quat = _vector(mf, attrs.get("quat"), 4, what) if attrs.get("quat") else np.array([1.0, 0, 0, 0])
    rot = pin.Quaternion(quat[0], quat[1], quat[2], quat[3]).normalized().matrix()
    return local @ rot.T + _vector(mf, attrs.get("pos"), 3, what)


def mjcf_body_points(mf: ModelFile, body_name: str) -> np.ndarray | None:
    """Bounding points of an MJCF body's primitive geoms, in the body frame."""
    parents = {c: p for p in mf.root.iter() for c in p}
    body = next((b for b in mf.root.iter("body") if b.get("name") == body_name), None)
    if body is None:
        return None
    defaults = _mjcf_defaults(mf)
    childclass: str | None = None
    node: ET.Element | None = body
    while node is not None and childclass is None:
        childclass = node.get("childclass")
        node = parents.get(node)
    pts = []
    for geom in body.findall("geom"):
        attrs = {**defaults.get("main", {}), **defaults.get(geom.get("class", childclass or "main"), {}),
                 **geom.attrib}
        local = _mjcf_geom(mf, attrs, body_name)
        if local is not None:
            pts.append(local)
    return np.concatenate(pts) if pts else None

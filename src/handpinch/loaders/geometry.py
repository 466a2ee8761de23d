"""Link geometry read from the model file: points that bound each link, for tip estimates.

URDF: a link's collision geometry, else its visual geometry, as yourdfpy reads it (boxes,
cylinders, spheres; meshes with their scale), each element at its origin. Mesh files are read
with trimesh, only through :func:`resolve_mesh` (the model folder and the package folders).

MJCF: with MuJoCo installed, the compiled model gives primitive geoms with every default class,
orientation form and ``<frame>`` resolved, and mesh geoms at the placement the file gives them
(``loaders.compiled_geometry.compiled_mesh_geoms``); the mesh files themselves are read with trimesh and
the mesh asset's ``scale``, ``refpos`` and ``refquat`` applied as MuJoCo applies them. Without
MuJoCo, primitives placed by ``pos`` and ``quat`` are read from the XML and meshes are skipped.

Only the extremes matter, so primitives are reduced to the corners of their bounding boxes and
large meshes to a strided sample of their vertices. A missing or unreadable mesh is skipped
with a one-line warning: it only refines a tip estimate.
"""

from __future__ import annotations

import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import ModelError
from .meshes import read_mesh, resolve_mesh
from .modelfile import ModelFile
from .xmlsafe import numbers

# Meshes with more vertices are strided down to about this many: the point farthest along a
# direction moves by much less than a millimetre on a dense fingertip surface.
_MAX_VERTICES = 20000
# Mesh files larger than this are not read (hand meshes are a few MB).
_URDF_SHAPES = ("box", "cylinder", "sphere", "mesh")


class LinkGeometry:
    """Bounding points of each link (URDF) or body (MJCF) of one model file, read once each.

    MJCF files are compiled by MuJoCo once, on the first request.
    """

    def __init__(self, mf: ModelFile):
        self.mf = mf
        self._points: dict[str, np.ndarray | None] = {}
        self._compiled: tuple | None = None

    def points(self, link: str) -> np.ndarray | None:
        """Points of a link's geometry in the link frame; None when it has none usable."""
        if link not in self._points:
            if self.mf.kind == "urdf":
                self._points[link] = urdf_link_points(self.mf, link)
            else:
                self._points[link] = self._mjcf_points(link)
        return self._points[link]

    def _mjcf_points(self, body: str) -> np.ndarray | None:
        from . import compiled_geometry as cg
        from . import mujoco as compiled

        if not compiled.available():
            return mjcf_body_points(self.mf, body)
        if self._compiled is None:
            m = compiled.compile_model(self.mf)
            self._compiled = (cg.compiled_geometry(m), cg.compiled_mesh_geoms(m))
        geometry, mesh_geoms = self._compiled
        pts = [p for p in [cg.body_points(geometry, body)] if p is not None]
        pts += [p for g in mesh_geoms if g.body == body and (p := _mjcf_mesh_points(self.mf, g)) is not None]
        return np.concatenate(pts) if pts else None


def link_geometry(mf: ModelFile | None) -> LinkGeometry | None:
    """The link geometry of a model file (None for None)."""
    return None if mf is None else LinkGeometry(mf)


def distal_points(model: pin.Model, source: ModelFile | LinkGeometry | None, joint_id: int) -> np.ndarray | None:
    """Points of the geometry of the links moved by a joint, in that joint's frame.

    ``source`` is the model file, or its :class:`LinkGeometry` to read each link once across
    calls. None when nothing is known (no model file, or links without usable geometry).
    """
    geometry = source if isinstance(source, LinkGeometry) or source is None else LinkGeometry(source)
    if geometry is None:
        return None
    out = []
    for frame in model.frames:
        if frame.parentJoint != joint_id or frame.type != pin.BODY:
            continue
        local = geometry.points(frame.name)
        if local is not None and len(local):
            out.append(local @ frame.placement.rotation.T + frame.placement.translation)
    return np.concatenate(out) if out else None


def _box(half: np.ndarray) -> np.ndarray:
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    return signs * half


def _vector(mf: ModelFile, text: str | None, n: int, what: str, default: float = 0.0) -> np.ndarray:
    return np.array(numbers(text, n, str(mf.path), what, default), dtype=float)


# --------------------------------------------------------------------------- URDF


def urdf_link_points(mf: ModelFile, link_name: str) -> np.ndarray | None:
    """Bounding points of a URDF link's collision (else visual) geometry, in the link frame.

    Raises
    ------
    ModelError
        A geometry or origin number is malformed; the message names the link and the element.
    """
    link = next((lk for lk in mf.root.iter("link") if lk.get("name") == link_name), None)
    if link is None:
        return None
    for tag in ("collision", "visual"):
        pts = [p for el in link.findall(tag) if (p := _urdf_element_points(mf, el, link_name, tag)) is not None]
        if pts:
            return np.concatenate(pts)
    return None


def _urdf_element_points(mf: ModelFile, element: ET.Element, link: str, tag: str) -> np.ndarray | None:
    """Points of one ``<collision>`` or ``<visual>`` in the link frame (None: no usable shape)."""
    from yourdfpy import URDF

    geometry = element.find("geometry")
    if geometry is None or not len(geometry) or geometry[0].tag not in _URDF_SHAPES:
        return None
    shape = geometry[0]
    try:
        parsed = URDF._parse_geometry(geometry)
        origin = URDF._parse_origin(element.find("origin"))
    except KeyError as exc:
        raise ModelError(str(mf.path), f"link '{link}' <{shape.tag}> has no '{exc.args[0]}'") from None
    except (ValueError, TypeError) as exc:
        _check_numbers(mf, element, shape, link, tag)  # names the attribute when it is a number
        raise ModelError(str(mf.path), f"link '{link}' <{tag}>: cannot read its geometry or origin ({exc})") from None
    local = _urdf_shape(mf, parsed, link)
    if local is None:
        return None
    if origin is None:
        return local
    return local @ origin[:3, :3].T + origin[:3, 3]


def _urdf_shape(mf: ModelFile, parsed, link: str) -> np.ndarray | None:
    """Bounding points of a shape yourdfpy parsed, in the shape's frame."""
    if parsed.box is not None:
        size = np.asarray(parsed.box.size, dtype=float).ravel()
        if size.size != 3:
            raise ModelError(str(mf.path), f"link '{link}' <box>: size needs 3 numbers, not {size.size}")
        return _box(size / 2)
    if parsed.cylinder is not None:
        r, h = float(parsed.cylinder.radius), float(parsed.cylinder.length)
        return _box(np.array([r, r, h / 2]))
    if parsed.sphere is not None:
        return _box(np.full(3, float(parsed.sphere.radius)))
    local = mesh_vertices(mf, parsed.mesh.filename or "")
    if local is not None and parsed.mesh.scale is not None:
        scale = np.asarray(parsed.mesh.scale, dtype=float).ravel()
        if scale.size not in (1, 3):
            raise ModelError(str(mf.path), f"link '{link}' <mesh>: scale needs 3 numbers, not {scale.size}")
        local = local * scale
    return local


def _check_numbers(mf: ModelFile, element: ET.Element, shape: ET.Element, link: str, tag: str) -> None:
    """Raise ModelError naming the attribute of a shape or origin that is not a number."""
    for attr in ("size", "radius", "length", "scale"):
        _vector(mf, shape.get(attr), 3, f"link '{link}' <{shape.tag}>")
    origin = element.find("origin")
    if origin is not None:
        for attr in ("xyz", "rpy"):
            _vector(mf, origin.get(attr), 3, f"link '{link}' <{tag}> origin")


# --------------------------------------------------------------------------- meshes


def mesh_vertices(mf: ModelFile, filename: str, base: Path | None = None) -> np.ndarray | None:
    """Vertices of a mesh file (strided when large); None, with a warning, when unreadable.

    ``filename`` resolves through :func:`resolve_mesh` against ``base`` (default the model
    folder). The file is handed to trimesh as bytes, so no other file (an ``.obj``'s material
    library) is read.

    Raises
    ------
    ModelError
        The reference leaves the model folder and the package folders.
    """
    path = resolve_mesh(mf, filename, mf.folder if base is None else base)
    if path is None:
        warnings.warn(f"{mf.path}: mesh '{filename}' not found; tip estimated without it", stacklevel=3)
        return None
    try:
        vertices, _ = read_mesh(path)
    except Exception as exc:  # trimesh raises many kinds for unreadable meshes
        warnings.warn(f"{mf.path}: mesh '{filename}' unreadable ({exc}); ignored", stacklevel=3)
        return None
    if len(vertices) > _MAX_VERTICES:  # the extreme along one direction survives a strided sample
        vertices = vertices[:: len(vertices) // _MAX_VERTICES + 1]
    return vertices


# --------------------------------------------------------------------------- MJCF


def _mjcf_defaults(mf: ModelFile, tag: str = "geom") -> dict[str, dict[str, str]]:
    """Attributes of ``tag`` elements per default class, inherited down the ``<default>`` tree."""
    out: dict[str, dict[str, str]] = {}

    def walk(node: ET.Element, inherited: dict[str, str]) -> None:
        element = node.find(tag)
        attrs = {**inherited, **(element.attrib if element is not None else {})}
        out[node.get("class", "main")] = attrs
        for child in node.findall("default"):
            walk(child, attrs)

    for top in mf.root.findall("default"):
        walk(top, {})
    return out


def _mjcf_mesh_points(mf: ModelFile, geom) -> np.ndarray | None:
    """Points of one compiled mesh geom (``loaders.compiled_geometry.MeshGeom``) in its body frame.

    A mesh read from a file is read here with trimesh (MuJoCo saw only a stand-in) and given
    the asset's ``scale``, ``refpos`` and ``refquat``; an inline mesh's compiled vertices are
    its own.
    """
    from .mujoco import mesh_asset_name

    asset = next((el for a in mf.root.iter("asset") for el in a.findall("mesh")
                  if mesh_asset_name(el) == geom.mesh), None)
    if asset is None or not asset.get("file"):
        local = geom.vertices
    else:
        attrs = {**_mjcf_defaults(mf, "mesh").get(asset.get("class", "main"), {}), **asset.attrib}
        local = mesh_vertices(mf, _mesh_file(mf, attrs["file"]), mf.folder / _mesh_dir(mf))
        if local is None:
            return None
        what = f"mesh '{geom.mesh}'"
        refquat = _vector(mf, attrs.get("refquat", "1 0 0 0"), 4, f"{what} refquat")
        turn = pin.Quaternion(*refquat).normalized().matrix()
        # MuJoCo: v' = scale * (conj(refquat) * (v - refpos)), elementwise scale last.
        local = ((local - _vector(mf, attrs.get("refpos"), 3, f"{what} refpos")) @ turn) \
            * _vector(mf, attrs.get("scale"), 3, f"{what} scale", 1.0)
    rot = pin.Quaternion(*(float(v) for v in geom.quat)).normalized().matrix()
    return local @ rot.T + geom.pos


def _mesh_dir(mf: ModelFile) -> str:
    """The folder MuJoCo reads mesh files from, relative to the model folder."""
    compiler = mf.root.find("compiler")
    if compiler is None:
        return ""
    return compiler.get("meshdir", compiler.get("assetdir", ""))


def _mesh_file(mf: ModelFile, file: str) -> str:
    compiler = mf.root.find("compiler")
    if compiler is not None and compiler.get("strippath", "false").strip().lower() == "true":
        return file.replace("\\", "/").rsplit("/", 1)[-1]
    return file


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
    """Bounding points of an MJCF body's primitive geoms read from the XML, in the body frame.

    The reading used without MuJoCo: geoms placed by ``pos`` and ``quat`` only.
    """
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

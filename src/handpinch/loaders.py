"""Reading hand model files (URDF, xacro, MuJoCo MJCF) into Pinocchio, safely.

Every file is checked in Python before Pinocchio or urdfdom sees it: a model may come from
anyone, so XML with DOCTYPE/ENTITY declarations (entity expansion) is refused, mesh paths must
stay inside the model folder (or a package folder the user named), and limits and mimic
references are validated so that errors name the joint at fault instead of surfacing as C++
text on stderr.
"""

from __future__ import annotations

import os
import re
import tempfile
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import pinocchio as pin

from .errors import ModelError

#: File endings load_hand understands.
MODEL_SUFFIXES = (".urdf", ".xacro", ".xml", ".mjcf")
# Larger model files than this are refused before parsing: hand models are a few MB at most.
_MAX_BYTES = 64 * 2**20
_DECLARATION = re.compile(rb"<!\s*(DOCTYPE|ENTITY)", re.IGNORECASE)


@dataclass
class ModelFile:
    """A parsed, validated model file.

    Attributes
    ----------
    path : the file; kind : ``urdf`` or ``mjcf``; root : its XML tree (includes expanded).
    folder : the model folder meshes must stay in; package_dirs : extra allowed folders.
    couplings : ``joint -> (follows, multiplier, offset)`` the file expresses outside Pinocchio
        (MJCF joint equality constraints).
    """

    path: Path
    kind: str
    root: ET.Element
    folder: Path
    package_dirs: tuple[Path, ...] = ()
    couplings: dict[str, tuple[str, float, float]] = field(default_factory=dict)


def parse_xml_text(data: bytes, where: str) -> ET.Element:
    """Parse XML bytes, refusing DTDs and entities (billion laughs, external entities)."""
    if not data.strip():
        raise ModelError(f"{where}: empty file")
    if b"\x00" in data[:4096]:
        raise ModelError(f"{where}: not an XML text file (binary content)")
    if _DECLARATION.search(data):
        raise ModelError(
            f"{where}: XML DOCTYPE/ENTITY declarations are refused (entity expansion is unsafe)"
        )
    try:
        return ET.fromstring(data)
    except ET.ParseError as exc:
        raise ModelError(f"{where}: malformed XML: {exc}") from None


def read_xml(path: Path) -> ET.Element:
    """Read and parse an XML file safely; ModelError names the file on any problem."""
    if not path.exists():
        raise ModelError(f"{path}: no such file")
    if path.is_dir():
        raise ModelError(f"{path}: is a folder, not a model file")
    if path.stat().st_size > _MAX_BYTES:
        raise ModelError(f"{path}: larger than {_MAX_BYTES // 2**20} MB; refused")
    return parse_xml_text(path.read_bytes(), str(path))


def open_model(path: Path, package_dirs: tuple[str, ...] = (), xacro_args=None) -> ModelFile:
    """Read a ``.urdf``, ``.xacro`` or MJCF file into a validated ModelFile."""
    path = Path(path)
    if not path.exists():
        raise ModelError(f"{path}: no such file (expected one of {', '.join(MODEL_SUFFIXES)})")
    if path.is_dir():
        raise ModelError(f"{path}: is a folder, not a model file")
    dirs = tuple(Path(d).resolve() for d in package_dirs)
    folder = path.resolve().parent
    if path.suffix == ".xacro":
        from .build import render_xacro

        read_xml(path)  # refuse entity tricks before xacro's own parser sees the file
        text = render_xacro(path, xacro_args)
        root = parse_xml_text(text.encode("utf-8"), f"{path} (expanded)")
    elif path.suffix in MODEL_SUFFIXES:
        root = read_xml(path)
    else:
        raise ModelError(f"{path}: unknown model type '{path.suffix}'; use {', '.join(MODEL_SUFFIXES)}")
    if root.tag == "robot":
        model = ModelFile(path, "urdf", root, folder, dirs)
        _check_urdf(model)
    elif root.tag == "mujoco":
        model = ModelFile(path, "mjcf", root, folder, dirs)
        _expand_includes(model, root, folder, depth=0)
        _check_mjcf(model)
        _drop_free_joints(root)
    else:
        raise ModelError(f"{path}: root element <{root.tag}> is neither URDF <robot> nor MJCF <mujoco>")
    return model


def build_model(mf: ModelFile) -> pin.Model:
    """The Pinocchio model of a validated ModelFile (mimic joints on for URDF)."""
    text = ET.tostring(mf.root, encoding="unicode")
    try:
        if mf.kind == "urdf":
            return pin.buildModelFromXML(text, mimic=True)
        # Pinocchio's MJCF reader wants a file; the expanded tree is written next to nothing
        # it could read, since meshes are not needed for kinematics.
        with tempfile.TemporaryDirectory() as tmp:
            target = Path(tmp) / "model.xml"
            target.write_text(text, encoding="utf-8")
            return pin.buildModelFromMJCF(str(target))
    except Exception as exc:  # Pinocchio raises ValueError/RuntimeError with parser text
        reason = str(exc).strip().splitlines()[-1] if str(exc).strip() else type(exc).__name__
        raise ModelError(f"{mf.path}: Pinocchio cannot read this {mf.kind.upper()}: {reason}") from None


# --------------------------------------------------------------------------- URDF checks


def _number(text: str | None, default: float, what: str) -> float:
    if text is None:
        return default
    try:
        return float(text)
    except ValueError:
        raise ModelError(f"{what}: '{text}' is not a number") from None


def _check_urdf(mf: ModelFile) -> None:
    where = str(mf.path)
    joints = {j.get("name") for j in mf.root.iter("joint")}
    links = {link.get("name") for link in mf.root.iter("link")}
    for j in mf.root.iter("joint"):
        name = j.get("name")
        for tag in ("parent", "child"):
            el = j.find(tag)
            if el is not None and el.get("link") not in links:
                raise ModelError(f"{where}: joint '{name}' names a missing {tag} link '{el.get('link')}'")
        limit = j.find("limit")
        if limit is not None and j.get("type") in ("revolute", "prismatic"):
            lo = _number(limit.get("lower"), 0.0, f"{where}: joint '{name}' lower limit")
            hi = _number(limit.get("upper"), 0.0, f"{where}: joint '{name}' upper limit")
            _check_range(where, name, lo, hi)
        mimic = j.find("mimic")
        if mimic is not None and mimic.get("joint") not in joints:
            raise ModelError(
                f"{where}: mimic joint '{name}' follows a missing joint '{mimic.get('joint')}'"
            )
    for mesh in mf.root.iter("mesh"):
        resolve_mesh(mf, mesh.get("filename", ""), mf.folder)


def _check_range(where: str, joint: str, lo: float, hi: float) -> None:
    if not (np.isfinite(lo) and np.isfinite(hi)):
        raise ModelError(f"{where}: joint '{joint}' has a non-finite limit [{lo}, {hi}]")
    if lo > hi:
        raise ModelError(f"{where}: joint '{joint}' has an inverted limit [{lo}, {hi}]")


def resolve_mesh(mf: ModelFile, filename: str, base: Path) -> Path | None:
    """The file a mesh reference names, refused if it leaves the allowed folders.

    ``package://PKG/x`` resolves in the package folders given by the user, then in the model
    folder; relative paths resolve against ``base``. Returns None when the file does not exist
    (meshes only refine tip estimates, so a missing one is not fatal).
    """
    where = str(mf.path)
    if not filename:
        raise ModelError(f"{where}: a <mesh> has no file name")
    allowed = (mf.folder, *mf.package_dirs)
    if filename.startswith("package://"):
        rest = filename[len("package://") :]
        pkg_rest = rest.split("/", 1)[1] if "/" in rest else rest
        candidates = [d / rest for d in mf.package_dirs] + [mf.folder / rest, mf.folder / pkg_rest]
    elif filename.startswith("file://"):
        candidates = [Path(filename[len("file://") :])]
    else:
        candidates = [base / filename]
    for candidate in candidates:
        real = Path(os.path.realpath(candidate))
        if not any(real == a or a in real.parents for a in allowed):
            raise ModelError(
                f"{where}: mesh '{filename}' resolves outside the model folder {mf.folder}; refused "
                "(pass --package-dir to allow another folder)"
            )
        if real.is_file():
            return real
    return None


# --------------------------------------------------------------------------- MJCF checks


def _expand_includes(mf: ModelFile, element: ET.Element, base: Path, depth: int) -> None:
    """Replace each ``<include file=...>`` by the children of the included ``<mujoco>``."""
    if depth > 8:
        raise ModelError(f"{mf.path}: <include> nested deeper than 8 levels")
    for index, child in reversed(list(enumerate(element))):
        if child.tag != "include":
            _expand_includes(mf, child, base, depth)
            continue
        name = child.get("file", "")
        target = Path(os.path.realpath(mf.folder / name))
        if not (mf.folder in target.parents):
            raise ModelError(f"{mf.path}: include '{name}' is outside the model folder; refused")
        if not target.is_file():
            raise ModelError(f"{mf.path}: include '{name}' not found (looked for {target})")
        included = read_xml(target)
        if included.tag != "mujoco":
            raise ModelError(f"{target}: included file's root is <{included.tag}>, not <mujoco>")
        _expand_includes(mf, included, base, depth + 1)
        element.remove(child)
        for k, grand in enumerate(list(included)):
            element.insert(index + k, grand)
    if depth == 0 and element is mf.root:
        _merge_sections(element)


def _merge_sections(root: ET.Element) -> None:
    """Merge repeated top-level sections (two ``<worldbody>`` after includes) into the first."""
    seen: dict[str, ET.Element] = {}
    for child in list(root):
        if child.tag in ("worldbody", "asset", "default", "equality", "tendon", "actuator",
                         "contact", "sensor") and child.tag in seen:
            seen[child.tag].extend(list(child))
            root.remove(child)
        else:
            seen.setdefault(child.tag, child)


def _check_mjcf(mf: ModelFile) -> None:
    where = str(mf.path)
    compiler = mf.root.find("compiler")
    meshdir = ""
    if compiler is not None:
        meshdir = compiler.get("meshdir", compiler.get("assetdir", ""))
    names = set()
    for j in mf.root.iter("joint"):
        if j.get("name"):
            names.add(j.get("name"))
        if j.get("range") is not None:
            values = [_number(v, 0.0, f"{where}: joint '{j.get('name')}' range") for v in j.get("range").split()]
            if len(values) == 2:
                _check_range(where, j.get("name", "?"), *values)
    for mesh in mf.root.iter("mesh"):
        if mesh.get("file"):
            resolve_mesh(mf, mesh.get("file"), mf.folder / meshdir)
    for eq in mf.root.iter("equality"):
        for c in eq.findall("joint"):
            j1, j2 = c.get("joint1"), c.get("joint2")
            for j in (j1, j2):
                if j is not None and j not in names:
                    raise ModelError(f"{where}: equality constraint names a missing joint '{j}'")
            if j2 is None:
                continue  # joint1 locked to a constant: nothing to couple
            coef = [float(v) for v in c.get("polycoef", "0 1 0 0 0").split()] + [0.0] * 5
            if any(abs(v) > 1e-12 for v in coef[2:5]):
                warnings.warn(f"{where}: equality {j1}~{j2} is nonlinear; using its linear part",
                              stacklevel=2)
            mf.couplings[j1] = (j2, coef[1], coef[0])


def _drop_free_joints(root: ET.Element) -> None:
    """Remove free joints: a hand floating in a simulator is a fixed hand for kinematics.

    Done on the XML rather than by locking in Pinocchio, because MJCF models often give a body
    and its joint the same name, which Pinocchio's model reduction cannot tell apart.
    """
    for body in root.iter("body"):
        for child in list(body):
            if child.tag == "freejoint" or (child.tag == "joint" and child.get("type") == "free"):
                body.remove(child)


# --------------------------------------------------------------------------- link geometry


def distal_points(model: pin.Model, mf: ModelFile | None, joint_id: int) -> np.ndarray | None:
    """Points of the geometry of the links moved by a joint, in that joint's frame.

    Collision geometry is used when a link has any, else visual geometry. URDF boxes, cylinders,
    spheres and meshes (read with trimesh) count; MJCF primitives count but MJCF meshes do not
    (MuJoCo re-centres them at compile time). None when nothing is known.
    """
    if mf is None:
        return None
    out = []
    for frame in model.frames:
        if frame.parentJoint != joint_id or frame.type != pin.BODY:
            continue
        local = _urdf_link_points(mf, frame.name) if mf.kind == "urdf" else _mjcf_body_points(mf, frame.name)
        if local is not None and len(local):
            out.append(local @ frame.placement.rotation.T + frame.placement.translation)
    return np.concatenate(out) if out else None


def _box(half: np.ndarray) -> np.ndarray:
    signs = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)], float)
    return signs * half


def _floats(text: str | None, n: int, default: float = 0.0) -> np.ndarray:
    values = [float(v) for v in (text or "").split()]
    return np.array((values + [default] * n)[:n], dtype=float)


def _urdf_link_points(mf: ModelFile, link_name: str) -> np.ndarray | None:
    link = next((lk for lk in mf.root.iter("link") if lk.get("name") == link_name), None)
    if link is None:
        return None
    for tag in ("collision", "visual"):
        pts = []
        for el in link.findall(tag):
            geom = el.find("geometry")
            if geom is None or not len(geom):
                continue
            shape = geom[0]
            local = None
            if shape.tag == "box":
                local = _box(_floats(shape.get("size"), 3) / 2)
            elif shape.tag == "cylinder":
                r, h = float(shape.get("radius", 0)), float(shape.get("length", 0))
                local = _box(np.array([r, r, h / 2]))
            elif shape.tag == "sphere":
                local = _box(np.full(3, float(shape.get("radius", 0))))
            elif shape.tag == "mesh":
                local = _mesh_vertices(mf, shape.get("filename", ""))
                if local is not None:
                    local = local * _floats(shape.get("scale"), 3, 1.0) if shape.get("scale") else local
            if local is None:
                continue
            origin = el.find("origin")
            xyz = _floats(origin.get("xyz") if origin is not None else None, 3)
            rpy = _floats(origin.get("rpy") if origin is not None else None, 3)
            pts.append(local @ pin.rpy.rpyToMatrix(*rpy).T + xyz)
        if pts:
            return np.concatenate(pts)
    return None


def _mesh_vertices(mf: ModelFile, filename: str) -> np.ndarray | None:
    path = resolve_mesh(mf, filename, mf.folder)
    if path is None:
        warnings.warn(f"{mf.path}: mesh '{filename}' not found; tip estimated without it", stacklevel=3)
        return None
    try:
        import trimesh

        mesh = trimesh.load(str(path), force="mesh", process=False)
        vertices = np.asarray(mesh.vertices, dtype=float)
    except Exception as exc:  # trimesh raises many kinds for unreadable meshes
        warnings.warn(f"{mf.path}: mesh '{filename}' unreadable ({exc}); ignored", stacklevel=3)
        return None
    if len(vertices) > 20000:  # the extreme along one direction survives a strided sample well
        vertices = vertices[:: len(vertices) // 20000 + 1]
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


def _mjcf_body_points(mf: ModelFile, body_name: str) -> np.ndarray | None:
    parents = {c: p for p in mf.root.iter() for c in p}
    body = next((b for b in mf.root.iter("body") if b.get("name") == body_name), None)
    if body is None:
        return None
    defaults = _mjcf_defaults(mf)
    childclass, node = None, body
    while node is not None and childclass is None:
        childclass = node.get("childclass")
        node = parents.get(node)
    pts = []
    for geom in body.findall("geom"):
        attrs = {**defaults.get("main", {}), **defaults.get(geom.get("class", childclass or "main"), {}),
                 **geom.attrib}
        kind, size = attrs.get("type", "sphere"), _floats(attrs.get("size"), 3)
        if kind == "box":
            local = _box(size)
        elif kind in ("capsule", "cylinder"):
            if attrs.get("fromto"):
                ends = _floats(attrs["fromto"], 6).reshape(2, 3)
                pts.append(np.concatenate([ends + d for d in _box(np.full(3, size[0]))]))
                continue
            local = _box(np.array([size[0], size[0], size[1] + (size[0] if kind == "capsule" else 0)]))
        elif kind in ("sphere", "ellipsoid"):
            local = _box(size if kind == "ellipsoid" else np.full(3, size[0]))
        else:
            continue
        quat = _floats(attrs.get("quat"), 4) if attrs.get("quat") else np.array([1.0, 0, 0, 0])
        rot = pin.Quaternion(quat[0], quat[1], quat[2], quat[3]).normalized().matrix()
        pts.append(local @ rot.T + _floats(attrs.get("pos"), 3))
    return np.concatenate(pts) if pts else None

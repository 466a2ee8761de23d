"""The ``<visual>`` elements of a checked URDF (xacro expanded), as shapes to draw per link."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np
import pinocchio as pin

from ..errors import ModelError
from ..loaders.meshes import read_mesh, resolve_mesh
from ..loaders.modelfile import ModelFile
from .visual_shapes import DEFAULT_RGBA, Skipped, Visual, bvh, coal_module


def urdf_visuals(mf: ModelFile, skipped: Skipped) -> list[Visual]:
    """Every link's visuals, named ``<link>_<k>`` as Pinocchio names them (k counts the link's
    ``<visual>`` elements). What cannot be read is counted in ``skipped``."""
    named = _named_colours(mf.root)
    out = []
    for link in mf.root.iter("link"):
        name = link.get("name", "")
        for k, element in enumerate(link.findall("visual")):
            label = f"{name}_{k}"
            try:
                visual = _visual(mf, element, name, label, named)
            except Exception as exc:  # trimesh and its loaders raise many kinds for bad files
                skipped.add(_file_of(element) or label, _reason(exc))
                continue
            if visual is not None:
                out.append(visual)
    return out


def _reason(exc: Exception) -> str:
    if isinstance(exc, ModelError):
        return exc.message
    return str(exc).splitlines()[0] if str(exc).strip() else type(exc).__name__


def _file_of(element: ET.Element) -> str:
    mesh = element.find("geometry/mesh")
    return "" if mesh is None else mesh.get("filename", "")


def _visual(mf: ModelFile, element: ET.Element, link: str, label: str,
            named: dict[str, np.ndarray]) -> Visual | None:
    """One ``<visual>``; None when it has no shape to draw. Raises when it cannot be read."""
    from yourdfpy import URDF

    geometry = element.find("geometry")
    if geometry is None or not len(geometry):
        return None
    parsed = URDF._parse_geometry(geometry)
    origin = URDF._parse_origin(element.find("origin"))
    placement = pin.SE3.Identity() if origin is None else pin.SE3(np.asarray(origin, dtype=float))
    shape = _shape(mf, parsed)
    if shape is None:
        return None
    return Visual(link, label, placement, shape, _colour(element.find("material"), named))


def _shape(mf: ModelFile, parsed):
    coal = coal_module()
    if parsed.box is not None:
        size = np.asarray(parsed.box.size, dtype=float).ravel()
        if size.size != 3:
            raise ValueError(f"box size needs 3 numbers, not {size.size}")
        return coal.Box(*size)
    if parsed.cylinder is not None:
        return coal.Cylinder(float(parsed.cylinder.radius), float(parsed.cylinder.length))
    if parsed.sphere is not None:
        return coal.Sphere(float(parsed.sphere.radius))
    if parsed.mesh is None:
        return None
    filename = parsed.mesh.filename or ""
    path = resolve_mesh(mf, filename, mf.folder)
    if path is None:
        raise ValueError("not found")
    vertices, faces = read_mesh(path)
    scale = None if parsed.mesh.scale is None else np.asarray(parsed.mesh.scale, dtype=float).ravel()
    if scale is not None and scale.size not in (1, 3):
        raise ValueError(f"mesh scale needs 3 numbers, not {scale.size}")
    return bvh(vertices, faces, scale)


def _rgba(element: ET.Element | None) -> np.ndarray | None:
    """The ``<color rgba>`` inside a ``<material>``; None when absent or not 4 numbers."""
    color = None if element is None else element.find("color")
    if color is None:
        return None
    try:
        values = np.array([float(v) for v in (color.get("rgba") or "").split()])
    except ValueError:
        return None
    return values.clip(0.0, 1.0) if values.size == 4 and np.isfinite(values).all() else None


def _named_colours(root: ET.Element) -> dict[str, np.ndarray]:
    """Colours of the materials named at the top of the file (a visual may refer to them)."""
    out = {}
    for material in root.findall("material"):
        rgba = _rgba(material)
        if rgba is not None and material.get("name"):
            out[material.get("name", "")] = rgba
    return out


def _colour(material: ET.Element | None, named: dict[str, np.ndarray]) -> np.ndarray:
    """A visual's colour: its material's own ``rgba``, else the named material's, else grey."""
    own = _rgba(material)
    if own is not None:
        return own
    if material is not None and material.get("name") in named:
        return named[material.get("name", "")]
    return DEFAULT_RGBA

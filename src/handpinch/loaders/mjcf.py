"""MuJoCo MJCF files: includes, checks, free joints and joint equality couplings.

Pinocchio's MJCF reader follows ``<include>`` itself, from anywhere; here includes are expanded
in Python first, each one read with the same safety checks and kept inside the model folder.
"""

from __future__ import annotations

import os
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

from ..errors import ModelError
from .meshes import resolve_mesh
from .modelfile import ModelFile
from .validate import check_mjcf_names, check_numbers
from .xmlsafe import check_range, number, numbers, read_xml

# Deeper include nesting than this is refused (a file including itself would never end).
MAX_INCLUDE_DEPTH = 8
# Top-level sections that may appear once per included file and are merged into one.
_SECTIONS = ("worldbody", "asset", "default", "equality", "tendon", "actuator", "contact", "sensor")


def expand_includes(mf: ModelFile, element: ET.Element, depth: int = 0) -> None:
    """Replace each ``<include file=...>`` by the children of the included ``<mujoco>``."""
    if depth > MAX_INCLUDE_DEPTH:
        raise ModelError(mf.path, f"<include> nested deeper than {MAX_INCLUDE_DEPTH} levels")
    for index, child in reversed(list(enumerate(element))):
        if child.tag != "include":
            expand_includes(mf, child, depth)
            continue
        name = child.get("file", "")
        if not name:
            raise ModelError(mf.path, "an <include> has no file name")
        target = Path(os.path.realpath(mf.folder / name))
        if mf.folder not in target.parents:
            raise ModelError(mf.path, f"include '{name}' is outside the model folder; refused")
        if not target.is_file():
            raise ModelError(mf.path, f"include '{name}' not found (looked for {target})")
        included = read_xml(target)
        if included.tag != "mujoco":
            raise ModelError(target, f"included file's root is <{included.tag}>, not <mujoco>")
        expand_includes(mf, included, depth + 1)
        element.remove(child)
        for k, grand in enumerate(list(included)):
            element.insert(index + k, grand)
    if depth == 0 and element is mf.root:
        _merge_sections(element)


def _merge_sections(root: ET.Element) -> None:
    """Merge repeated top-level sections (two ``<worldbody>`` after includes) into the first."""
    seen: dict[str, ET.Element] = {}
    for child in list(root):
        if child.tag in _SECTIONS and child.tag in seen:
            seen[child.tag].extend(list(child))
            root.remove(child)
        else:
            seen.setdefault(child.tag, child)


def check_mjcf(mf: ModelFile) -> None:
    """Refuse bad joint ranges and unsafe meshes; record equality couplings in ``mf.couplings``."""
    where = str(mf.path)
    check_numbers(mf.root, "mjcf", where)
    check_mjcf_names(mf.root, where)
    compiler = mf.root.find("compiler")
    meshdir = ""
    if compiler is not None:
        meshdir = compiler.get("meshdir", compiler.get("assetdir", ""))
    for j in mf.root.iter("joint"):
        name, text = j.get("name") or "?", j.get("range")
        if text is not None:
            values = [number(v, 0.0, where, f"joint '{name}' range", joint=name) for v in text.split()]
            if len(values) == 2:
                check_range(where, name, values[0], values[1])
    for mesh in mf.root.iter("mesh"):
        filename = mesh.get("file")
        if filename:
            resolve_mesh(mf, filename, mf.folder / meshdir)
    mf.couplings.update(equality_couplings(mf))


def equality_couplings(mf: ModelFile) -> dict[str, tuple[str, float, float]]:
    """``joint1 -> (joint2, c1, c0)`` for each joint equality ``joint1 = c0 + c1 joint2 + ...``.

    Only the linear part of a polynomial coupling is kept (with a warning); an equality that
    locks ``joint1`` to a constant couples nothing.
    """
    where = str(mf.path)
    names = {j.get("name") for j in mf.root.iter("joint") if j.get("name")}
    out: dict[str, tuple[str, float, float]] = {}
    for eq in mf.root.iter("equality"):
        for c in eq.findall("joint"):
            j1, j2 = c.get("joint1"), c.get("joint2")
            for j in (j1, j2):
                if j is not None and j not in names:
                    raise ModelError(where, f"equality constraint names a missing joint '{j}'", joint=j)
            if j1 is None or j2 is None:
                continue  # joint1 locked to a constant: nothing to couple
            coef = numbers(c.get("polycoef", "0 1 0 0 0"), 5, where, f"equality {j1}~{j2} polycoef")
            if any(abs(v) > 1e-12 for v in coef[2:5]):
                warnings.warn(f"{where}: equality {j1}~{j2} is nonlinear; using its linear part",
                              stacklevel=3)
            out[j1] = (j2, coef[1], coef[0])
    return out


def drop_free_joints(root: ET.Element) -> None:
    """Remove free joints: a hand floating in a simulator is a fixed hand for kinematics.

    Done on the XML rather than by locking in Pinocchio, because MJCF models often give a body
    and its joint the same name, which Pinocchio's model reduction cannot tell apart.
    """
    for body in root.iter("body"):
        for child in list(body):
            if child.tag == "freejoint" or (child.tag == "joint" and child.get("type") == "free"):
                body.remove(child)

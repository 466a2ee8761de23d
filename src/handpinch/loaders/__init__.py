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

from ..errors import ModelError, NotFoundError, SpecError
from .capture import capture_stderr, first_message
from .validate import check_mjcf_names, check_numbers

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
        raise ModelError(where, "empty file")
    if b"\x00" in data[:4096]:
        raise ModelError(where, "not an XML text file (binary content)")
    if _DECLARATION.search(data):
        raise ModelError(where, "XML DOCTYPE/ENTITY declarations are refused (entity expansion is unsafe)"
        )
    try:
        return ET.fromstring(data)
    except ET.ParseError as exc:
        raise ModelError(where, f"malformed XML: {exc}") from None


def read_xml(path: Path) -> ET.Element:
    """Read and parse an XML file safely; ModelError names the file on any problem."""
    if not path.exists():
        raise ModelError(path, "no such file")
    if path.is_dir():
        raise ModelError(path, "is a folder, not a model file")
    if path.stat().st_size > _MAX_BYTES:
        raise ModelError(path, f"larger than {_MAX_BYTES // 2**20} MB; refused")
    return parse_xml_text(path.read_bytes(), str(path))


def open_model(path: Path, package_dirs: tuple[str, ...] = (), xacro_args=None) -> ModelFile:
    """Read a ``.urdf``, ``.xacro`` or MJCF file into a validated ModelFile."""
    path = Path(path)
    if not path.exists():
        raise ModelError(path, f"no such file (expected one of {', '.join(MODEL_SUFFIXES)})")
    if path.is_dir():
        raise ModelError(path, "is a folder, not a model file")
    dirs = tuple(Path(d).resolve() for d in package_dirs)
    folder = path.resolve().parent
    if path.suffix == ".xacro":
        from ..build import render_xacro

        read_xml(path)  # refuse entity tricks before xacro's own parser sees the file
        text = render_xacro(path, xacro_args)
        root = parse_xml_text(text.encode("utf-8"), f"{path} (expanded)")
    elif path.suffix in MODEL_SUFFIXES:
        root = read_xml(path)
    else:
        raise ModelError(path, f"unknown model type '{path.suffix}'; use {', '.join(MODEL_SUFFIXES)}")
    if root.tag == "robot":
        model = ModelFile(path, "urdf", root, folder, dirs)
        _check_urdf(model)
    elif root.tag == "mujoco":
        model = ModelFile(path, "mjcf", root, folder, dirs)
        _expand_includes(model, root, folder, depth=0)
        _check_mjcf(model)
        _drop_free_joints(root)
    else:
        raise ModelError(path, f"root element <{root.tag}> is neither URDF <robot> nor MJCF <mujoco>")
    return model


def build_model(mf: ModelFile) -> pin.Model:
    """The Pinocchio model of a validated ModelFile (mimic joints on for URDF).

    Nothing the C++ parsers print reaches the terminal: when the model cannot be built, their
    first error is the ModelError's reason; when it is built despite complaints (a visual
    with no shape), the first complaint becomes one warning.
    """
    text = ET.tostring(mf.root, encoding="unicode")
    try:
        # urdfdom prints the actual reason on descriptor 2 and raises a generic exception;
        # Pinocchio's MJCF reader prints warnings on descriptor 1.
        with capture_stderr(stdout=True) as err:
            if mf.kind == "urdf":
                model = pin.buildModelFromXML(text, mimic=True)
            else:
                # Pinocchio's MJCF reader wants a file; the expanded tree is written next to
                # nothing it could read, since meshes are not needed for kinematics.
                with tempfile.TemporaryDirectory() as tmp:
                    target = Path(tmp) / "model.xml"
                    target.write_text(text, encoding="utf-8")
                    model = pin.buildModelFromMJCF(str(target))
    except Exception as exc:  # Pinocchio raises ValueError/RuntimeError with parser text
        reason = first_message(err.text, level="Error:") or first_message(str(exc)) or type(exc).__name__
        raise ModelError(mf.path, f"Pinocchio cannot read this {mf.kind.upper()}: {reason}") from None
    if first_message(err.text):
        warnings.warn(f"{mf.path}: the {mf.kind.upper()} parser reported (the model loaded anyway): "
                      f"{first_message(err.text)}", stacklevel=2)
    return model


# --------------------------------------------------------------------------- URDF checks


def _number(text: str | None, default: float, what: str) -> float:
    if text is None:
        return default
    try:
        return float(text)
    except ValueError:
        raise ModelError(what, f"'{text}' is not a number") from None


def _check_urdf(mf: ModelFile) -> None:
    where = str(mf.path)
    check_numbers(mf.root, "urdf", where)
    joints = {j.get("name") for j in mf.root.iter("joint")}
    links = {link.get("name") for link in mf.root.iter("link")}
    for j in mf.root.iter("joint"):
        name = j.get("name")
        for tag in ("parent", "child"):
            el = j.find(tag)
            if el is not None and el.get("link") is None:
                raise ModelError(where, f"joint '{name}' has a <{tag}> without a link name", joint=name)
            if el is not None and el.get("link") not in links:
                raise ModelError(where, f"joint '{name}' names a missing {tag} link '{el.get('link')}'")
        limit = j.find("limit")
        if limit is not None and j.get("type") in ("revolute", "prismatic"):
            lo = _number(limit.get("lower"), 0.0, f"{where}: joint '{name}' lower limit")
            hi = _number(limit.get("upper"), 0.0, f"{where}: joint '{name}' upper limit")
            _check_range(where, name, lo, hi)
        mimic = j.find("mimic")
        if mimic is not None and mimic.get("joint") not in joints:
            raise ModelError(where, f"mimic joint '{name}' follows a missing joint '{mimic.get('joint')}'"
            )
    for mesh in mf.root.iter("mesh"):
        resolve_mesh(mf, mesh.get("filename", ""), mf.folder)


def _check_range(where: str, joint: str, lo: float, hi: float) -> None:
    if not (np.isfinite(lo) and np.isfinite(hi)):
        raise ModelError(where, f"joint '{joint}' has a non-finite limit [{lo}, {hi}]")
    if lo > hi:
        raise ModelError(where, f"joint '{joint}' has an inverted limit [{lo}, {hi}]")


def resolve_mesh(mf: ModelFile, filename: str, base: Path) -> Path | None:
    """The file a mesh reference names, refused if it leaves the allowed folders.

    ``package://PKG/x`` resolves in the package folders given by the user, then in the model
    folder; relative paths resolve against ``base``. Returns None when the file does not exist
    (meshes only refine tip estimates, so a missing one is not fatal).
    """
    where = str(mf.path)
    if not filename:
        raise ModelError(where, "a <mesh> has no file name")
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
            raise ModelError(where, f"mesh '{filename}' resolves outside the model folder {mf.folder}; refused "
                "(pass --package-dir to allow another folder)"
            )
        if real.is_file():
            return real
    return None


# --------------------------------------------------------------------------- MJCF checks


def _expand_includes(mf: ModelFile, element: ET.Element, base: Path, depth: int) -> None:
    """Replace each ``<include file=...>`` by the children of the included ``<mujoco>``."""
    if depth > 8:
        raise ModelError(mf.path, "<include> nested deeper than 8 levels")
    for index, child in reversed(list(enumerate(element))):
        if child.tag != "include":
            _expand_includes(mf, child, base, depth)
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
    check_numbers(mf.root, "mjcf", where)
    check_mjcf_names(mf.root, where)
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
                    raise ModelError(where, f"equality constraint names a missing joint '{j}'")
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


# --------------------------------------------------------------------------- model edits


def apply_couplings(
    model: pin.Model, couplings: dict[str, tuple[str, float, float]], where: str
) -> pin.Model:
    """Turn ``joint follows other`` relations into Pinocchio mimic joints.

    Pinocchio needs the followed joint to come first in the model; a relation written the
    other way round (MJCF ``joint1`` proximal to ``joint2``) is inverted, which describes the
    same motions with the distal joint following.
    """
    names = [model.names[j] for j in range(1, model.njoints)]
    for joint, (follows, multiplier, offset) in couplings.items():
        for name in (joint, follows):
            if not model.existJointName(name):
                raise NotFoundError("joint", name, names, where=f"{where} (coupling of '{joint}')")
        dep, ind = model.getJointId(joint), model.getJointId(follows)
        for jid in (dep, ind):
            if model.joints[jid].nq != 1 or model.joints[jid].nv != 1:
                raise SpecError(where, None, f"coupling '{joint}' follows '{follows}': "
                                f"'{model.names[jid]}' is not an independent 1-DoF joint")
        if ind > dep:
            if abs(multiplier) < 1e-12:
                raise SpecError(where, None, f"coupling of '{joint}' has multiplier 0 and cannot be "
                                "expressed (it follows a joint further down the model)")
            dep, ind, multiplier, offset = ind, dep, 1.0 / multiplier, -offset / multiplier
        try:
            model = pin.transformJointIntoMimic(model, ind, dep, float(multiplier), float(offset))
        except Exception as exc:  # Pinocchio's own checks, e.g. mismatched joint types
            raise SpecError(where, None, f"cannot couple '{joint}' to '{follows}': {exc}") from None
    return model


def lock_outside(model: pin.Model, root: str | None, where: str) -> pin.Model:
    """Lock multi-DoF joints (free, spherical, planar) and, given ``root``, every joint that
    does not move the root link's subtree, at their neutral values."""
    keep_below = None
    if root is not None:
        bodies = [f.name for f in model.frames if f.type == pin.BODY]
        if root not in bodies:
            raise NotFoundError("link", root, bodies, where=f"{where} (root)")
        keep_below = model.frames[model.getFrameId(root, pin.BODY)].parentJoint
    lock = []
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        multi = joint.nv > 1 or joint.nq > 2
        outside = keep_below is not None and (jid == keep_below or keep_below not in model.supports[jid])
        if multi or outside:
            lock.append(jid)
    if not lock:
        return model
    try:
        return pin.buildReducedModel(model, lock, pin.neutral(model))
    except Exception as exc:  # a locked joint still mimicked by a kept one, for instance
        raise ModelError(where, f"cannot lock the joints outside the hand: {exc}") from None

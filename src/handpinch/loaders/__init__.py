"""Reading hand model files (URDF, xacro, MuJoCo MJCF) into Pinocchio, safely.

Every file is checked in Python before Pinocchio or urdfdom sees it: a model may come from
anyone, so XML with DOCTYPE/ENTITY declarations is refused (``xmlsafe``), mesh paths must stay
inside the model folder or a package folder the user named (``meshes``), and limits and mimic
references are validated (``urdf``, ``mjcf``) so that errors name the joint at fault instead of
surfacing as C++ text on stderr. ``edits`` changes the built model (couplings, ``--root``);
``geometry`` reads link extents for tip estimates.
"""

from __future__ import annotations

import tempfile
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import pinocchio as pin

from ..errors import ModelError
from ..paper import CASES
from .capture import capture_stderr, first_message
from .edits import apply_couplings, lock_outside
from .geometry import distal_points
from .meshes import resolve_mesh
from .mjcf import check_mjcf, drop_free_joints, expand_includes
from .modelfile import MODEL_SUFFIXES, ModelFile
from .packages import PackageIndex
from .urdf import check_urdf
from .xmlsafe import parse_xml_text, read_xml

__all__ = [
    "MODEL_SUFFIXES",
    "ModelFile",
    "apply_couplings",
    "build_model",
    "distal_points",
    "lock_outside",
    "open_model",
    "parse_xml_text",
    "read_xml",
    "resolve_mesh",
]


def open_model(path: Path, package_dirs: tuple[str, ...] = (), xacro_args=None) -> ModelFile:
    """Read a ``.urdf``, ``.xacro`` or MJCF file into a validated ModelFile.

    Raises
    ------
    ModelError
        The file is missing, of an unknown type, unsafe or malformed; the message names it.
    """
    path = Path(path)
    if not path.exists():
        # A bare word is more likely a mistyped case name than a file without a suffix.
        cases = f", or a paper case: {', '.join(CASES)}" if not path.suffix else ""
        raise ModelError(path, f"no such file (expected one of {', '.join(MODEL_SUFFIXES)}{cases})")
    if path.is_dir():
        raise ModelError(path, "is a folder, not a model file")
    packages = PackageIndex(package_dirs, model=path)
    root = _read_root(path, xacro_args, packages)
    mf = ModelFile(path, "", root, path.resolve().parent, tuple(Path(d).resolve() for d in package_dirs),
                   packages=packages)
    if root.tag == "robot":
        mf.kind = "urdf"
        check_urdf(mf)
    elif root.tag == "mujoco":
        mf.kind = "mjcf"
        expand_includes(mf, root)
        check_mjcf(mf)
        drop_free_joints(root)
    else:
        raise ModelError(path, f"root element <{root.tag}> is neither URDF <robot> nor MJCF <mujoco>")
    return mf


def _read_root(path: Path, xacro_args, packages: PackageIndex) -> ET.Element:
    """The XML tree of a model file, xacro expanded (``$(find PKG)`` through ``packages``)."""
    if path.suffix == ".xacro":
        from ..build import render_xacro

        read_xml(path)  # refuse entity tricks before xacro's own parser sees the file
        text = render_xacro(path, xacro_args, packages=packages)
        return parse_xml_text(text.encode("utf-8"), f"{path} (expanded)")
    if path.suffix in MODEL_SUFFIXES:
        return read_xml(path)
    raise ModelError(path, f"unknown model type '{path.suffix}'; use {', '.join(MODEL_SUFFIXES)}")


def build_model(mf: ModelFile) -> pin.Model:
    """The Pinocchio model of a validated ModelFile (mimic joints on for URDF).

    Nothing the C++ parsers print reaches the terminal: when the model cannot be built, their
    first error is the ModelError's reason; when it is built despite complaints (a visual
    with no shape), the first complaint becomes one warning.

    Raises
    ------
    ModelError
        The (already validated) file cannot be built; the parser's first real message is kept.
    """
    if mf.kind == "mjcf":  # MuJoCo's compiler is the authority on MJCF (docs/architecture.md)
        from . import mujoco as compiled

        if compiled.available():
            return compiled.build_model(mf)
        compiled.prepare_for_pinocchio(mf)
    text = ET.tostring(mf.root, encoding="unicode")
    try:
        # urdfdom prints the actual reason on descriptor 2 and raises a generic exception;
        # Pinocchio's MJCF reader prints warnings on descriptor 1.
        with capture_stderr(stdout=True) as err:
            if mf.kind == "urdf":
                model = pin.buildModelFromXML(text, mimic=True)
            else:
                # Pinocchio's MJCF reader wants a file; meshes are not needed for kinematics.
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

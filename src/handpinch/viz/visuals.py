"""The hand's visual geometry, link by link, as a Pinocchio GeometryModel for the meshcat bridge.

The geometry is read from the checked model file (``loaders.open_model``), not rebuilt by
Pinocchio's own parsers: one missing mesh would make those drop the whole hand, they cannot
see ROS packages found through handpinch's package index, and their MJCF reader does not match
a model built from MuJoCo's compiled model.

URDF/xacro: every ``<visual>`` of every link (box, cylinder, sphere, mesh with its scale), at
its origin, coloured by its material's ``rgba`` (inline or named at the top of the file). Mesh
files resolve only through :func:`handpinch.loaders.resolve_mesh` (the model folder, the
package folders) and are read by trimesh from their bytes.

MJCF: MuJoCo's compiled geoms (``viz.visuals_mjcf``).

Each visual becomes one GeometryObject attached to its link's frame in ``hand.model``, so
:class:`pinocchio.visualize.MeshcatVisualizer` poses it as it poses any visual model. A visual
that cannot be read (missing or unreadable mesh, a mesh outside the allowed folders) is left
out; one warning says how many and names the first.
"""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from pathlib import Path

import numpy as np
import pinocchio as pin

from ..errors import ModelError
from ..hand import Hand
from ..loaders.capture import capture_stderr, first_message
from .visual_shapes import Skipped, Visual
from .visuals_mjcf import mjcf_visuals
from .visuals_urdf import urdf_visuals


def visual_model(hand: Hand, xacro_args: Mapping[str, str]) -> pin.GeometryModel | None:
    """The hand's visual GeometryModel, one object per visual, or None (with a warning).

    None when the hand has no source file or the file can no longer be read; visuals that
    cannot be read are left out with one warning.
    """
    if hand.source is None:
        return None
    from ..loaders import mujoco as compiled

    src = Path(hand.source)
    if src.suffix in (".xml", ".mjcf") and not compiled.available():
        return _pinocchio_mjcf(hand, src)
    skipped = Skipped()
    try:
        with warnings.catch_warnings():
            # What the parsers and MuJoCo report about the file was said when the hand loaded.
            warnings.simplefilter("ignore")
            visuals = _read_visuals(src, tuple(hand.package_dirs), dict(xacro_args or {}), skipped)
    except ModelError as exc:
        warnings.warn(f"{exc}; visual geometry not shown", stacklevel=3)
        return None
    geometry = assemble(hand.model, visuals, skipped)
    skipped.warn(src)
    return geometry


def _read_visuals(src: Path, package_dirs: tuple[str, ...], xacro_args: dict[str, str],
                  skipped: Skipped) -> list[Visual]:
    """The visuals of a model file (ModelError when the file can no longer be read)."""
    from ..loaders import build_model, open_model

    mf = open_model(src, package_dirs, xacro_args)
    if mf.kind == "urdf":
        build_model(mf)  # a file changed since loading must still be a model (cheap for URDF)
        return urdf_visuals(mf, skipped)
    return mjcf_visuals(mf, skipped)  # MuJoCo compiles it: that is the check


def assemble(model: pin.Model, visuals: list[Visual], skipped: Skipped) -> pin.GeometryModel:
    """A GeometryModel with each visual attached to its link's BODY frame in ``model``.

    A visual of a link the model lacks is counted in ``skipped``.
    """
    geometry = pin.GeometryModel()
    for v in visuals:
        if not model.existFrame(v.link, pin.BODY):
            skipped.add(v.name, f"no frame '{v.link}' in the model")
            continue
        fid = model.getFrameId(v.link, pin.BODY)
        frame = model.frames[fid]
        obj = pin.GeometryObject(v.name, frame.parentJoint, fid, frame.placement * v.placement, v.shape)
        obj.meshColor = np.asarray(v.rgba, dtype=float)
        geometry.addGeometryObject(obj)
    return geometry


def _pinocchio_mjcf(hand: Hand, src: Path) -> pin.GeometryModel | None:
    """Pinocchio's own MJCF geometry, for a model Pinocchio built (MuJoCo not installed)."""
    try:
        with capture_stderr(stdout=True) as err:
            return pin.buildGeomFromMJCF(hand.model, str(src), pin.GeometryType.VISUAL)
    except Exception as exc:  # Pinocchio raises ValueError/RuntimeError with its parser's text
        reason = first_message(err.text, level="Error:") or first_message(str(exc)) or type(exc).__name__
        warnings.warn(f"{src}: visual geometry not shown ({reason})", stacklevel=4)
        return None


def visual_corners(model: pin.Model, geometry: pin.GeometryModel, q: np.ndarray) -> np.ndarray:
    """(8 n, 3) corners of each visual's bounding box at ``q``, in the model's world frame,
    so the camera can fit what is drawn (meshes reach beyond the link frames)."""
    data, gdata = model.createData(), pin.GeometryData(geometry)
    pin.forwardKinematics(model, data, q)
    pin.updateGeometryPlacements(model, data, geometry, gdata)
    signs = np.array([[sx, sy, sz] for sx in (0, 1) for sy in (0, 1) for sz in (0, 1)], float)
    out = [np.zeros((0, 3))]
    for k, obj in enumerate(geometry.geometryObjects):
        obj.geometry.computeLocalAABB()
        lo, hi = np.asarray(obj.geometry.aabb_local.min_), np.asarray(obj.geometry.aabb_local.max_)
        corners = lo + signs * (hi - lo)
        out.append(corners @ gdata.oMg[k].rotation.T + gdata.oMg[k].translation)
    return np.concatenate(out)

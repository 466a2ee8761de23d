"""What the hand's visuals are made of: shapes per link, meshes read by trimesh, the skip count."""

from __future__ import annotations

import importlib
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

#: Colour of a visual without one (Pinocchio's default).
DEFAULT_RGBA = np.array([0.9, 0.9, 0.9, 1.0])


@dataclass
class Skipped:
    """Visuals left out of the drawing: how many, and the first one's file and reason."""

    count: int = 0
    first: str = ""

    def add(self, filename: str, reason: str) -> None:
        if not self.count:
            self.first = f"'{filename}' ({reason})"
        self.count += 1

    def warn(self, where: Path) -> None:
        if self.count:
            noun = "visual" if self.count == 1 else "visuals"
            warnings.warn(f"{where}: {self.count} {noun} not drawn, first {self.first}", stacklevel=4)


@dataclass(frozen=True)
class Visual:
    """One shape to draw, in the frame of a link (URDF) or body (MJCF).

    Attributes
    ----------
    link : the link or body it belongs to; name : its unique name in the scene.
    placement : its placement in the link frame; shape : a coal shape or BVH mesh.
    rgba : its colour, 4 numbers in [0, 1].
    """

    link: str
    name: str
    placement: pin.SE3
    shape: object
    rgba: np.ndarray


def coal_module():
    """Pinocchio's collision library (``coal``, installed with Pinocchio), which holds the shapes."""
    return importlib.import_module("coal")


def bvh(vertices: np.ndarray, faces: np.ndarray, scale=None):
    """A coal triangle mesh the meshcat bridge draws, its vertices scaled by ``scale`` (one
    number or three). A mirroring scale (negative product) turns the triangles inside out, so
    their order is reversed to keep the outside facing out."""
    coal = coal_module()
    if scale is not None:
        factors = np.broadcast_to(np.asarray(scale, dtype=float).ravel(), (3,))
        vertices = vertices * factors
        if np.prod(factors) < 0:
            faces = faces[:, ::-1]
    mesh = coal.BVHModelOBBRSS()
    mesh.beginModel(len(faces), len(vertices))
    mesh.addVertices(np.ascontiguousarray(vertices, dtype=np.float64))
    mesh.addTriangles(np.ascontiguousarray(faces, dtype=np.int64))
    mesh.endModel()
    return mesh

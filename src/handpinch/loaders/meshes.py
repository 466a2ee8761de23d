"""Where mesh references point, refused when they leave the folders the user allowed, and
reading the mesh files they name (tips from geometry, the viewer's visuals)."""

from __future__ import annotations

import io
import os
from pathlib import Path

import numpy as np

from ..errors import ModelError
from .modelfile import ModelFile
from .packages import package_candidates

# Mesh files larger than this are not read (hand meshes are a few MB).
MAX_MESH_BYTES = 256 * 2**20


def mesh_candidates(mf: ModelFile, filename: str, base: Path) -> tuple[list[Path], tuple[Path, ...]]:
    """Files a mesh reference may name, in the order they are tried, and the folders it may
    be read from.

    ``package://PKG/x`` is looked up in package PKG (``loaders.packages``: the package folders
    given by the user, ``ROS_PACKAGE_PATH``, ``AMENT_PREFIX_PATH``), then in the model folder;
    ``file://`` is an absolute path; anything else is relative to ``base``.
    """
    allowed = (mf.folder, *mf.package_dirs)
    if filename.startswith("package://"):
        return package_candidates(mf, filename)
    if filename.startswith("file://"):
        return [Path(filename[len("file://") :])], allowed
    return [base / filename], allowed


def resolve_mesh(mf: ModelFile, filename: str, base: Path) -> Path | None:
    """The file a mesh reference names, refused if it leaves the allowed folders.

    Returns None when the file does not exist (meshes only refine tip estimates, so a missing
    one is not fatal).

    Raises
    ------
    ModelError
        The reference is empty, or resolves outside the model folder and the package folders.
    """
    where = str(mf.path)
    if not filename:
        raise ModelError(where, "a <mesh> has no file name")
    candidates, allowed = mesh_candidates(mf, filename, base)
    for candidate in candidates:
        real = Path(os.path.realpath(candidate))
        if not any(real == a or a in real.parents for a in allowed):
            raise ModelError(where, f"mesh '{filename}' resolves outside the model folder {mf.folder}; "
                             "refused (pass --package-dir to allow another folder)")
        if real.is_file():
            return real
    return None


def read_mesh(path: Path) -> tuple[np.ndarray, np.ndarray]:
    """Vertices (n, 3) and triangles (m, 3) of a mesh file, read by trimesh from its bytes,
    so no other file (an ``.obj``'s material library) is read.

    Raises
    ------
    ValueError
        The file is too large, or is not a triangle mesh; trimesh's own errors pass through.
    """
    if path.stat().st_size > MAX_MESH_BYTES:
        raise ValueError(f"larger than {MAX_MESH_BYTES // 2**20} MB")
    import trimesh

    mesh = trimesh.load(io.BytesIO(path.read_bytes()), file_type=path.suffix.lstrip(".").lower(),
                        force="mesh", process=False)
    if not isinstance(mesh, trimesh.Trimesh) or not len(mesh.faces):
        raise ValueError("not a triangle mesh")
    return np.asarray(mesh.vertices, dtype=np.float64), np.asarray(mesh.faces, dtype=np.int64)

"""Where mesh references point, refused when they leave the folders the user allowed."""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import ModelError
from .modelfile import ModelFile
from .packages import package_candidates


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

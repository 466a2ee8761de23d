"""Where mesh references point, refused when they leave the folders the user allowed."""

from __future__ import annotations

import os
from pathlib import Path

from ..errors import ModelError
from .modelfile import ModelFile


def mesh_candidates(mf: ModelFile, filename: str, base: Path) -> list[Path]:
    """Files a mesh reference may name, in the order they are tried.

    ``package://PKG/x`` is looked up in the package folders given by the user, then in the
    model folder; ``file://`` is an absolute path; anything else is relative to ``base``.
    """
    if filename.startswith("package://"):
        rest = filename[len("package://") :]
        pkg_rest = rest.split("/", 1)[1] if "/" in rest else rest
        return [d / rest for d in mf.package_dirs] + [mf.folder / rest, mf.folder / pkg_rest]
    if filename.startswith("file://"):
        return [Path(filename[len("file://") :])]
    return [base / filename]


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
    allowed = (mf.folder, *mf.package_dirs)
    for candidate in mesh_candidates(mf, filename, base):
        real = Path(os.path.realpath(candidate))
        if not any(real == a or a in real.parents for a in allowed):
            raise ModelError(where, f"mesh '{filename}' resolves outside the model folder {mf.folder}; "
                             "refused (pass --package-dir to allow another folder)")
        if real.is_file():
            return real
    return None

"""Mesh references resolve only inside the model folder and the package folders a user names."""

from __future__ import annotations

import pytest

from handpinch.errors import ModelError
from handpinch.loaders import ModelFile, open_model, resolve_mesh
from hands_catalog import MODELS


def test_mesh_outside_allowed_with_package_dir(tmp_path):
    """A folder the user names explicitly is trusted: the same mesh reference then passes."""
    (tmp_path / "pkg").mkdir()
    (tmp_path / "pkg" / "m.stl").write_text("solid x\nendsolid x\n")
    mf = ModelFile(MODELS / "x.urdf", "urdf", None, MODELS.resolve(), (tmp_path.resolve(),))
    assert resolve_mesh(mf, "package://pkg/m.stl", mf.folder) == (tmp_path / "pkg" / "m.stl").resolve()


def test_mesh_outside_the_model_folder_is_refused():
    with pytest.raises(ModelError, match="outside the model folder") as info:
        open_model(MODELS / "mesh_outside.urdf")
    assert info.value.path == str(MODELS / "mesh_outside.urdf")


def test_missing_mesh_is_none_and_empty_name_refused(tmp_path):
    mf = ModelFile(tmp_path / "x.urdf", "urdf", None, tmp_path.resolve())
    assert resolve_mesh(mf, "meshes/none.stl", mf.folder) is None
    assert resolve_mesh(mf, "package://pkg/none.stl", mf.folder) is None
    with pytest.raises(ModelError, match="no file name"):
        resolve_mesh(mf, "", mf.folder)
    with pytest.raises(ModelError, match="outside"):
        resolve_mesh(mf, "file:///etc/passwd", mf.folder)
    with pytest.raises(ModelError, match="outside"):
        resolve_mesh(mf, "../../x.stl", mf.folder)

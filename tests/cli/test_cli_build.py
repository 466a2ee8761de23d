"""``handpinch build``: the shipped URDFs are what the xacro macros generate."""

from __future__ import annotations

from handpinch.cli import main
from handpinch.paper import case_urdf


def test_build_regenerates_identical_urdfs(tmp_path, capsys):
    assert main(["build", "--out", str(tmp_path)]) == 0
    for case in ("case1", "case2", "case3", "case4"):
        assert (tmp_path / f"{case}.urdf").read_text() == case_urdf(case).read_text()


def test_build_into_a_file_exit_2(tmp_path, capsys):
    afile = tmp_path / "file.txt"
    afile.write_text("x")
    assert main(["build", "--out", str(afile)]) == 2
    assert "--out" in capsys.readouterr().err and afile.read_text() == "x"

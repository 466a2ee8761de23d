"""What the commands share: xacro arguments, output-path checks, the progress factory."""

from __future__ import annotations

import pytest

from handpinch.cli.common import check_output_file, check_output_folder, tqdm_progress, xacro_args
from handpinch.errors import OptionError


def test_xacro_args():
    assert xacro_args(["finger_dof:=4", "name:=a:=b", "empty:="]) == {"finger_dof": "4", "name": "a:=b",
                                                                      "empty": ""}
    for bad in ("finger_dof=4", ":=4"):
        with pytest.raises(OptionError) as exc:
            xacro_args([bad])
        assert exc.value.option == "--xacro-arg" and bad in str(exc.value)


def test_output_checks(tmp_path):
    afile = tmp_path / "file.txt"
    afile.write_text("x")
    assert check_output_file("--json", None) is None
    assert check_output_file("--json", "-", stdout=True) is None
    assert check_output_file("--json", str(tmp_path / "new" / "r.json")) == tmp_path / "new" / "r.json"
    assert check_output_folder("--out", str(tmp_path / "a" / "b")) == tmp_path / "a" / "b"
    assert check_output_folder("--out", str(tmp_path)) == tmp_path
    for call in (lambda: check_output_file("--json", str(tmp_path)),
                 lambda: check_output_file("--json", str(afile / "r.json")),
                 lambda: check_output_folder("--out", str(afile)),
                 lambda: check_output_folder("--out", str(afile / "sub"))):
        with pytest.raises(OptionError) as exc:
            call()
        assert exc.value.option in ("--json", "--out")


def test_no_progress_bars_when_quiet_or_not_a_terminal(capsys):
    assert tqdm_progress(False) is None
    assert tqdm_progress(True) is None  # pytest captures stderr: not a terminal


def test_a_package_dir_that_is_not_a_folder_is_refused(tmp_path, capsys):
    from handpinch.cli import main

    assert main(["info", "case1", "--package-dir", str(tmp_path / "typo")]) == 2
    err = capsys.readouterr().err
    assert err == f"handpinch: error: --package-dir: {tmp_path / 'typo'}: no such folder\n"
    assert main(["info", "case1", "--package-dir", str(tmp_path)]) == 0

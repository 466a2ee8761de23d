"""Exit codes and one-line errors of the ``handpinch`` command, whatever the command."""

from __future__ import annotations

import subprocess
import sys

import pytest

from handpinch.cli import main, parser


def test_missing_file_exit_2(capsys):
    assert main(["info", "no-such-file.urdf"]) == 2
    err = capsys.readouterr().err.strip()
    assert err.startswith("handpinch: error: no-such-file.urdf") and "\n" not in err
    assert "Traceback" not in err


def test_malformed_urdf_exit_2(capsys, tmp_path):
    bad = tmp_path / "broken.urdf"
    bad.write_text("<robot name='x'><link name='a'>")
    assert main(["info", str(bad)]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert any(str(bad) in line for line in err)
    assert not any("Traceback" in line for line in err)


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["info", "case1", "--root", "nolink"], "no link 'nolink'"),
        (["info", "case1", "--spec", "/no/such/spec.yaml"], "no such hand spec file"),
        (["info", "case1", "--xacro-arg", "nothing"], "--xacro-arg: 'nothing': expected NAME:=VALUE"),
        (["evaluate", "case1", "--eps", "inf", "--quiet"], "--eps: must be positive and finite"),
        (["evaluate", "case1", "--pinch", ",", "--quiet"], "--pinch: names no pinch type"),
        (["evaluate", "case1", "--jobs", "-2", "--quiet"], "--jobs: must be 0 (every core) or a number"),
    ],
)
def test_bad_arguments_exit_2(capsys, argv, message):
    assert main(argv) == 2
    err = capsys.readouterr().err
    assert message in err and "Traceback" not in err and err.count("\n") == 1


def test_unusable_output_paths_exit_2_before_work(capsys, tmp_path):
    afile = tmp_path / "file.txt"
    afile.write_text("x")
    assert main(["evaluate", "case1", "--quiet", "--json", str(tmp_path)]) == 2
    assert "is a folder" in capsys.readouterr().err
    assert main(["evaluate", "case1", "--quiet", "--out", str(afile)]) == 2
    assert "not a folder" in capsys.readouterr().err
    assert main(["evaluate", "case1", "--quiet", "--json", str(afile / "r.json")]) == 2
    assert "not a folder" in capsys.readouterr().err
    assert main(["reproduce", "--quick", "--quiet", "--out", str(afile)]) == 2
    assert "not a folder" in capsys.readouterr().err
    assert main(["build", "--out", str(afile)]) == 2


def test_bad_memory_limit_exit_2(capsys, monkeypatch):
    monkeypatch.setenv("HANDPINCH_MEMORY_LIMIT", "lots")
    assert main(["evaluate", "case1", "--measure", "paper", "--quiet", "--pinch", "tip"]) == 2
    assert "HANDPINCH_MEMORY_LIMIT" in capsys.readouterr().err


def test_os_error_is_one_line(capsys, tmp_path, monkeypatch):
    import handpinch.cli.info as info

    def refuse(*_args, **_kw):
        raise PermissionError(13, "Permission denied", str(tmp_path / "x"))

    monkeypatch.setattr(info, "load_from_args", refuse)
    assert main(["info", "case1"]) == 2
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and "Permission denied" in err and str(tmp_path / "x") in err


def test_usage_errors_exit_2_and_every_command_is_listed(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["evaluate"])
    assert exc.value.code == 2
    assert "{build,info,evaluate,reproduce,view,sweep}" in parser().format_usage()


def test_module_and_console_entry_points_agree():
    run = subprocess.run([sys.executable, "-m", "handpinch.cli", "info", "case1", "--json"],
                         capture_output=True, text=True, timeout=120)
    assert run.returncode == 0, run.stderr
    assert '"thumb"' in run.stdout


def test_a_mistyped_case_name_lists_the_paper_cases(capsys):
    assert main(["info", "case5"]) == 2
    assert capsys.readouterr().err.strip().endswith("or a paper case: case1, case2, case3, case4)")
    assert main(["info", "no_such_hand.urdf"]) == 2
    assert "paper case" not in capsys.readouterr().err  # a file name with a suffix is a file

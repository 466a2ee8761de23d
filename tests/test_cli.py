"""The handpinch command: JSON output, exit codes, one-line errors."""

from __future__ import annotations

import json

import pytest

from handpinch.cli import main


@pytest.mark.parametrize(
    ("case", "res", "thumb", "finger"),
    [("case1", "res3", 810_000, 19_800), ("case4", "res3", 16_200_000, 594_000),
     ("case2", "res1", 39_366, 594), ("case3", "res1", 6_561, 5_346)],
)
def test_info_json_counts(capsys, case, res, thumb, finger):
    assert main(["info", case, "--res", res, "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["digits"]["thumb"]["samples"] == thumb
    assert all(info["digits"][f]["samples"] == finger for f in ("index", "middle", "ring", "little"))
    assert [j["joint"] for j in info["digits"]["index"]["joints"]][0] == "index_mcp_aa"


def test_info_text(capsys):
    assert main(["info", "case2"]) == 0
    out = capsys.readouterr().out
    assert "thumb" in out and "39,366 configurations" in out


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


def test_evaluate_json_file(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["evaluate", "case1", "--pinch", "alignment,tip", "--json", str(out), "--quiet",
                 "--out", str(tmp_path / "res")]) == 0
    d = json.loads(out.read_text())
    assert set(d["results"]) == {"alignment", "tip"}
    assert d["results"]["alignment"]["thumb"]["evaluated"] == 6561
    assert (tmp_path / "res" / "results.npz").exists()
    assert "alignment" in capsys.readouterr().out


def test_evaluate_bad_pinch_exit_2(capsys):
    assert main(["evaluate", "case1", "--pinch", "pulp", "--quiet"]) == 2
    assert "no pinch type 'pulp'" in capsys.readouterr().err


def test_evaluate_bad_eps_exit_2(capsys):
    assert main(["evaluate", "case1", "--eps", "-1", "--quiet"]) == 2
    assert "--eps must be positive" in capsys.readouterr().err


def test_build_regenerates_identical_urdfs(tmp_path, capsys):
    from handpinch.paper import case_urdf

    assert main(["build", "--out", str(tmp_path)]) == 0
    for case in ("case1", "case2", "case3", "case4"):
        assert (tmp_path / f"{case}.urdf").read_text() == case_urdf(case).read_text()


def test_angle_and_distance_tolerances(capsys):
    import math

    assert main(["evaluate", "case1", "--pinch", "alignment,tip", "--angle-tol", "2",
                 "--distance-tol", "0.001", "--quiet", "--json", "-"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["settings"]["eps"] == pytest.approx(1 - math.cos(math.radians(2)))
    assert d["settings"]["tip"]["eps_hl"] == 0.001
    loose = d["results"]["alignment"]["thumb"]["detected"]
    assert main(["evaluate", "case1", "--pinch", "alignment", "--quiet", "--json", "-"]) == 0
    assert json.loads(capsys.readouterr().out)["results"]["alignment"]["thumb"]["detected"] < loose


@pytest.mark.parametrize("flag", [["--angle-tol", "120"], ["--distance-tol", "0"]])
def test_bad_tolerances_exit_2(capsys, flag):
    assert main(["evaluate", "case1", "--quiet", *flag]) == 2
    assert "must be" in capsys.readouterr().err


@pytest.mark.parametrize(
    ("argv", "message"),
    [
        (["info", "case1", "--root", "nolink"], "no link 'nolink'"),
        (["info", "case1", "--spec", "/no/such/spec.yaml"], "no such hand spec file"),
        (["evaluate", "case1", "--eps", "inf", "--quiet"], "--eps must be positive and finite"),
        (["evaluate", "case1", "--pinch", ",", "--quiet"], "names no pinch type"),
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
    assert main(["reproduce", "--quick", "--quiet", "--out", str(afile)]) == 2
    assert "not a folder" in capsys.readouterr().err
    assert main(["build", "--out", str(afile)]) == 2


def test_bad_memory_limit_exit_2(capsys, monkeypatch):
    monkeypatch.setenv("HANDPINCH_MEMORY_LIMIT", "lots")
    assert main(["evaluate", "case1", "--quiet", "--pinch", "tip"]) == 2
    assert "HANDPINCH_MEMORY_LIMIT" in capsys.readouterr().err

"""``handpinch info``: JSON counts, the text form, the detected spec written to a file."""

from __future__ import annotations

import json

import pytest
import yaml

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


def test_write_spec_makes_its_folder(tmp_path, capsys):
    spec = tmp_path / "new" / "hand.yaml"
    assert main(["info", "case1", "--write-spec", str(spec)]) == 0
    assert "digits:" in spec.read_text()


def test_write_spec_writes_yaml_and_refuses_a_folder(tmp_path, capsys):
    spec = tmp_path / "case1.yaml"
    assert main(["info", "case1", "--write-spec", str(spec)]) == 0
    assert "thumb" in yaml.safe_load(spec.read_text(encoding="utf-8"))["digits"]
    capsys.readouterr()
    assert main(["info", "case1", "--write-spec", str(tmp_path)]) == 2
    err = capsys.readouterr().err
    assert err.startswith("handpinch: error: --write-spec:") and "is a folder" in err


@pytest.mark.parametrize("step", ["0", "-3", "nan"])
def test_bad_step_exit_2(capsys, step):
    assert main(["info", "case1", "--step", step]) == 2
    assert "--step: must be a positive number of degrees" in capsys.readouterr().err


def test_text_header_reads_like_evaluate(capsys):
    assert main(["info", "case1", "--step", "45"]) == 0
    header = capsys.readouterr().out.splitlines()[0]
    assert header == "hand case1  (HL = 1 in model units, grid step 45 deg)"
    assert main(["evaluate", "case1", "--step", "45", "--pinch", "alignment", "--quiet"]) == 0
    assert "grid step 45 deg" in capsys.readouterr().out.splitlines()[0]

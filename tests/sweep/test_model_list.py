"""A list of model files is compared as it is; a candidate that fails is a row, not a stop."""

from __future__ import annotations

from handpinch.cli import main

from .conftest import ROOT, table


def test_a_failing_model_is_recorded_and_the_sweep_goes_on(tmp_path, capsys):
    broken = tmp_path / "broken.urdf"
    broken.write_text("<robot name='broken'><link name='a'/><joint name='j'", encoding="utf-8")
    sweep = tmp_path / "list.yaml"
    sweep.write_text(f"model: [{ROOT / 'urdf' / 'case1.urdf'}, broken.urdf]\n"
                     "evaluate: {pinches: [tip], step: 45}\n", encoding="utf-8")
    out = tmp_path / "out"
    assert main(["sweep", str(sweep), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    assert "2 computed (1 failed)" in capsys.readouterr().out
    df = table(out)
    assert list(df["model"]) == ["case1.urdf", "broken.urdf"]
    assert list(df["status"]) == ["ok", "failed"]
    assert df["error"][1] and "broken.urdf" in df["error"][1] and "\n" not in df["error"][1]
    assert 0 <= df["tip.thumb.ratio"][0] <= 1
    assert "broken.urdf" in (out / "report.html").read_text()
    assert main(["sweep", str(sweep), "--out", str(out), "--quiet"]) == 0  # a failure is not retried
    assert "2 reused, 0 computed" in capsys.readouterr().out

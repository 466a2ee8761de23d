"""Resumable: a rerun computes nothing twice and gives the table of the uninterrupted run."""

from __future__ import annotations

import json

from handpinch.cli import main
from handpinch.sweep import read_sweep, run_sweep

from .conftest import table


def test_the_first_run_writes_records_table_report_and_models(six_reference):
    out = six_reference
    assert len(list((out / "candidates").glob("*.json"))) == 6
    assert len(list((out / "models").glob("*.urdf"))) == 6
    assert (out / "sweep.yaml").is_file() and (out / "report.html").is_file()
    assert (out / "pareto.png").is_file() and (out / "parameters.png").is_file()
    assert not list((out / "candidates").glob(".*"))  # no temporary files left
    df = table(out)
    assert list(df["index"]) == list(range(6)) and set(df["status"]) == {"ok"}
    assert df["key"].is_unique
    assert ((df["objective.align"] >= 0) & (df["objective.align"] <= 1)).all()
    assert "#" in (out / "report.html").read_text()


def test_a_rerun_computes_nothing(six_file, six_reference, tmp_path, capsys):
    out = tmp_path / "copy"
    import shutil

    shutil.copytree(six_reference, out)
    stamps = {p.name: p.stat().st_mtime_ns for p in (out / "candidates").glob("*.json")}
    outcome = run_sweep(read_sweep(six_file), out)
    assert (outcome.total, outcome.reused, outcome.computed) == (6, 6, 0)
    assert main(["sweep", str(six_file), "--out", str(out), "--quiet"]) == 0
    assert "6 reused, 0 computed" in capsys.readouterr().out
    assert {p.name: p.stat().st_mtime_ns for p in (out / "candidates").glob("*.json")} == stamps
    assert table(out).equals(table(six_reference))


def test_a_changed_setting_is_a_new_key(six_file, six_reference, tmp_path):
    changed = tmp_path / "changed.yaml"
    changed.write_text(six_file.read_text().replace("step: 20", "step: 45"), encoding="utf-8")
    from handpinch.sweep import plan

    old = {p.key for p in plan(read_sweep(six_file))}
    new = {p.key for p in plan(read_sweep(changed))}
    assert not old & new


def test_a_damaged_record_is_computed_again(six_file, six_reference, tmp_path):
    import shutil

    out = tmp_path / "damaged"
    shutil.copytree(six_reference, out)
    victim = sorted((out / "candidates").glob("*.json"))[0]
    victim.write_text("{not json", encoding="utf-8")
    listening: list[str] = []

    def ports(record) -> None:  # while the cluster runs: every socket it listens on
        import psutil

        me = psutil.Process()
        for proc in [me, *me.children(recursive=True)]:
            listening.extend(c.laddr.ip for c in proc.net_connections(kind="inet")
                             if c.status == psutil.CONN_LISTEN)

    outcome = run_sweep(read_sweep(six_file), out, workers=1, on_record=ports)
    assert outcome.computed == 1
    assert listening and set(listening) == {"127.0.0.1"}  # loopback only
    assert json.loads(victim.read_text())["status"] == "ok"

"""handpinch reproduce --quick: the report folder, results.json, exact Table 11."""

from __future__ import annotations

import json

import pytest

from handpinch.cli import main
from handpinch.paper import published


@pytest.fixture(scope="module")
def report(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    assert main(["reproduce", "--quick", "--quiet", "--out", str(out)]) == 0
    return out


def test_report_files(report):
    for name in ("report.md", "report.html", "results.json"):
        assert (report / name).stat().st_size > 0
    pngs = sorted(p.name for p in (report / "figures").glob("*.png"))
    for stem in ("fig06", "fig08a", "fig08b", "fig10", "fig11", "fig12", "fig13"):
        assert any(p.startswith(stem) for p in pngs), stem
    html = (report / "report.html").read_text()
    assert html.count("data:image/png;base64,") == len(pngs)  # self-contained
    assert "http://" not in html and "https://" not in html


def test_results_json_holds_tables(report):
    data = json.loads((report / "results.json").read_text())
    tables = data["tables"]
    for key in ("table11", "table12", "table13", "table14", "table15", "fig8a", "fig8b"):
        assert key in tables
    assert set(tables["table14"]["ours"]) == {"case1", "case2", "case3", "case4"}
    assert set(tables["table15"]["ours"]["case4"]) == {"thumb", "index", "middle", "ring", "little"}


def test_table11_exact(report):
    data = json.loads((report / "results.json").read_text())["tables"]
    pub = published()["table11_evaluated_points_res3"]
    for k in ("1", "2", "3", "4"):
        assert data["table11"]["ours"][f"case{k}"] == pub[k]
    res1 = published()["evaluated_points_res1"]
    assert data["evaluated_points_res1"]["case1"] == {"thumb": res1["thumb_4dof"], "finger": res1["finger_3dof"]}
    assert data["evaluated_points_res1"]["case4"] == {"thumb": res1["thumb_5dof"], "finger": res1["finger_4dof"]}


def test_converged_section_of_quick_run(report):
    from handpinch.report.converged import QUICK_SAMPLES, QUICK_SWEEP_RESOLUTIONS

    data = json.loads((report / "results.json").read_text())
    conv = data["converged"]
    assert conv["settings"]["samples"] == QUICK_SAMPLES
    assert set(conv["alignment"]["cases"]) == {"case1", "case2", "case3", "case4"}
    assert conv["resolution_sweep"]["resolutions"] == list(QUICK_SWEEP_RESOLUTIONS)
    assert "converged" in data["timing_s"]
    assert (report / "figures" / "converged_alignment_vs_resolution.png").stat().st_size > 0
    md = (report / "report.md").read_text()
    # The paper's tables come before the section, which has its own tables and figures.
    assert md.index("## Tables") < md.index("## Converged measures")
    assert "Converged alignment beside Table 12" in md.split("## Converged measures")[1]
    assert "<h2>Converged measures</h2>" in (report / "report.html").read_text()


def test_full_flag_parses():
    from handpinch.cli.parser import parser

    assert parser().parse_args(["reproduce", "--full"]).full
    assert not parser().parse_args(["reproduce"]).full

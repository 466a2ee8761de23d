"""``handpinch evaluate``: JSON and npz output, tolerances, option errors naming the option."""

from __future__ import annotations

import json
import math

import pytest

from handpinch import paper
from handpinch.cli import main, parser
from handpinch.cli.evaluate import pinch_list, tolerances
from handpinch.errors import OptionError


def test_evaluate_json_file(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["evaluate", "case1", "--pinch", "alignment,tip", "--json", str(out), "--quiet",
                 "--out", str(tmp_path / "res")]) == 0
    d = json.loads(out.read_text())
    assert set(d["results"]) == {"alignment", "tip"}
    assert d["results"]["alignment"]["thumb"]["evaluated"] == 6561
    assert (tmp_path / "res" / "results.npz").exists()
    assert "alignment" in capsys.readouterr().out


def test_evaluate_json_makes_its_folder(tmp_path, capsys):
    out = tmp_path / "new" / "deeper" / "r.json"
    assert main(["evaluate", "case1", "--pinch", "alignment", "--step", "45", "--json", str(out),
                 "--quiet"]) == 0
    assert json.loads(out.read_text())["results"]["alignment"]["thumb"]["evaluated"] == 81


def test_evaluate_bad_pinch_exit_2(capsys):
    assert main(["evaluate", "case1", "--pinch", "pulp", "--quiet"]) == 2
    assert "no pinch type 'pulp'" in capsys.readouterr().err


def test_evaluate_bad_eps_exit_2(capsys):
    assert main(["evaluate", "case1", "--eps", "-1", "--quiet"]) == 2
    assert "--eps: must be positive" in capsys.readouterr().err


def test_angle_and_distance_tolerances(capsys):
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


def test_defaults_are_the_papers():
    args = parser().parse_args(["evaluate", "case1"])
    assert args.eps == paper.ALIGNMENT_EPS
    tol = tolerances(args.eps, args.angle_tol, args.distance_tol)
    assert tol.eps == tol.distance == paper.ALIGNMENT_EPS


@pytest.mark.parametrize(
    ("call", "option"),
    [
        (lambda: tolerances(0.0, None, None), "--eps"),
        (lambda: tolerances(float("nan"), None, None), "--eps"),
        (lambda: tolerances(1e-5, 90.0, None), "--angle-tol"),
        (lambda: tolerances(1e-5, float("nan"), None), "--angle-tol"),
        (lambda: tolerances(1e-5, None, -1.0), "--distance-tol"),
        (lambda: pinch_list("alignment,pulp"), "--pinch"),
        (lambda: pinch_list(" , "), "--pinch"),
    ],
)
def test_option_errors_name_the_option(call, option):
    with pytest.raises(OptionError) as exc:
        call()
    assert exc.value.option == option and str(exc.value).startswith(f"{option}: ")


def test_pinch_list_keeps_order_and_strips():
    assert pinch_list(" tip, alignment ,") == ["tip", "alignment"]

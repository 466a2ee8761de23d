"""A malformed sweep file exits 2 with one line naming the file and the key, and writes nothing."""

from __future__ import annotations

import pytest

from handpinch.cli import main
from handpinch.errors import SpecError
from handpinch.sweep import read_sweep
from handpinch.sweep.design import candidates

from .conftest import XACRO

GOOD = f"""
model: {XACRO}
parameters:
  finger_a3: {{range: [0.2, 0.26], samples: 3}}
  finger_a4: {{values: [0.1, 0.12]}}
evaluate: {{pinches: [tip], step: 45}}
"""

CASES = {
    "unknown key": (GOOD + "colour: red\n", "colour"),
    "unknown nested key": (GOOD.replace("step: 45", "step: 45, speed: 2"), "evaluate.speed"),
    "empty range": (GOOD.replace("[0.2, 0.26]", "[0.26, 0.26]"), "parameters.finger_a3.range"),
    "empty values": (GOOD.replace("[0.1, 0.12]", "[]"), "parameters.finger_a4.values"),
    "undeclared parameter": (GOOD.replace("finger_a4:", "finger_a9:"), "parameters.finger_a9"),
    "missing file in a list": (f"model: [{XACRO}, nowhere.urdf]\n", "model[1]"),
    "unknown measure": (GOOD.replace("step: 45", "step: 45, measure: exact"), "evaluate.measure"),
    "converged option under the paper measure": (GOOD.replace("step: 45", "step: 45, measure: paper, samples: 64"),
                                                 "evaluate.samples"),
    "grid samples under the paper measure": (GOOD.replace("step: 45", "step: 45, samples: grid"),
                                             "evaluate.samples"),
    "samples neither a number nor grid": (GOOD.replace("step: 45", "step: 45, measure: converged, samples: grids"),
                                          "evaluate.samples"),
    "bad option value": (GOOD.replace("step: 45", "step: -3"), "evaluate.step"),
    "bad pinch": (GOOD.replace("[tip]", "[grip]"), "evaluate.pinches"),
    "grid range without samples": (GOOD.replace(", samples: 3", ""), "parameters.finger_a3.samples"),
    "sobol without n": (GOOD + "design: sobol\n", "design.n"),
}


@pytest.mark.parametrize("name", sorted(CASES))
def test_a_malformed_sweep_file_is_one_line_and_writes_nothing(name, tmp_path, capsys):
    text, key = CASES[name]
    path = tmp_path / "bad.yaml"
    path.write_text(text, encoding="utf-8")
    out = tmp_path / "out"
    assert main(["sweep", str(path), "--out", str(out), "--quiet"]) == 2
    err = capsys.readouterr().err.strip()
    assert len(err.splitlines()) == 1, err
    assert str(path) in err and f"{key}:" in err, err
    assert "Traceback" not in err
    assert not out.exists()
    if name == "unknown measure":
        assert "valid: paper, converged" in err


def test_not_yaml_and_a_missing_file_are_one_line(tmp_path, capsys):
    path = tmp_path / "bad.yaml"
    path.write_text("parameters: [unclosed\n", encoding="utf-8")
    assert main(["sweep", str(path), "--quiet"]) == 2
    assert str(path) in capsys.readouterr().err
    assert main(["sweep", str(tmp_path / "none.yaml"), "--quiet"]) == 2
    assert "no such sweep file" in capsys.readouterr().err


def test_options_are_checked_before_any_work(tmp_path, capsys):
    path = tmp_path / "good.yaml"
    path.write_text(GOOD, encoding="utf-8")
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--workers", "0"]) == 2
    assert "--workers" in capsys.readouterr().err
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--workers", "2",
                 "--scheduler", "tcp://127.0.0.1:1"]) == 2
    assert "--workers" in capsys.readouterr().err
    assert main(["sweep", str(path), "--out", str(tmp_path / "o"), "--scheduler", "nonsense://x"]) == 2
    assert "--scheduler" in capsys.readouterr().err
    (tmp_path / "file").write_text("x")
    assert main(["sweep", str(path), "--out", str(tmp_path / "file")]) == 2
    assert "--out" in capsys.readouterr().err
    assert not (tmp_path / "o").exists()


def test_a_good_file_reads_with_its_defaults(tmp_path):
    path = tmp_path / "good.yaml"
    path.write_text(GOOD, encoding="utf-8")
    spec = read_sweep(path)
    assert [p.name for p in spec.parameters] == ["finger_a3", "finger_a4"]
    assert spec.design == "grid" and spec.pinches == ("tip",)
    assert spec.options == {"step_deg": 45, "resolution": None, "measure": "paper"}
    assert [o.name for o in spec.objectives] == ["tip"]  # by default each pinch's thumb ratio
    assert len(candidates(spec)) == 3 * 2


def test_converged_samples_default_to_sobol_and_grid_names_the_grid(tmp_path):
    path = tmp_path / "good.yaml"
    path.write_text(GOOD.replace("step: 45", "step: 45, measure: converged"), encoding="utf-8")
    assert "samples" not in read_sweep(path).options  # the settings' default: Sobol samples
    path.write_text(GOOD.replace("step: 45", "step: 45, measure: converged, samples: grid"), encoding="utf-8")
    assert read_sweep(path).options["samples"] is None  # each digit's own grid


def test_an_error_is_a_spec_error_naming_the_key(tmp_path):
    path = tmp_path / "bad.yaml"
    path.write_text(GOOD.replace("finger_a4:", "finger_a9:"), encoding="utf-8")
    with pytest.raises(SpecError) as err:
        read_sweep(path)
    assert err.value.key == "parameters.finger_a9" and "finger_a4" in str(err.value)  # valid names listed

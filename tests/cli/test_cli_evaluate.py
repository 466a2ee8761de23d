"""``handpinch evaluate``: JSON and npz output, tolerances, option errors naming the option.

Evaluations here pass ``--measure paper`` (the command's default is the converged measure,
whose own runs are tested where its searches are available).
"""

from __future__ import annotations

import importlib.util
import json
import math
from pathlib import Path

import pytest

from handpinch import paper
from handpinch.cli import main, parser
from handpinch.cli.common import tolerances
from handpinch.cli.evaluate import pinch_list
from handpinch.errors import OptionError


def test_evaluate_json_file(tmp_path, capsys):
    out = tmp_path / "r.json"
    assert main(["evaluate", "case1", "--measure", "paper", "--pinch", "alignment,tip", "--json", str(out),
                 "--quiet", "--out", str(tmp_path / "res")]) == 0
    d = json.loads(out.read_text())
    assert set(d["results"]) == {"alignment", "tip"}
    assert d["results"]["alignment"]["thumb"]["evaluated"] == 6561
    assert (tmp_path / "res" / "results.npz").exists()
    assert "alignment" in capsys.readouterr().out


def test_evaluate_json_makes_its_folder(tmp_path, capsys):
    out = tmp_path / "new" / "deeper" / "r.json"
    assert main(["evaluate", "case1", "--measure", "paper", "--pinch", "alignment", "--step", "45",
                 "--json", str(out), "--quiet"]) == 0
    assert json.loads(out.read_text())["results"]["alignment"]["thumb"]["evaluated"] == 81


def test_evaluate_bad_pinch_exit_2(capsys):
    assert main(["evaluate", "case1", "--pinch", "pulp", "--quiet"]) == 2
    assert "no pinch type 'pulp'" in capsys.readouterr().err


def test_evaluate_bad_eps_exit_2(capsys):
    assert main(["evaluate", "case1", "--eps", "-1", "--quiet"]) == 2
    assert "--eps: must be positive" in capsys.readouterr().err


def test_angle_and_distance_tolerances(capsys):
    assert main(["evaluate", "case1", "--measure", "paper", "--pinch", "alignment,tip", "--angle-tol", "2",
                 "--distance-tol", "0.001", "--quiet", "--json", "-"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["settings"]["eps"] == pytest.approx(1 - math.cos(math.radians(2)))
    assert d["settings"]["tip"]["eps_hl"] == 0.001
    loose = d["results"]["alignment"]["thumb"]["detected"]
    assert main(["evaluate", "case1", "--measure", "paper", "--pinch", "alignment", "--quiet", "--json", "-"]) == 0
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


# --------------------------------------------------------------------------- the measure options


def _options(*argv):
    from handpinch.cli.common import evaluate_options

    return evaluate_options(parser().parse_args(["evaluate", "case1", *argv]))


def test_the_command_defaults_to_the_converged_measure():
    args = parser().parse_args(["evaluate", "case1"])
    assert args.measure == "converged" and args.samples is None and args.seed is None
    options = _options()
    assert options["measure"] == "converged" and "samples" not in options and "angle_tol" not in options
    # Unset, the converged measure's options are the settings' defaults (paper.py).
    from handpinch.settings import Settings

    m = Settings().with_options(**options).measure
    assert (m.samples, m.seed, m.angle_tol, m.contact_tol_hl) == (
        paper.CONVERGED_DEFAULT_SAMPLES, paper.CONVERGED_SEED, paper.CONVERGED_ANGLE_TOL,
        paper.CONVERGED_CONTACT_TOL_HL)
    assert "--measure" not in {a.option_strings[0] for a in _subparser("reproduce")._actions if a.option_strings}


def _subparser(name):
    import argparse

    sub = next(a for a in parser()._actions if isinstance(a, argparse._SubParsersAction))
    return sub.choices[name]


def test_samples_with_and_without_a_value():
    assert _options("--samples")["samples"] == paper.CONVERGED_SAMPLES
    assert _options("--samples", "256")["samples"] == 256
    assert _options("--samples", "512", "--pinch", "tip") == {**_options("--samples", "512"), "samples": 512}
    # 'grid': each digit's own grid is its sample set (the settings' None).
    from handpinch.settings import Settings

    grid = _options("--samples", "grid", "--res", "res2")
    assert grid["samples"] is None and Settings().with_options(**grid).measure.samples is None


def test_samples_that_are_neither_a_number_nor_grid_exit_with_the_flag(capsys):
    with pytest.raises(SystemExit) as exc:
        main(["evaluate", "case1", "--samples", "grids"])
    assert exc.value.code == 2 and "--samples" in capsys.readouterr().err


def test_angle_tol_means_the_solvers_tolerance_under_the_converged_measure():
    converged = _options("--angle-tol", "0.001", "--seed", "4", "--contact-tol", "1e-7")
    assert converged["angle_tol"] == pytest.approx(math.radians(0.001))
    assert converged["eps"] == paper.ALIGNMENT_EPS  # the paper's alignment tolerance is untouched
    assert converged["seed"] == 4 and converged["contact_tol"] == 1e-7
    papers = _options("--measure", "paper", "--angle-tol", "2")
    assert papers["eps"] == pytest.approx(1 - math.cos(math.radians(2))) and "angle_tol" not in papers


@pytest.mark.parametrize(("argv", "option", "words"), [
    (["--samples", "8"], "--samples", ">= 16"),
    (["--samples", "-1"], "--samples", ">= 16"),
    (["--seed", "-3"], "--seed", ">= 0"),
    (["--contact-tol", "0"], "--contact-tol", "positive"),
    (["--contact-tol", "nan"], "--contact-tol", "positive"),
    (["--angle-tol", "10"], "--angle-tol", "parallel tolerance"),
    (["--angle-tol", "0"], "--angle-tol", "parallel tolerance"),
    (["--measure", "paper", "--samples", "64"], "--samples", "applies to --measure converged"),
    (["--measure", "paper", "--samples", "grid"], "--samples", "applies to --measure converged"),
    (["--measure", "paper", "--seed", "1"], "--seed", "applies to --measure converged"),
    (["--measure", "paper", "--contact-tol", "1e-6"], "--contact-tol", "applies to --measure converged"),
    (["--measure", "paper", "--angle-tol", "95"], "--angle-tol", "90 degrees"),
    (["--step", "-1"], "--step", "positive"),
])
def test_measure_option_errors_name_the_flag(argv, option, words):
    with pytest.raises(OptionError) as exc:
        _options(*argv)
    assert exc.value.option == option and words in exc.value.message, str(exc.value)


def test_measure_option_errors_exit_2_before_loading(capsys, monkeypatch):
    import handpinch.cli.evaluate as cli_evaluate

    monkeypatch.setattr(cli_evaluate, "load_from_args", lambda args: pytest.fail("loaded the hand"))
    assert main(["evaluate", "case1", "--samples", "4", "--quiet"]) == 2
    err = capsys.readouterr().err
    assert err.startswith("handpinch: error: --samples: ") and err.count("\n") == 1
    with pytest.raises(SystemExit) as usage:
        main(["evaluate", "case1", "--measure", "exact"])
    assert usage.value.code == 2


def test_the_paper_measure_from_the_command_line_is_the_python_apis(case1, capsys):
    from handpinch.evaluate import evaluate

    assert main(["evaluate", "case1", "--measure", "paper", "--step", "45", "--pinch", "alignment",
                 "--quiet", "--json", "-"]) == 0
    d = json.loads(capsys.readouterr().out)
    api = json.loads(evaluate(case1, step_deg=45, pinches=("alignment",)).to_json())
    assert d["measure"] == {"kind": "paper"} and d["results"] == api["results"]
    assert d["settings"] == api["settings"]


def _available(module: str) -> bool:
    try:
        return importlib.util.find_spec(module) is not None
    except ModuleNotFoundError:  # its package is missing too
        return False


@pytest.mark.skipif(not _available("handpinch.measure.runners"),
                    reason="the converged measure's searches (handpinch.measure.runners) are not installed")
def test_the_converged_measure_from_the_command_line(capsys):
    assert main(["evaluate", "case1", "--samples", "256", "--pinch", "alignment", "--json", "-", "--quiet"]) == 0
    d = json.loads(capsys.readouterr().out)
    assert d["measure"]["kind"] == "converged" and d["measure"]["ratio_is"] == "lower"
    assert d["measure"]["samples"] == 256
    digits = d["results"]["alignment"]
    assert digits
    for name, t in digits.items():
        assert t["evaluated"] == 256 and t["sample_set"] == "sobol", name
        assert t["ratio_low"] <= t["ratio"] <= t["ratio_high"], name
        assert t["stderr"] is not None and t["stderr"] >= 0, name


def test_jobs_do_not_change_the_results(tmp_path, capsys):
    """``--jobs 1`` and ``--jobs 2`` write the same masks (the thumb of Case 1 at Res 2 is
    104,976 configurations: several blocks)."""
    import numpy as np

    for jobs in (1, 2):
        assert main(["evaluate", "case1", "--res", "res2", "--measure", "paper", "--pinch", "alignment,tip",
                     "--quiet", "--jobs", str(jobs), "--out", str(tmp_path / f"j{jobs}")]) == 0
    capsys.readouterr()
    with np.load(tmp_path / "j1" / "results.npz", allow_pickle=False) as a, \
            np.load(tmp_path / "j2" / "results.npz", allow_pickle=False) as b:
        masks = [k for k in a.files if "/mask" in k or "/partner/" in k or "by_span" in k]
        assert masks and set(a.files) == set(b.files)
        for k in masks:
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)


def _children(pid: int) -> list[int]:
    try:
        with open(f"/proc/{pid}/task/{pid}/children", encoding="ascii") as fh:
            return [int(c) for c in fh.read().split()]
    except OSError:
        return []


@pytest.mark.skipif(not Path("/proc/self/task").is_dir(), reason="needs /proc")
def test_ctrl_c_stops_the_workers_and_writes_nothing(tmp_path):
    """SIGINT while the workers run: exit 130, one line, no worker left, no results file."""
    import os
    import signal
    import subprocess
    import sys
    import time

    out = tmp_path / "out"
    cmd = [sys.executable, "-m", "handpinch.cli", "evaluate", "case4", "--res", "res3", "--pinch", "alignment",
           "--measure", "paper", "--jobs", "2", "--quiet", "--out", str(out)]
    proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                            env={**os.environ, "PYTHONPATH": str(Path(__file__).resolve().parents[2] / "src")})
    deadline = time.monotonic() + 120
    workers: list[int] = []
    while time.monotonic() < deadline and proc.poll() is None and not workers:
        workers = _children(proc.pid)
        time.sleep(0.1)
    assert workers, "the evaluation never started its workers"
    proc.send_signal(signal.SIGINT)
    _, err = proc.communicate(timeout=60)
    assert proc.returncode == 130
    assert err.decode().strip().splitlines()[-1] == "handpinch: interrupted"
    assert "Traceback" not in err.decode()
    assert not (out / "results.npz").exists() and not (out / "results.json").exists()
    time.sleep(0.5)
    assert not [w for w in workers if Path(f"/proc/{w}").exists() and
                Path(f"/proc/{w}/stat").read_text().split()[2] != "Z"]

"""``handpinch view``: a page from results, bad input refused before any work, the point cap."""

from __future__ import annotations

import argparse

import pytest

from handpinch.cli import main as cli_main
from handpinch.cli.view import DEFAULT_MAX_POINTS, MAX_POINTS_ENV, max_points_from
from handpinch.errors import HandpinchError, OptionError
from handpinch.evaluate import evaluate
from handpinch.results import Evaluation
from handpinch.results_io import save_results

pytest.importorskip("meshcat")


@pytest.fixture(scope="module")
def evaluation(case4):
    """Case 4 on a coarse grid with loose tolerances, so that every pinch has detections."""
    return evaluate(case4, pinches=["alignment", "tip", "lateral"], step_deg=30.0,
                    eps=2e-3, lateral_eps=0.02, tip_eps=0.02)


def test_view_command_writes_a_page_and_rejects_bad_input(evaluation, tmp_path, capsys):
    results = tmp_path / "results.npz"
    save_results(evaluation, results)
    out = tmp_path / "sub" / "case4.html"
    assert cli_main(["view", "case4", "--results", str(results), "--static", str(out)]) == 0
    assert out.stat().st_size > 500_000 and "/handpinch/postures/" in out.read_text(encoding="utf-8")
    assert "at most 20,000 per cloud" in capsys.readouterr().err
    assert cli_main(["view", "case4", "--results", str(tmp_path / "missing.npz"), "--static", str(out)]) == 2
    assert "missing.npz" in capsys.readouterr().err
    assert cli_main(["view", "case1", "--results", str(results), "--static", str(out)]) == 2
    err = capsys.readouterr().err  # from Evaluation.check_hand where it exists, else the viewer
    assert "another hand" in err or "case4" in err
    assert cli_main(["view", "case4", "--static", str(tmp_path)]) == 2
    assert cli_main(["view", "case4", "--max-points", "0", "--static", str(out)]) == 2
    assert "--max-points" in capsys.readouterr().err
    assert cli_main(["view", "case4", "--port", "70000"]) == 2
    assert "--port: must be in 0..65535" in capsys.readouterr().err


def test_view_command_asks_the_results_to_check_the_hand(evaluation, tmp_path, monkeypatch):
    results = tmp_path / "results.npz"
    save_results(evaluation, results)
    checked = []

    def check_hand(self, hand):
        checked.append(hand.name)
        raise HandpinchError(f"results are for {self.hand}, not {hand.name}")

    monkeypatch.setattr(Evaluation, "check_hand", check_hand, raising=False)
    assert cli_main(["view", "case4", "--results", str(results), "--static", str(tmp_path / "x.html")]) == 2
    assert checked == ["case4"] and not (tmp_path / "x.html").exists()


def test_point_cap_from_the_flag_then_the_environment_then_the_default(monkeypatch):
    monkeypatch.delenv(MAX_POINTS_ENV, raising=False)
    assert max_points_from(argparse.Namespace(max_points=None)) == 20_000
    assert max_points_from(argparse.Namespace()) == 20_000
    monkeypatch.setenv(MAX_POINTS_ENV, "1234")
    assert max_points_from(argparse.Namespace(max_points=None)) == 1234
    assert max_points_from(argparse.Namespace(max_points=77)) == 77  # the flag wins
    assert max_points_from(argparse.Namespace(max_points=1)) == 1
    for bad in (0, -5):
        with pytest.raises(OptionError, match="--max-points"):
            max_points_from(argparse.Namespace(max_points=bad))
    for bad in ("0", "-3", "many", "1.5"):
        monkeypatch.setenv(MAX_POINTS_ENV, bad)
        with pytest.raises(OptionError, match=MAX_POINTS_ENV):
            max_points_from(argparse.Namespace(max_points=None))


def test_default_cap_is_the_viewers():
    from handpinch.viz import DEFAULT_MAX_POINTS as VIEWER_DEFAULT

    assert DEFAULT_MAX_POINTS == VIEWER_DEFAULT


def _frames(page: str) -> dict:
    import json

    return json.loads(page.split('id="handpinch-frames">')[1].split("</script>")[0])


def test_view_posture_browser_page(evaluation, tmp_path, capsys):
    results = tmp_path / "results.npz"
    save_results(evaluation, results)
    out = tmp_path / "tip.html"
    args = ["view", "case4", "--results", str(results), "--pinch", "tip", "--max-points", "500", "--static", str(out)]
    assert cli_main([*args, "--postures", "5", "--partner", "ring", "--frame", "2"]) == 0
    assert "5 frames in the posture browser" in capsys.readouterr().err
    frames = _frames(out.read_text(encoding="utf-8"))
    assert frames["start"] == 2 and len(frames["frames"]) == 5
    assert all("with ring" in f["title"] for f in frames["frames"])
    for bad, flag in ((["--postures", "5", "--frame", "5"], "--frame"), (["--postures", "0"], "--postures"),
                      (["--partner", "ring"], "--partner"), (["--span", "0.4"], "--span"),
                      (["--postures", "3", "--partner", "pinky"], "pinky")):
        assert cli_main([*args, *bad]) == 2, bad
        assert flag in capsys.readouterr().err
    # Options of the evaluation view runs for hands without --results are refused with them.
    assert cli_main([*args, "--samples", "64"]) == 2
    assert "--samples: shapes the evaluation of hands given without --results" in capsys.readouterr().err


def test_view_compares_hands_side_by_side(evaluation, case1, tmp_path, capsys):
    r4, r1 = tmp_path / "r4.npz", tmp_path / "r1.npz"
    save_results(evaluation, r4)
    ev1 = evaluate(case1, pinches=["tip"], step_deg=30.0, tip_eps=0.02)
    save_results(ev1, r1)
    out = tmp_path / "both.html"
    base = ["view", "case1", "case4", "--max-points", "300", "--static", str(out)]
    assert cli_main([*base, "--results", str(r1), "--results", str(r4)]) == 0
    page = out.read_text(encoding="utf-8")
    assert "/handpinch/case1/hand/" in page and "/handpinch/case4/detections/tip/" in page
    assert f"{100 * ev1.pinches['tip'].digits['thumb'].ratio:.2f} %" in page
    assert cli_main(base) == 0  # no results: the hands alone
    assert cli_main([*base, "--results", str(r4)]) == 2
    assert "once per HAND" in capsys.readouterr().err
    assert cli_main([*base, "--results", str(r4), "--results", str(r1)]) == 2  # swapped: refused
    assert cli_main([*base, "--results", str(r1), "--results", str(r4), "--postures", "3"]) == 2
    assert "--postures: the posture browser shows one hand" in capsys.readouterr().err

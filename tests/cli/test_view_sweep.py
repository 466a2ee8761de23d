"""``handpinch view --sweep DIR [--key KEY]``: a sweep's candidate rebuilt from its record."""

from __future__ import annotations

import html
import json
import re
import shutil
from pathlib import Path

import pytest

from handpinch.cli import main as cli_main
from handpinch.errors import OptionError, ResultsError
from handpinch.sweep import read_sweep
from handpinch.sweep.candidate import NEAR, find_candidate, rebuild, resolve_key, sweep_file
from handpinch.sweep.table import objective_value

pytest.importorskip("distributed")
pytest.importorskip("pandas")
pytest.importorskip("pyarrow")

ROOT = Path(__file__).resolve().parents[2]

#: Three candidates of Case 4 on a coarse grid, with the paper's hand length held by a spec.
SWEEP = f"""
model: {ROOT / "xacro" / "hand.xacro"}
args: {{finger_dof: 4, thumb_dof: 5}}
parameters:
  finger_a3: {{values: [0.19, 0.23, 0.27]}}
evaluate: {{pinches: [alignment, tip], step: 30, spec: {ROOT / "examples" / "paper_hand_length.yaml"}}}
objectives:
  tip_half: {{pinch: tip, digit: thumb, span: 0.5}}
  align: {{pinch: alignment, digit: fingers}}
"""


@pytest.fixture(scope="module")
def sweep_dir(tmp_path_factory) -> Path:
    folder = tmp_path_factory.mktemp("view_sweep")
    (folder / "s.yaml").write_text(SWEEP, encoding="utf-8")
    out = folder / "out"
    assert cli_main(["sweep", str(folder / "s.yaml"), "--out", str(out), "--workers", "1", "--quiet"]) == 0
    return out


def _keys(out: Path) -> list[str]:
    return sorted(p.stem for p in (out / "candidates").glob("*.json"))


def test_without_a_key_lists_the_best_candidates_in_the_reports_order(sweep_dir, capsys):
    assert cli_main(["view", "--sweep", str(sweep_dir)]) == 0
    listed = re.findall(r"^\s+#\d+ ([0-9a-f]{20})", capsys.readouterr().out, flags=re.M)
    # The report is the authority on the ranking: its table of best candidates, in its order.
    page = (sweep_dir / "report.html").read_text(encoding="utf-8")
    best = page[page.index("<h2>Best candidates"):]
    reported = [html.unescape(k) for k in re.findall(r"<td>([0-9a-f]{20})</td>", best)]
    assert len(listed) == 3 and listed == reported
    goal = sweep_file(sweep_dir)[0][0]
    values = [objective_value(find_candidate(sweep_dir, k).record, goal) for k in listed]
    assert values == sorted(values, reverse=True) and len(set(values)) > 1


def test_a_key_prefix_opens_the_candidate_rebuilt_as_the_worker_built_it(sweep_dir, tmp_path, capsys):
    pytest.importorskip("meshcat")
    from handpinch.evaluate import evaluate

    key = _keys(sweep_dir)[1]
    page = tmp_path / "c.html"
    assert cli_main(["view", "--sweep", str(sweep_dir), "--key", key[:8], "--static", str(page)]) == 0
    err = capsys.readouterr().err
    notes = [line for line in err.splitlines() if "not masks" in line]
    assert len(notes) == 1 and key in notes[0]
    text = page.read_text(encoding="utf-8")
    assert "sweep candidate #" in text and key in text and "tip: thumb" in text
    # The record's model text and spec give the hand whose evaluation is the record's.
    candidate = find_candidate(sweep_dir, key[:8])
    hand = rebuild(candidate, tmp_path / "hand")
    record = candidate.record
    assert hand.hand_length == record["hand"]["hand_length"] == 1.0
    spec = read_sweep(sweep_dir.parent / "s.yaml")
    ev = evaluate(hand, pinches=spec.pinches, **spec.options)
    assert json.loads(ev.to_json())["results"] == record["results"]


def test_unknown_and_ambiguous_keys_are_one_line_naming_near_keys(sweep_dir, tmp_path, capsys):
    out = tmp_path / "copy"
    shutil.copytree(sweep_dir, out)
    source = json.loads((out / "candidates" / f"{_keys(out)[0]}.json").read_text())
    for k in range(NEAR + 2):  # more keys sharing a prefix than the message names
        fake = f"abcd{k}" + "0" * 15
        (out / "candidates" / f"{fake}.json").write_text(json.dumps({**source, "key": fake}))
    assert cli_main(["view", "--sweep", str(out), "--key", "abcd", "--static", str(tmp_path / "x.html")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "--key" in err and "ambiguous" in err
    assert len(re.findall(r"abcd\d0{15}", err)) == NEAR
    assert cli_main(["view", "--sweep", str(out), "--key", "abce9", "--static", str(tmp_path / "x.html")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "no candidate 'abce9'" in err
    assert 1 <= len(re.findall(r"[0-9a-f]{20}", err)) <= NEAR and "abcd0" in err  # the nearest first
    assert resolve_key(out, "abcd3") == "abcd3" + "0" * 15
    with pytest.raises(OptionError, match="--key"):
        resolve_key(out, "zzz")


def test_a_record_without_model_text_says_to_rerun_the_sweep(sweep_dir, tmp_path, capsys):
    out = tmp_path / "old"
    shutil.copytree(sweep_dir, out)
    key = _keys(out)[0]
    path = out / "candidates" / f"{key}.json"
    record = json.loads(path.read_text())
    for field in ("model_text", "model_file", "spec_text", "index"):
        record.pop(field)
    path.write_text(json.dumps(record))
    with pytest.raises(ResultsError, match="run the sweep again"):
        rebuild(find_candidate(out, key), tmp_path / "hand")
    pytest.importorskip("meshcat")
    assert cli_main(["view", "--sweep", str(out), "--key", key, "--static", str(tmp_path / "x.html")]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and key in err and "run the sweep again" in err
    assert not (tmp_path / "x.html").exists()


@pytest.mark.parametrize("extra, option", [
    (["case4"], "--sweep"),
    (["--results", "r.npz"], "--results"),
    (["--spec", "s.yaml"], "--spec"),
    (["--postures", "5"], "--postures"),
])
def test_options_that_name_another_hand_are_refused(sweep_dir, extra, option, capsys):
    key = _keys(sweep_dir)[0]
    assert cli_main(["view", *extra, "--sweep", str(sweep_dir), "--key", key]) == 2
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and f"error: {option}:" in err


def test_key_without_sweep_and_a_folder_that_is_no_sweep(tmp_path, capsys):
    assert cli_main(["view", "--key", "abc"]) == 2
    assert "--key: needs --sweep" in capsys.readouterr().err
    assert cli_main(["view", "--sweep", str(tmp_path)]) == 2
    assert "not a sweep folder" in capsys.readouterr().err
    assert cli_main(["view", "--sweep", str(tmp_path / "none"), "--key", "a"]) == 2
    assert "no such folder" in capsys.readouterr().err
    assert cli_main(["view"]) == 2
    assert "HAND" in capsys.readouterr().err


def test_the_record_alone_is_enough_to_open_a_candidate(sweep_dir, tmp_path, capsys):
    pytest.importorskip("meshcat")
    out = tmp_path / "moved"
    shutil.copytree(sweep_dir, out, ignore=shutil.ignore_patterns("sweep.yaml", "models", "*.parquet"))
    key = _keys(out)[2]
    assert cli_main(["view", "--sweep", str(out), "--key", key, "--static", str(tmp_path / "x.html")]) == 0
    assert key in (tmp_path / "x.html").read_text(encoding="utf-8")
    capsys.readouterr()
    assert cli_main(["view", "--sweep", str(out)]) == 2  # the ranking needs the sweep's objectives
    err = capsys.readouterr().err.strip()
    assert "\n" not in err and "sweep.yaml" in err


def test_two_keys_put_two_candidates_side_by_side(sweep_dir, tmp_path, capsys):
    pytest.importorskip("meshcat")
    first, second = _keys(sweep_dir)[:2]
    page = tmp_path / "both.html"
    assert cli_main(["view", "--sweep", str(sweep_dir), "--key", first[:8], "--key", second[:8],
                     "--static", str(page)]) == 0
    err = capsys.readouterr().err
    assert first in err and second in err
    text = page.read_text(encoding="utf-8")
    # One legend per candidate, each naming its candidate and its ratios.
    assert text.count("sweep candidate #") == 2 and first in text and second in text
    assert text.count("tip: thumb") >= 2

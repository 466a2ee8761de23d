"""One candidate = one task: a failing candidate records its status and one-line error."""

from __future__ import annotations

import json
import os

from handpinch.build import render_xacro
from handpinch.sweep.task import Task, run_task

from .conftest import XACRO


def test_a_good_candidate_gives_the_ratios_of_evaluate():
    from handpinch.evaluate import evaluate
    from handpinch.load import load_hand

    text = render_xacro(XACRO, {"finger_dof": "3", "thumb_dof": "4"})
    record = run_task(Task("k", "hand.urdf", text, None, ("tip",), {"step_deg": 45, "resolution": None}))
    assert record["status"] == "ok" and record["error"] is None
    ev = evaluate(load_hand("case1"), pinches=["tip"], step_deg=45)
    assert record["results"] == json.loads(ev.to_json())["results"]
    assert record["peak_rss_mb"] > 0 and record["seconds"] > 0
    json.dumps(record, allow_nan=False)  # a plain, strict JSON record


def test_a_bad_model_is_a_failed_record_with_one_line():
    record = run_task(Task("k", "hand.urdf", "<robot name='x'><link name='a'/>", None, ("tip",), {}))
    assert record["status"] == "failed"
    assert "\n" not in record["error"] and "hand.urdf" in record["error"]
    assert "handpinch-sweep-" not in record["error"]  # the worker's temporary folder is not named


def test_a_hand_without_a_thumb_is_recorded_not_raised():
    text = ("<robot name='x'><link name='palm'/><link name='l1'/><joint name='j1' type='revolute'>"
            "<parent link='palm'/><child link='l1'/><axis xyz='0 0 1'/>"
            "<limit lower='-1' upper='1' effort='1' velocity='1'/></joint></robot>")
    record = run_task(Task("k", "one.urdf", text, None, ("alignment",), {"step_deg": 45, "resolution": None}))
    assert record["status"] in ("ok", "failed")
    if record["status"] == "failed":
        assert record["error"] and "\n" not in record["error"]
    else:
        assert "not_applicable" in record["results"]["alignment"]


def test_a_record_gives_wall_and_cpu_time():
    text = render_xacro(XACRO, {"finger_dof": "3", "thumb_dof": "4"})
    record = run_task(Task("k", "hand.urdf", text, None, ("tip",), {"step_deg": 45, "resolution": None}))
    # CPU time is this process's: at most the wall time on each core numpy's threads may use.
    assert 0 < record["cpu_seconds"] <= (os.cpu_count() or 1) * record["seconds"] + 0.05

"""The terminal summary of an evaluation."""

from __future__ import annotations

import math

from handpinch.evaluate import evaluate
from handpinch.report.tables import evaluation_table


def test_summary_header_names_both_tolerances_briefly(case1):
    angle = 1 - math.cos(math.radians(1.0))
    ev = evaluate(case1, step_deg=45, pinches=("alignment", "tip"), eps=angle, tip_eps=1e-3,
                  lateral_eps=1e-3)
    header = evaluation_table(ev).splitlines()[0]
    assert f"eps {angle:.4g}  distance tol 0.001 HL" in header
    assert repr(angle) not in header
    paper = evaluation_table(evaluate(case1, step_deg=45, pinches=("alignment",))).splitlines()[0]
    assert "eps 1e-05  (" in paper and "distance" not in paper

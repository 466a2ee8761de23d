"""The terminal summary of a converged-measure evaluation: ratio ± standard error [bounds]."""

from __future__ import annotations

import re

import numpy as np

from handpinch.grid import JointGrid
from handpinch.report.tables import evaluation_table, fmt_bounds
from handpinch.results import DigitResult, Evaluation, PinchResult
from handpinch.settings import Settings


def test_fmt_bounds():
    assert fmt_bounds(0.1234, 0.0028, 0.1234, 0.151) == "12.34 ± 0.28 % [12.34, 15.10]"
    assert fmt_bounds(0.5, float("nan"), 0.5, 0.75) == "50.00 % [50.00, 75.00]"
    assert fmt_bounds(float("nan"), float("nan"), float("nan"), float("nan")) == "-"


def _evaluation(case1, samples):
    rng = np.random.default_rng(1)
    settings = Settings(measure="converged", samples=samples, seed=5)
    digits = {}
    for name in ("thumb", "index"):
        d = case1.digit(name)
        grid = JointGrid.for_digit(d, "res1")
        n = samples or grid.size
        mask = rng.random(n) < 0.2
        kwargs = {}
        if samples:
            lo, hi = np.asarray(d.lower), np.asarray(d.upper)
            kwargs = {"samples": lo + rng.random((n, lo.size)) * (hi - lo),
                      "replicate": np.repeat(np.arange(16, dtype=np.int16), n // 16)}
        digits[name] = DigitResult(name, grid, mask, n, possible=mask | (rng.random(n) < 0.3), **kwargs)
    pinch = PinchResult("alignment", settings.for_pinch("alignment"), digits, measure="converged")
    return Evaluation(case1.name, {}, settings, {"alignment": pinch}, {"total": 2.0})


def test_converged_rows_show_ratio_stderr_and_bounds(case1):
    ev = _evaluation(case1, 320)
    text = evaluation_table(ev)
    header, *lines = text.splitlines()
    assert "measure converged: 320 Sobol samples per digit (16 replicates, seed 5)" in header
    assert "eps" not in header
    for name, r in ev.pinches["alignment"].digits.items():
        row = next(line for line in lines if line.startswith(name))
        cell = re.search(r"(\d+\.\d\d) ± (\d+\.\d\d) % \[(\d+\.\d\d), (\d+\.\d\d)\]", row)
        assert cell, row
        ratio, err, low, high = map(float, cell.groups())
        assert (ratio, err, low, high) == tuple(round(100 * v, 2) for v in (r.ratio, r.stderr, r.ratio_low,
                                                                            r.ratio_high))
        assert low <= high and f"{r.detected:,}" in row


def test_converged_on_the_grid_has_no_stderr(case1):
    text = evaluation_table(_evaluation(case1, None))
    assert "each digit's grid res1 as its sample set" in text.splitlines()[0]
    assert "±" not in text and re.search(r"\d+\.\d\d % \[\d+\.\d\d, \d+\.\d\d\]", text)

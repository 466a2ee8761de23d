"""The results table: one row per candidate, from the records in ``DIR/candidates``.

Columns: ``index``, ``key``, ``model``, ``status``, ``error``, one column per varied parameter,
then per pinch and digit ``PINCH.DIGIT.ratio`` / ``.detected`` / ``.evaluated`` (with the
converged measure also ``.ratio_high``, the upper bound, and ``.stderr``) and, for lateral and
tip pinch, ``PINCH.DIGIT.span_S`` (the ratio at span S hand lengths; ``.stderr`` beside it); the
objectives as ``objective.NAME``; ``hand_length``, ``seconds``, ``seconds.cpu``, ``seconds.STAGE``,
``peak_rss_mb`` and ``worker``. Objectives are computed here from the records, so changing
them in the sweep file recomputes nothing. A candidate without a record (not run yet, or
interrupted) has ``status`` ``missing``.
"""

from __future__ import annotations

import math
from pathlib import Path
from typing import Any

from .._optional import require
from .engine import Planned, read_record
from .spec import FINGERS, Objective, SweepSpec

#: Columns that differ between two runs of the same sweep (who computed what, and how fast).
RUN_COLUMNS_PREFIXES = ("seconds", "peak_rss_mb", "worker")


def rows(spec: SweepSpec, planned: list[Planned], out: Path) -> list[dict[str, Any]]:
    """One plain row per candidate, in the sweep's order."""
    table = []
    for p in planned:
        record = read_record(out, p.key) or {"status": "missing", "error": None}
        row: dict[str, Any] = {"index": p.candidate.index, "key": p.key, "model": p.candidate.model.name,
                               "status": record.get("status"), "error": record.get("error")}
        row.update(p.candidate.params)
        row.update(_ratios(record))
        for o in spec.objectives:
            row[f"objective.{o.name}"] = objective_value(record, o)
        row["hand_length"] = (record.get("hand") or {}).get("hand_length")
        row["seconds"] = record.get("seconds")
        row["seconds.cpu"] = record.get("cpu_seconds")
        for stage, s in (record.get("timing_s") or {}).items():
            row[f"seconds.{stage}"] = s
        row["peak_rss_mb"] = record.get("peak_rss_mb")
        row["worker"] = record.get("worker")
        table.append(row)
    return table


def _ratios(record: dict[str, Any]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    spans = record.get("spans_hl") or {}
    for pinch, digits in (record.get("results") or {}).items():
        if "not_applicable" in digits:
            continue
        for digit, t in digits.items():
            base = f"{pinch}.{digit}"
            out[f"{base}.ratio"] = _num(t.get("ratio"))
            out[f"{base}.detected"] = t.get("detected")
            out[f"{base}.evaluated"] = t.get("evaluated")
            if "ratio_high" in t:  # the converged measure: its upper bound and error bar
                out[f"{base}.ratio_high"] = _num(t.get("ratio_high"))
                out[f"{base}.stderr"] = _num(t.get("stderr"))
            errors = t.get("by_span_stderr") or ()
            for i, (s, count) in enumerate(zip(spans.get(pinch, ()), t.get("by_span", ()), strict=False)):
                out[f"{base}.span_{s:.6g}"] = count / t["evaluated"] if t.get("evaluated") else math.nan
                if i < len(errors):
                    out[f"{base}.span_{s:.6g}.stderr"] = _num(errors[i])
    return out


def objective_value(record: dict[str, Any], objective: Objective) -> float:
    """An objective of one record; NaN where the candidate failed or lacks the pinch or digit."""
    result = (record.get("results") or {}).get(objective.pinch)
    if not result or "not_applicable" in result:
        return math.nan
    names = [d for d in result if d != "thumb"] if objective.digit == FINGERS else [objective.digit]
    values = []
    for name in names:
        t = result.get(name)
        if not t or not t.get("evaluated"):
            return math.nan
        if objective.span is None:
            values.append(t["detected"] / t["evaluated"])
            continue
        spans = (record.get("spans_hl") or {}).get(objective.pinch, [])
        at = [i for i, s in enumerate(spans) if abs(s - objective.span) <= 1e-9]
        if not at:
            return math.nan
        values.append(t["by_span"][at[0]] / t["evaluated"])
    return sum(values) / len(values) if values else math.nan


def frame(spec: SweepSpec, planned: list[Planned], out: Path):
    """The table as a pandas DataFrame."""
    pd = require("pandas", "sweep")
    return pd.DataFrame(rows(spec, planned, out))


def write_table(spec: SweepSpec, planned: list[Planned], out: Path) -> Path:
    """Write ``out/results.parquet`` (pandas + pyarrow) and return its path."""
    require("pyarrow", "sweep")
    df = frame(spec, planned, out)
    path = out / "results.parquet"
    tmp = path.with_name(".results.parquet.tmp")
    df.to_parquet(tmp, index=False, engine="pyarrow")
    tmp.replace(path)
    return path


def _num(value: Any) -> float:
    return math.nan if value is None else float(value)

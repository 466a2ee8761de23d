"""The sweep report: ``DIR/report.html`` with each parameter against each objective, the Pareto
front of two objectives (its candidates labelled) and a table of the best candidates.

Figures are ``matplotlib.figure.Figure`` objects rendered through Agg (no pyplot, no GUI);
matplotlib is the ``[report]`` extra. The front is computed by ``pareto_front``, a pure
function of the objective values.
"""

from __future__ import annotations

import html
import math
from pathlib import Path
from typing import Any

import numpy as np

from .._optional import require
from ..files import write_atomic
from .engine import Planned
from .spec import Objective, SweepSpec
from .table import rows

#: Candidates shown in the best-candidates table.
BEST_SHOWN = 15
DPI = 110


def pareto_front(values: np.ndarray, goals: tuple[str, str]) -> np.ndarray:
    """Mask of the non-dominated rows of ``values`` (N x 2); NaN rows are never on the front.

    A row is dominated when another is at least as good in both objectives and better in one;
    ``goals`` says for each column whether larger (``max``) or smaller (``min``) is better.
    """
    v = np.asarray(values, dtype=float).copy()
    for k, goal in enumerate(goals):
        if goal == "min":
            v[:, k] = -v[:, k]
    ok = ~np.isnan(v).any(axis=1)
    front = np.zeros(len(v), dtype=bool)
    for i in np.flatnonzero(ok):
        others = v[ok]
        dominated = np.any(np.all(others >= v[i], axis=1) & np.any(others > v[i], axis=1))
        front[i] = not dominated
    return front


def write_report(spec: SweepSpec, planned: list[Planned], out: Path) -> Path:
    """Write ``out/report.html`` and its PNGs from the records in ``out``; return the page's path."""
    figure = require("matplotlib.figure", "report")
    table = rows(spec, planned, out)
    ok = [r for r in table if r["status"] == "ok"]
    parts = [f"<h1>Sweep {html.escape(spec.path.name)}</h1>",
             f"<p>{len(table)} candidates: {len(ok)} evaluated, "
             f"{sum(r['status'] == 'failed' for r in table)} failed, "
             f"{sum(r['status'] == 'missing' for r in table)} not computed yet. "
             f"Pinches: {', '.join(spec.pinches)}; design: {spec.design}.</p>"]
    params = [p.name for p in spec.parameters if all(_is_num(r.get(p.name)) for r in ok)]
    if ok and params and spec.objectives:
        _save(_parameter_figure(figure, ok, params, spec.objectives), out / "parameters.png")
        parts.append('<h2>Parameters against objectives</h2><img src="parameters.png" alt="parameters">')
    front_keys: set[str] = set()
    if ok and spec.pareto:
        fig, front_keys = _pareto_figure(figure, ok, spec)
        _save(fig, out / "pareto.png")
        a, b = spec.pareto
        parts.append(f"<h2>Pareto front: {html.escape(a)} and {html.escape(b)}</h2>"
                     '<img src="pareto.png" alt="Pareto front">')
    parts.append(_best_table(ok, spec, front_keys))
    failed = [r for r in table if r["status"] == "failed"]
    if failed:
        parts.append("<h2>Failed candidates</h2><ul>" + "".join(
            f"<li>#{r['index']} {html.escape(r['key'])}: {html.escape(str(r['error']))}</li>" for r in failed)
            + "</ul>")
    page = out / "report.html"
    write_atomic(page, _PAGE.format(title=html.escape(spec.path.stem), body="\n".join(parts)))
    return page


def _is_num(value: Any) -> bool:
    return isinstance(value, int | float) and not isinstance(value, bool)


def _objective_label(o: Objective) -> str:
    span = f" at {o.span:g} HL" if o.span is not None else ""
    return f"{o.name}: {o.pinch} {o.digit}{span} ({o.goal})"


def _parameter_figure(figure, ok: list[dict], params: list[str], objectives: tuple[Objective, ...]):
    n, m = len(params), len(objectives)
    fig = figure.Figure(figsize=(3.2 * m + 0.5, 2.6 * n + 0.5), dpi=DPI, layout="constrained")
    axes = np.atleast_2d(fig.subplots(n, m, squeeze=False))
    for i, p in enumerate(params):
        x = np.array([r[p] for r in ok], dtype=float)
        for j, o in enumerate(objectives):
            ax = axes[i, j]
            ax.scatter(x, [r[f"objective.{o.name}"] for r in ok], s=14, color="#3366aa", alpha=0.8)
            ax.set_xlabel(p)
            ax.set_ylabel(o.name)
            ax.grid(alpha=0.3)
    return fig


def _pareto_figure(figure, ok: list[dict], spec: SweepSpec):
    assert spec.pareto is not None
    by_name = {o.name: o for o in spec.objectives}
    a, b = (by_name[n] for n in spec.pareto)
    values = np.array([[r[f"objective.{a.name}"], r[f"objective.{b.name}"]] for r in ok], dtype=float)
    front = pareto_front(values, (a.goal, b.goal))
    fig = figure.Figure(figsize=(7.5, 5.5), dpi=DPI, layout="constrained")
    ax = fig.subplots()
    ax.scatter(values[~front, 0], values[~front, 1], s=16, color="#b0b0b0", label="candidates")
    order = np.argsort(values[front, 0])
    pts = values[front][order]
    ax.plot(pts[:, 0], pts[:, 1], "-o", color="#cc3311", ms=5, label="Pareto front")
    labels: dict[tuple[float, float], list[str]] = {}  # candidates at one point share a label
    for r, (x, y) in zip([ok[i] for i in np.flatnonzero(front)[order]], pts, strict=True):
        labels.setdefault((float(x), float(y)), []).append(f"#{r['index']}")
    for (x, y), names in labels.items():
        ax.annotate(" ".join(names), (x, y), textcoords="offset points", xytext=(4, 4), fontsize=8)
    ax.set_xlabel(_objective_label(a))
    ax.set_ylabel(_objective_label(b))
    ax.grid(alpha=0.3)
    ax.legend(loc="best", fontsize=8)
    return fig, {ok[i]["key"] for i in np.flatnonzero(front)}


def _best_table(ok: list[dict], spec: SweepSpec, front_keys: set[str]) -> str:
    if not ok or not spec.objectives:
        return ""
    first = spec.objectives[0]
    sign = -1.0 if first.goal == "max" else 1.0

    def rank(r: dict) -> float:
        v = r[f"objective.{first.name}"]
        return math.inf if v is None or math.isnan(v) else sign * v

    best = sorted(ok, key=lambda r: (rank(r), r["index"]))[:BEST_SHOWN]
    cols = ["index", "key", "model", *(p.name for p in spec.parameters),
            *(f"objective.{o.name}" for o in spec.objectives)]
    head = "".join(f"<th>{html.escape(c.removeprefix('objective.'))}</th>" for c in cols) + "<th>front</th>"
    body = "".join(
        "<tr>" + "".join(f"<td>{html.escape(_cell(r.get(c)))}</td>" for c in cols)
        + f"<td>{'yes' if r['key'] in front_keys else ''}</td></tr>" for r in best)
    return (f"<h2>Best candidates by {html.escape(first.name)}</h2>"
            f"<p>Open a candidate with <code>handpinch view --sweep DIR --key KEY</code> (a unique prefix of "
            f"its key will do).</p>"
            f"<table><tr>{head}</tr>{body}</table>")


def _cell(value: Any) -> str:
    if isinstance(value, float):
        return "" if math.isnan(value) else f"{value:.4g}"
    return "" if value is None else str(value)


def _save(fig, path: Path) -> None:
    tmp = path.with_name(f".{path.name}.tmp.png")
    fig.savefig(tmp, dpi=DPI)
    tmp.replace(path)


_PAGE = """<!DOCTYPE html>
<html><head><meta charset="utf-8"><title>{title}</title>
<style>body{{font-family:sans-serif;margin:2em;max-width:1100px}} img{{max-width:100%}}
table{{border-collapse:collapse}} td,th{{border:1px solid #ccc;padding:3px 8px;font-size:13px}}</style>
</head><body>
{body}
</body></html>
"""

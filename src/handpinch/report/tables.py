"""Tables as data, rendered as terminal text, Markdown or HTML (formatting only, no algorithm)."""

from __future__ import annotations

import html
import math
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..results import PINCH_TITLES, Evaluation, replicate_stderr


@dataclass(frozen=True)
class Table:
    """A titled table of already-formatted cells.

    Attributes
    ----------
    title : heading; columns : column names; rows : rows of cell strings.
    note : a sentence under the table (settings, units, readings).
    mismatches : row indices whose ours/paper values differ (highlighted in HTML).
    """

    title: str
    columns: Sequence[str]
    rows: Sequence[Sequence[str]]
    note: str = ""
    mismatches: frozenset[int] = field(default_factory=frozenset)

    def to_text(self) -> str:
        """Aligned plain text for the terminal."""
        widths = [max(len(str(c)), *(len(r[k]) for r in self.rows)) if self.rows else len(str(c))
                  for k, c in enumerate(self.columns)]
        def line(cells):
            return "  ".join(c.ljust(w) if k == 0 else c.rjust(w) for k, (c, w) in enumerate(zip(cells, widths, strict=True)))
        out = [self.title, line(self.columns), "  ".join("-" * w for w in widths)]
        out += [line(r) for r in self.rows]
        if self.note:
            out.append(self.note)
        return "\n".join(out)

    def to_markdown(self) -> str:
        """A GitHub-flavoured Markdown table with its title and note."""
        out = [f"### {self.title}", "", "| " + " | ".join(self.columns) + " |",
               "|" + "|".join("---" if k == 0 else "---:" for k in range(len(self.columns))) + "|"]
        out += ["| " + " | ".join(r) + " |" for r in self.rows]
        if self.note:
            out += ["", self.note]
        return "\n".join(out) + "\n"

    def to_html(self) -> str:
        """An HTML table with its title and note; mismatching rows get class ``diff``."""
        head = "".join(f"<th>{html.escape(c)}</th>" for c in self.columns)
        diff = ' class="diff"'
        body = "".join(
            f"<tr{diff if i in self.mismatches else ''}>"
            + "".join(f"<td>{html.escape(c)}</td>" for c in r) + "</tr>"
            for i, r in enumerate(self.rows)
        )
        note = f"<p class='note'>{html.escape(self.note)}</p>" if self.note else ""
        return f"<h3>{html.escape(self.title)}</h3><table><thead><tr>{head}</tr></thead><tbody>{body}</tbody></table>{note}"


def fmt_count(x: float | int | None) -> str:
    """Thousands separators; a dash for missing values."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return f"{int(round(x)):,}"


def fmt_percent(x: float | None, digits: int = 2) -> str:
    """A percentage with fixed decimals; a dash for missing values."""
    if x is None or (isinstance(x, float) and math.isnan(x)):
        return "-"
    return f"{x:.{digits}f}"


def comparison_table(
    title: str,
    paper: Mapping[str, Mapping[str, float]],
    ours: Mapping[str, Mapping[str, float]],
    *,
    percent: bool = False,
    note: str = "",
    tolerance: float = 0.0,
) -> Table:
    """Paper vs ours, cell by cell: one row per (case, digit) with the difference.

    Parameters
    ----------
    paper, ours : ``case -> digit -> value`` (counts, or percentages with ``percent``).
    tolerance : differences up to this are not flagged as mismatches.
    """
    rows: list[list[str]] = []
    bad: set[int] = set()
    fmt = fmt_percent if percent else fmt_count
    for case, digits in paper.items():
        for digit, p in digits.items():
            o = ours.get(case, {}).get(digit)
            diff = None if o is None else o - p
            if diff is not None and abs(diff) > tolerance:
                bad.add(len(rows))
            dtxt = "-" if diff is None else (f"{diff:+.2f}" if percent else f"{int(round(diff)):+,}")
            match = "" if diff is None else ("yes" if abs(diff) <= tolerance else "no")
            rows.append([case, digit, fmt(p), fmt(o), dtxt, match])
    unit = " (%)" if percent else ""
    columns = ["case", "digit", f"paper{unit}", f"ours{unit}", "difference", "match"]
    return Table(title, columns, rows, note, frozenset(bad))


def fmt_bounds(ratio: float, stderr: float, low: float, high: float, digits: int = 2) -> str:
    """A converged-measure ratio as ``12.34 ± 0.28 % [12.34, 15.10]`` (ratio ± standard error
    [lower, upper bound], percent, from fractions); no ``±`` without a standard error."""
    if math.isnan(ratio):
        return "-"
    err = "" if math.isnan(stderr) else f" ± {fmt_percent(100 * stderr, digits)}"
    return (f"{fmt_percent(100 * ratio, digits)}{err} % "
            f"[{fmt_percent(100 * low, digits)}, {fmt_percent(100 * high, digits)}]")


def evaluation_table(ev: Evaluation) -> str:
    """Terminal summary of an Evaluation: per pinch and digit, evaluated, detected and ratio.

    Results of the converged measure show each ratio with its standard error and bounds.
    """
    grid = ev.settings.grid
    res = grid.resolution or f"step {grid.step_deg:g} deg"
    if ev.settings.measure.kind == "converged":
        parts = [_converged_header(ev, res)]
    else:
        eps = ev.settings.alignment.eps
        # The distance tolerance is named only where --angle-tol or --distance-tol set it apart.
        distances = {ev.settings.lateral.eps_hl, ev.settings.tip.eps_hl} - {eps}
        tols = f"eps {eps:.4g}" + "".join(f"  distance tol {d:.4g} HL" for d in sorted(distances))
        parts = [f"hand {ev.hand}  grid {res}  {tols}  ({ev.timing_s.get('total', 0):.1f} s)"]
    for name, p in ev.pinches.items():
        title = f"{name}: {PINCH_TITLES.get(name, name)}"
        if p.not_applicable:
            parts.append(f"{title}\n  not applicable: {p.not_applicable}")
            continue
        if p.measure == "converged":
            rows = [[d, fmt_count(r.evaluated), fmt_count(r.detected),
                     fmt_bounds(r.ratio, r.stderr, r.ratio_low, r.ratio_high)] for d, r in p.digits.items()]
            spread = any(not math.isnan(r.stderr) for r in p.digits.values())
            column = "ratio ± stderr [lower, upper]" if spread else "ratio [lower, upper]"
            note = "the ratio is the lower bound: samples for which a partner configuration was found"
            if p.spans is not None:
                note += "; at any span, which saturates: the ratios per span follow"
            parts.append(Table(title, ["digit", "evaluated", "proven", column], rows, note).to_text())
            if p.spans is not None:
                parts.append(_by_span_table(name, p))
            continue
        rows = [[d, fmt_count(r.evaluated), fmt_count(r.detected), fmt_percent(100 * r.ratio)]
                for d, r in p.digits.items()]
        parts.append(Table(title, ["digit", "evaluated", "detected", "ratio (%)"], rows,
                           _sampling_note(p.sampling)).to_text())
    return "\n\n".join(parts)


def _by_span_table(name: str, p) -> str:
    """A span pinch's converged ratio (lower bound, %) per digit and span, and the largest error bar."""
    header = ["digit", *[f"{v:g}" for v in p.spans]]
    rows, worst = [], 0.0
    for d, r in p.digits.items():
        if r.by_span is None:
            continue
        ratios = 100.0 * r.by_span.sum(axis=1) / max(r.evaluated, 1)
        rows.append([d, *[f"{v:.1f}" for v in ratios]])
        errors = replicate_stderr(r.by_span, r.replicate)
        if np.ndim(errors) and np.isfinite(errors).any():
            worst = max(worst, 100.0 * float(np.nanmax(errors)))
    note = f"standard error at most {worst:.2f} points" if worst > 0 else ""
    return Table(f"{name} by span (hand lengths): ratio (%)", header, rows, note).to_text()


def _sampling_note(check) -> str:
    """A paper-measure table's note when its tolerance is far below its grids' own error."""
    if check is None or not check.sampling_limited:
        return ""
    if check.units == "rad":
        tol, err = f"{math.degrees(check.tolerance):.2g} deg", f"{math.degrees(check.grid_error):.2g} deg"
    else:
        tol, err = f"{check.tolerance:.2g} HL", f"{check.grid_error:.2g} HL"
    return (f"sampling limited: the tolerance ({tol}) is far below the grid's own error ({err}), so these "
            "ratios depend on the partners' grid; --measure converged gives ratios that do not")


def _converged_header(ev: Evaluation, res: str) -> str:
    """The first line of a converged-measure summary: its sample set, seed grid and tolerances."""
    m = ev.settings.measure
    if m.samples is None:
        sample_set = f"each digit's grid {res} as its sample set"
    else:
        sample_set = (f"{m.samples:,} Sobol samples per digit ({m.replicates} replicates, seed {m.seed}), "
                      f"partner seed grid {res}")
    return (f"hand {ev.hand}  measure converged: {sample_set}  angle tol {m.angle_tol:.4g} rad  "
            f"contact tol {m.contact_tol_hl:.4g} HL  ({ev.timing_s.get('total', 0):.1f} s)")

"""Detection-ratio charts: ratio vs resolution and eps (Fig. 8), ratio per span (Figs. 11, 13),
and ours-vs-paper bars for the paper's tables (Tables 12-15).

Ratios are detected / evaluated configurations in percent, as in the paper.
"""

from __future__ import annotations

from collections.abc import Mapping
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure
from matplotlib.patches import Patch
from matplotlib.ticker import FuncFormatter

from ..results import PINCH_TITLES, Evaluation
from ..settings import LateralSettings, TipSettings
from .figures_base import (
    MEAN_COLOUR,
    case_label,
    case_number,
    digit_colour,
    new_figure,
    note_axes,
    ordered_digits,
    percent,
    resolution_label,
)

_RATIO_LABEL = "detected / evaluated (%)"
_PAPER_MARKER: dict[str, Any] = {"marker": "D", "ms": 7, "mfc": "white", "mew": 1.6, "ls": ""}


def ratio_vs_resolution(
    evaluations: Mapping[str, Evaluation],
    pinch: str = "alignment",
    paper: Mapping[str, Mapping[str, float]] | None = None,
) -> Figure:
    """Detection ratio per digit at each grid resolution, as grouped bars (the paper's Fig. 8a).

    Parameters
    ----------
    evaluations : resolution key (``res1``, ``res2``, ``res3``) -> evaluation of one hand.
    pinch : pinch type whose ratios are drawn.
    paper : optional published percentages, ``resolution -> digit -> %``, drawn as hollow
        diamonds on the matching bars.

    Returns
    -------
    Figure
        One axes.
    """
    keys = list(evaluations)
    digits = _digits(evaluations.values(), pinch)
    fig = new_figure(height_in=4.6)
    ax = fig.add_subplot()
    width = 0.8 / max(len(digits), 1)
    for j, digit in enumerate(digits):
        x = np.arange(len(keys)) + (j - (len(digits) - 1) / 2) * width
        y = [100 * evaluations[k].ratio(pinch, digit) for k in keys]
        bars = ax.bar(x, y, width * 0.92, color=digit_colour(digit, digits), label=digit)
        ax.bar_label(bars, fmt="%.1f", fontsize=7, padding=1)
        if paper:
            p = [_get(paper, k, digit) for k in keys]
            ax.plot(x, p, color=digit_colour(digit, digits), **_PAPER_MARKER)
    if paper and any(np.isfinite(_get(paper, k, d)) for k in keys for d in digits):
        ax.plot([], [], color="black", label="paper", **_PAPER_MARKER)
    ax.set_xticks(np.arange(len(keys)), [resolution_label(k) for k in keys])
    ax.set_xlabel("joint grid resolution")
    ax.set_ylabel(_RATIO_LABEL)
    ax.margins(y=0.12)
    ax.legend(ncols=len(digits) + bool(paper), fontsize=8, loc="upper left", frameon=False)
    ax.grid(axis="y", alpha=0.3)
    first = next(iter(evaluations.values()), None)
    ax.set_title(f"{_pinch_title(pinch)} vs resolution"
                 + (f" ({case_label(first.hand)}, eps {_eps(first)})" if first else ""), fontsize=10)
    return fig


def ratio_vs_eps(
    evaluations: Mapping[float, Evaluation],
    pinch: str = "alignment",
    paper: Mapping[str, Mapping[str, float]] | None = None,
) -> Figure:
    """Detection ratio per digit and the finger mean against the tolerance eps (Fig. 8b).

    Parameters
    ----------
    evaluations : eps -> evaluation of one hand at one resolution.
    pinch : pinch type whose ratios are drawn.
    paper : optional published percentages, ``eps -> {"thumb": %, "finger_mean": %}`` (keys
        may be strings such as ``"1e-3"``, as in ``handpinch.paper.published()
        ["fig8b_alignment_percent_res3"]``; non-numeric keys are skipped). Drawn as hollow
        diamonds beside our points.

    Returns
    -------
    Figure
        One axes, log eps axis decreasing to the right (the paper's order, tighter tolerance
        to the right).
    """
    eps = sorted(evaluations, reverse=True)
    digits = _digits(evaluations.values(), pinch)
    fingers = [d for d in digits if d != "thumb"]
    fig = new_figure(height_in=4.6)
    ax = fig.add_subplot()
    for digit in digits:
        y = [100 * evaluations[e].ratio(pinch, digit) for e in eps]
        ax.plot(eps, y, marker="o", ms=5, lw=1.6, color=digit_colour(digit, digits), label=digit)
    if len(fingers) > 1:
        mean = [np.mean([100 * evaluations[e].ratio(pinch, f) for f in fingers]) for e in eps]
        ax.plot(eps, mean, marker="s", ms=6, lw=2.2, ls="--", color=MEAN_COLOUR, label="finger mean")
    if paper:
        published = {float(k): v for k, v in paper.items() if _is_number(k)}
        xs = sorted(published, reverse=True)
        # Beside ours, not on top: shifted right by ~8 % of a decade on the (inverted) log axis.
        shifted = [x / 1.2 for x in xs]
        for key, colour, name in (("thumb", digit_colour("thumb"), "thumb"),
                                  ("finger_mean", MEAN_COLOUR, "finger mean")):
            y = [published[x].get(key, np.nan) for x in xs]
            if np.any(np.isfinite(y)):
                ax.plot(shifted, y, color=colour, label=f"paper, {name}", **_PAPER_MARKER)
    ax.set_xscale("log")
    if eps:
        ax.set_xlim(max(eps) * 2, min(eps) / 2)
    ax.set_xticks(eps, [_fmt(float(e)) for e in eps])
    ax.minorticks_off()
    ax.set_xlabel(r"tolerance $\varepsilon$ on $|1 - v_t \cdot v_f|$ (dimensionless, log scale)")
    ax.set_ylabel(_RATIO_LABEL)
    ax.set_ylim(bottom=0)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, ncols=2, frameon=False, loc="upper right")
    first = next(iter(evaluations.values()), None)
    res = (first.settings.grid.resolution or "custom grid") if first else ""
    ax.set_title(f"{_pinch_title(pinch)} vs eps"
                 + (f" ({case_label(first.hand)}, {resolution_label(res)})" if first else ""), fontsize=10)
    return fig


def span_bars(evaluations: Mapping[str, Evaluation], pinch: str) -> Figure:
    """Detection ratio per span and digit, one row per case (Figs. 11 and 13).

    The ratio at a span is the number of the digit's configurations detected at that span
    over the digit's evaluated count, so a configuration detected at several spans counts at
    each. For lateral pinch each row also has a panel of the ratio per index phalanx
    (configurations detected on that segment of the index finger).

    Parameters
    ----------
    evaluations : case name -> evaluation holding ``pinch`` with spans.
    pinch : ``lateral`` or ``tip`` (any pinch whose digits carry ``by_span``).

    Returns
    -------
    Figure
        One axes per case, two per case for lateral pinch.
    """
    lateral = pinch == "lateral"
    rows = max(len(evaluations), 1)
    fig = new_figure(height_in=2.3 * rows + 0.9)
    axes = fig.subplots(rows, 2 if lateral else 1, squeeze=False,
                        gridspec_kw={"width_ratios": [3, 1]} if lateral else None)
    digits = _digits(evaluations.values(), pinch)
    for row, (name, ev) in enumerate(evaluations.items()):
        ax = axes[row, 0]
        result = ev.pinches.get(pinch)
        if result is None or result.not_applicable or result.spans is None:
            why = "not evaluated" if result is None else (result.not_applicable or "no spans")
            for a in axes[row]:
                note_axes(a, f"{case_label(name)}: {why}")
            continue
        spans = np.asarray(result.spans, dtype=float)
        by_span = {d: m for d in digits if d in result.digits and (m := result.digits[d].by_span) is not None}
        present = list(by_span)
        width = 0.8 / max(len(present), 1)
        for j, digit in enumerate(present):
            evaluated = result.digits[digit].evaluated
            y = [percent(c, evaluated) for c in np.count_nonzero(by_span[digit], axis=1)]
            x = np.arange(spans.size) + (j - (len(present) - 1) / 2) * width
            ax.bar(x, y, width * 0.92, color=digit_colour(digit, digits), label=digit)
        ax.set_xticks(np.arange(spans.size), [f"{s:.1f}" for s in spans], fontsize=8)
        ax.set_ylabel(_RATIO_LABEL, fontsize=8)
        ax.set_title(f"{case_label(name)}: " + ", ".join(
            f"{d} {100 * result.digits[d].ratio:.1f} %" for d in present) + " (any span)", fontsize=9)
        ax.grid(axis="y", alpha=0.3)
        if lateral:
            _segment_panel(axes[row, 1], result, present, digits)
    axes[-1, 0].set_xlabel(r"span $d_{span}$ (HL)")
    handles = [Patch(color=digit_colour(d, digits), label=d) for d in digits]
    fig.legend(handles=handles, loc="outside lower center", ncols=max(len(digits), 1), fontsize=9, frameon=False)
    first = next(iter(evaluations.values()), None)
    swept = first.pinches[pinch].settings if first and pinch in first.pinches else None
    eps = swept.eps_hl if isinstance(swept, LateralSettings | TipSettings) else None
    fig.suptitle(f"{_pinch_title(pinch)}: detection ratio per span"
                 + (f" (eps {_fmt(eps)} HL)" if isinstance(eps, float) else ""), fontsize=11)
    return fig


def paper_comparison(
    ours: Mapping[str, Mapping[str, float]],
    paper: Mapping[str, Mapping[str, float]],
    title: str,
    unit: str,
) -> Figure:
    """Our values beside the paper's for one table, one panel per case.

    Parameters
    ----------
    ours, paper : case -> digit -> value. Case keys match by number, so ``case1`` pairs with
        the paper's ``1``; entries that are not numbers (notes) are skipped.
    title : figure title (e.g. ``Table 15: tip pinch``).
    unit : unit of the values (``%``, ``configurations``); it goes in the y label.

    Returns
    -------
    Figure
        One axes per case; ours solid in the digit colour, the paper's hatched beside it,
        each panel with its own y scale (the paper's counts span three decades).
    """
    paper_by_case = {case_number(k): v for k, v in paper.items() if isinstance(v, Mapping)}
    ours_by_case = {case_number(k): v for k, v in ours.items() if isinstance(v, Mapping)}
    cases = list(dict.fromkeys([*ours_by_case, *paper_by_case]))
    percent_unit = unit.strip() == "%"
    cols = min(4, max(len(cases), 1))
    rows = -(-max(len(cases), 1) // cols)
    fig = new_figure(height_in=3.2 * rows + 0.9)
    # Percentages share one 0-100 scale so cases compare; counts span three decades, so each
    # case keeps its own scale.
    axes = fig.subplots(rows, cols, squeeze=False, sharey=percent_unit).ravel()
    all_digits = ordered_digits(d for t in (ours_by_case, paper_by_case) for v in t.values() for d in v)
    ylabel = _RATIO_LABEL if percent_unit else f"detected ({unit})"
    for ax, case in zip(axes, cases, strict=False):
        _comparison_panel(ax, case, ours_by_case.get(case, {}), paper_by_case.get(case, {}),
                          all_digits, percent_unit)
    for ax in axes[len(cases):]:
        fig.delaxes(ax)
    # Shared percentages need the label once per row; counts have one scale per panel.
    for ax in axes[: len(cases) : cols] if percent_unit else axes[: len(cases)]:
        ax.set_ylabel(ylabel, fontsize=9)
    handles = [Patch(color="#777777", label="ours"),
               Patch(facecolor="white", edgecolor="#777777", hatch="///", label="paper")]
    note = ("labels: ours minus paper, in percentage points" if percent_unit
            else "labels: ours relative to paper")
    fig.legend(handles=handles + [Patch(color="none", label=note)], loc="outside lower center", ncols=3,
               fontsize=9, frameon=False)
    fig.suptitle(title, fontsize=11)
    return fig


# --------------------------------------------------------------------------- helpers


def _comparison_panel(ax: Axes, case: str, mine: Mapping[str, float], theirs: Mapping[str, float],
                      all_digits: list[str], percent_unit: bool) -> None:
    """One case of :func:`paper_comparison`: ours solid beside the paper's hatched, per digit."""
    digits = [d for d in all_digits if d in mine or d in theirs]
    x = np.arange(len(digits))
    colours = [digit_colour(d, all_digits) for d in digits]
    a = np.array([_value(mine, d) for d in digits])
    b = np.array([_value(theirs, d) for d in digits])
    ax.bar(x - 0.2, a, 0.38, color=colours)
    ax.bar(x + 0.2, b, 0.38, color="white", edgecolor=colours, hatch="///", lw=1.2)
    top = np.nanmax(np.concatenate([a, b, [0.0]]))
    for xi, ai, bi in zip(x, a, b, strict=True):
        # One label per pair, the difference, which is what the comparison is for.
        ax.annotate(_difference(ai, bi, percent_unit), (xi, np.nanmax([ai, bi, 0.0])),
                    xytext=(0, 2), textcoords="offset points", ha="center", va="bottom", fontsize=7,
                    rotation=90)
    ax.set_xticks(x, digits, fontsize=8, rotation=30)
    ax.set_title(case_label(case), fontsize=10)
    ax.set_ylim(0, 1.25 * (100.0 if percent_unit and top <= 100 else max(top, 1e-9)))
    ax.grid(axis="y", alpha=0.3)
    ax.tick_params(axis="y", labelsize=8)
    ax.yaxis.set_major_formatter(FuncFormatter(lambda v, _pos: f"{v:,.0f}"))


def _digits(evaluations, pinch: str) -> list[str]:
    names = []
    for ev in evaluations:
        result = ev.pinches.get(pinch)
        if result is not None:
            names.extend(result.digits)
    return ordered_digits(names)


def _pinch_title(pinch: str) -> str:
    title = PINCH_TITLES.get(pinch, pinch)
    return title[0].upper() + title[1:]


def _eps(ev: Evaluation) -> str:
    return _fmt(ev.settings.alignment.eps)


def _fmt(value) -> str:
    """1e-05 -> 1e-5."""
    return f"{value:g}".replace("e-0", "e-") if isinstance(value, float) else "?"


def _is_number(key) -> bool:
    try:
        float(key)
    except (TypeError, ValueError):
        return False
    return True


def _get(table: Mapping, key, digit: str) -> float:
    row = table.get(key, table.get(str(key), {}))
    return _value(row, digit)


def _difference(ours: float, paper: float, points: bool) -> str:
    """'=' for a match, else the difference (points for percentages, relative for counts)."""
    if not (np.isfinite(ours) and np.isfinite(paper)):
        return "ours n/a" if np.isfinite(paper) else ("paper n/a" if np.isfinite(ours) else "")
    if points:
        return "=" if abs(ours - paper) < 0.005 else f"{ours - paper:+.2f}"
    if ours == paper:
        return "="
    return f"{100 * (ours - paper) / paper:+.1f}%" if paper else f"{ours:,.0f}"


def _value(row: Mapping, digit: str) -> float:
    v = row.get(digit) if isinstance(row, Mapping) else None
    return float(v) if isinstance(v, int | float) and v is not None else float("nan")


def _segment_panel(ax, result, present: list[str], digits: list[str]) -> None:
    """Ratio per index phalanx for each digit that has ``by_segment``."""
    seg = [d for d in present if result.digits[d].by_segment is not None]
    if not seg:
        note_axes(ax, "no per-phalanx data")
        return
    k = max(result.digits[d].by_segment.shape[0] for d in seg)
    width = 0.8 / len(seg)
    for j, digit in enumerate(seg):
        r = result.digits[digit]
        y = [percent(c, r.evaluated) for c in np.count_nonzero(r.by_segment, axis=1)]
        x = np.arange(len(y)) + (j - (len(seg) - 1) / 2) * width
        ax.bar(x, y, width * 0.92, color=digit_colour(digit, digits))
    ax.set_xticks(np.arange(k), _segment_names(k), fontsize=8)
    ax.set_xlabel("index phalanx", fontsize=8)
    ax.set_ylabel(_RATIO_LABEL, fontsize=8)
    ax.set_title("per phalanx (any span)", fontsize=9)
    ax.grid(axis="y", alpha=0.3)


def _segment_names(k: int) -> list[str]:
    """Index finger segments knuckle to tip; a 3-DoF finger's second segment ends at the tip."""
    names = {1: ["distal"], 2: ["proximal", "distal"], 3: ["proximal", "middle", "distal"]}
    return names.get(k, [f"segment {i + 1}" for i in range(k)])

"""Figures of the converged measures beside the paper's: ratio vs partner grid, ratio per span.

Both functions draw from the plain data ``handpinch.report.converged`` puts in
``results.json["converged"]`` (percent cells ``{"ratio", "stderr", "low", "high"}``), so a
figure can be drawn again from a results file. One panel per digit: the converged ratio with
its standard error as error bars and its bracket [lower, upper] as a band, the paper measure's
ratio as a line.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np
from matplotlib.axes import Axes
from matplotlib.figure import Figure

from .figures_base import (
    MEAN_COLOUR,
    case_label,
    digit_colour,
    new_figure,
    ordered_digits,
    resolution_label,
)

#: File names of the section's figures.
RESOLUTION_FIGURE = "converged_alignment_vs_resolution.png"
SPAN_FIGURE = "converged_tip_spans.png"
_BAND_ALPHA = 0.15


def alignment_vs_resolution(sweep: Mapping[str, Any]) -> Figure:
    """Each digit's alignment ratio against the partner grid's resolution, both measures.

    Parameters
    ----------
    sweep : ``results.json["converged"]["resolution_sweep"]``: ``resolutions``, and per
        resolution ``converged[res][digit]`` (percent cells) and ``paper_measure[res][digit]`` (%);
        ``finger_mean`` is drawn as a digit.

    Returns
    -------
    Figure
        A 2 x 3 grid of panels (thumb, index..little, finger mean).
    """
    keys = list(sweep["resolutions"])
    conv, pap = sweep["converged"], sweep["paper_measure"]
    names = ordered_digits(d for d in conv[keys[0]] if d != "finger_mean")
    panels = [*names, "finger_mean"]
    fig = new_figure(height_in=5.8)
    axes = fig.subplots(2, 3, sharex=True, squeeze=False).ravel()
    x = np.arange(len(keys))
    for ax, digit in zip(axes, panels, strict=False):
        colour = MEAN_COLOUR if digit == "finger_mean" else digit_colour(digit, names)
        cells = [conv[k][digit] for k in keys]
        _converged(ax, x, cells, colour)
        ax.plot(x, [pap[k].get(digit, np.nan) for k in keys], color=colour, ls="--", marker="o", ms=5,
                mfc="white", lw=1.4, label="paper measure (eps 1e-5, both grids)")
        ax.set_title(digit.replace("_", " "), fontsize=10)
        ax.set_xticks(x, [resolution_label(k) for k in keys])
        ax.grid(alpha=0.3)
        ax.set_ylim(bottom=0)
    for ax in axes[len(panels):]:
        ax.set_visible(False)
    for ax in axes[::3]:
        ax.set_ylabel("alignment ratio (%)")
    for ax in axes[3:]:
        ax.set_xlabel("partner grid resolution")
    axes[0].legend(fontsize=7, loc="upper right", frameon=False)
    fig.suptitle(f"{case_label(sweep['case'])} alignment vs partner grid resolution: "
                 "converged (fixed Sobol samples) beside the paper measure", fontsize=10)
    return fig


def tip_spans(curves: Mapping[str, Any]) -> Figure:
    """Tip-pinch ratio against object width per digit, converged beside the paper measure.

    Parameters
    ----------
    curves : ``results.json["converged"]["tip_spans"]``: ``spans_hl``, ``converged[digit]``
        (lists per span: ratio, stderr, low, high, percent), ``paper_measure[digit]`` (% per
        span of ``paper_measure_spans_hl``).

    Returns
    -------
    Figure
        A 2 x 3 grid of panels, one per digit.
    """
    spans = np.asarray(curves["spans_hl"], dtype=float)
    names = ordered_digits(curves["converged"])
    fig = new_figure(height_in=5.8)
    axes = fig.subplots(2, 3, sharex=True, sharey=True, squeeze=False).ravel()
    paper_spans = np.asarray(curves.get("paper_measure_spans_hl", []), dtype=float)
    for ax, digit in zip(axes, names, strict=False):
        colour = digit_colour(digit, names)
        per = curves["converged"][digit]
        cells = [{k: per[k][i] for k in ("ratio", "stderr", "low", "high")} for i in range(spans.size)]
        _converged(ax, spans, cells, colour)
        if digit in curves.get("paper_measure", {}):
            ax.plot(paper_spans, curves["paper_measure"][digit], color=colour, ls="--", marker="o", ms=4,
                    mfc="white", lw=1.2, label="paper measure (eps 1e-5, Res 1, Table 9 ranges)")
        ax.set_title(digit, fontsize=10)
        ax.grid(alpha=0.3)
    for ax in axes[len(names):]:
        ax.set_visible(False)
    for ax in axes[::3]:
        ax.set_ylabel("tip pinch ratio (%)")
    _legend(axes, len(names))
    for i, ax in enumerate(axes[:len(names)]):
        if i + 3 >= len(names):  # the lowest panel of its column: shared x ticks shown here
            ax.tick_params(labelbottom=True)
            ax.set_xlabel("object width (span, HL)")
    fig.suptitle(f"{case_label(curves['case'])} tip pinch per object width: converged beside the paper measure",
                 fontsize=10)
    return fig


def _legend(axes: np.ndarray, used: int) -> None:
    """The legend in the first unused panel (kept clear of the curves), else in the first panel."""
    handles, labels = axes[0].get_legend_handles_labels()
    if used < axes.size:
        spare = axes[used]
        spare.set_visible(True)
        spare.axis("off")
        spare.legend(handles, labels, fontsize=8, loc="center", frameon=False)
    else:
        axes[0].legend(fontsize=7, loc="upper right", frameon=False)


def _converged(ax: Axes, x: np.ndarray, cells: Sequence[Mapping[str, float]], colour: str) -> None:
    """Ratio ± stderr as error bars, [lower, upper] as a band."""
    y = np.array([c["ratio"] for c in cells], dtype=float)
    err = np.nan_to_num(np.array([c["stderr"] for c in cells], dtype=float))
    low = np.array([c["low"] for c in cells], dtype=float)
    high = np.array([c["high"] for c in cells], dtype=float)
    ax.fill_between(x, low, high, color=colour, alpha=_BAND_ALPHA, lw=0, label="converged [lower, upper]")
    ax.errorbar(x, y, yerr=err, color=colour, marker="s", ms=5, lw=1.8, capsize=3,
                label="converged ratio ± stderr")


def captions(sweep: Mapping[str, Any] | None, curves: Mapping[str, Any] | None,
             samples: int, tip_samples: int) -> dict[str, str]:
    """The section's figure captions, naming what was run (resolutions, samples)."""
    out = {}
    if sweep is not None:
        res = [resolution_label(k) for k in sweep["resolutions"]]
        extra = ""
        if "res3" not in sweep["resolutions"]:
            extra = " --quick stops at Res 2; the default run goes on to Res 3, --full to Res 4."
        elif "res4" not in sweep["resolutions"]:
            extra = " Res 4 is left to `handpinch reproduce --full` (about 70 s of CPU for the converged search)."
        out[RESOLUTION_FIGURE] = (
            f"{case_label(sweep['case'])} alignment ratio per digit against the partner grid, {res[0]} -> "
            f"{res[-1]}: the paper measure (both digits' grids at that resolution, eps 1e-5) and the "
            f"converged measure ({samples:,} fixed Sobol samples per digit, the partner grid only seeding the "
            f"search; error bars: standard error over 16 scrambles; band: [lower, upper] bound).{extra}")
    if curves is not None:
        out[SPAN_FIGURE] = (
            f"{case_label(curves['case'])} tip pinch ratio per object width: converged ({tip_samples:,} Sobol "
            "samples per digit; error bars: standard error per span; band: [lower, upper]) beside the paper "
            "measure's per-span ratios (Res 1, eps 1e-5, Table 9 finger ranges).")
    return out

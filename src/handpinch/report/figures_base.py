"""Shared look of the report figures: the digit palette, figure factory and small helpers.

Figures are built as ``matplotlib.figure.Figure`` objects without pyplot, so nothing is
registered in a global figure manager and no GUI backend is touched; ``Figure.savefig``
renders PNG through Agg.
"""

from __future__ import annotations

from collections.abc import Iterable
from typing import TYPE_CHECKING

import numpy as np

from .._optional import require
from ..colours import DIGIT_COLOURS, digit_colour  # noqa: F401  (re-exported)
from ..paper import DIGITS

if TYPE_CHECKING:
    from matplotlib.figure import Figure
else:  # matplotlib is the [report] extra: one line saying so when it is missing
    Figure = require("matplotlib.figure", "report").Figure

#: Colour of "evaluated but not detected" points and of the finger-mean line.
NEUTRAL = "#b0b0b0"
MEAN_COLOUR = "#222222"
#: Raster resolution of the report PNGs: a 9 in wide figure is about 1080 px.
DPI = 120
WIDTH_IN = 9.0
#: Seed of the deterministic subsampling of point clouds.
SUBSAMPLE_SEED = 0


def new_figure(height_in: float, width_in: float = WIDTH_IN) -> Figure:
    """A Figure with the report's size and resolution and constrained layout."""
    return Figure(figsize=(width_in, height_in), dpi=DPI, layout="constrained")


def ordered_digits(names: Iterable[str]) -> list[str]:
    """Digit names in the paper's order (thumb, index..little), others after in given order."""
    names = list(dict.fromkeys(names))
    return [d for d in DIGITS if d in names] + [d for d in names if d not in DIGITS]


def subsample(index: np.ndarray, max_points: int) -> np.ndarray:
    """At most ``max_points`` entries of ``index``, the same ones on every call, in order.

    A fixed-seed random choice rather than a stride: grid configurations are numbered with the
    last joint fastest, so a stride would keep whole rows of one joint and draw stripes.
    """
    if max_points < 1:
        raise ValueError(f"max_points must be >= 1, got {max_points}")
    index = np.asarray(index)
    if index.size <= max_points:
        return index
    rng = np.random.default_rng(SUBSAMPLE_SEED)
    return index[np.sort(rng.choice(index.size, size=max_points, replace=False))]


def resolution_label(key: str) -> str:
    """``res1`` -> ``Res 1``; other keys unchanged."""
    text = str(key)
    return f"Res {text[3:]}" if text.lower().startswith("res") and text[3:].isdigit() else text


def case_label(key: str) -> str:
    """``case1`` or ``1`` -> ``Case 1``; other names unchanged."""
    text = str(key)
    number = text[4:] if text.lower().startswith("case") else text
    return f"Case {number}" if number.isdigit() else text


def case_number(key: str) -> str:
    """The key that matches ours (``case1``) with the paper's tables (``1``)."""
    text = str(key)
    return text[4:] if text.lower().startswith("case") and text[4:].isdigit() else text


def percent(count: float, total: float) -> float:
    """100 * count / total, NaN for an empty total."""
    return 100.0 * count / total if total else float("nan")


def note_axes(ax, text: str) -> None:
    """Replace an axes' content by a centred note (e.g. a pinch the hand cannot form)."""
    ax.text(0.5, 0.5, text, ha="center", va="center", wrap=True, transform=ax.transAxes,
            fontsize=10, color="#555555")
    ax.set_xticks([])
    ax.set_yticks([])

"""Report figures in the spirit of the paper's Figs. 6, 8 and 10-13 and Tables 12-15.

Every function is pure: it takes hands or Evaluations and returns a
``matplotlib.figure.Figure`` (built without pyplot, rendered by Agg) for the caller to save,
e.g. ``fig.savefig("fig06.png")``. Digits keep one colour across all figures
(``DIGIT_COLOURS``); lengths are in hand lengths (HL), ratios in percent of the evaluated
configurations.
"""

from __future__ import annotations

from .figures_base import DIGIT_COLOURS, DPI, digit_colour
from .figures_clouds import detected_regions, detected_regions_cases, reachable_areas
from .figures_ratios import paper_comparison, ratio_vs_eps, ratio_vs_resolution, span_bars

__all__ = [
    "DIGIT_COLOURS",
    "DPI",
    "detected_regions",
    "detected_regions_cases",
    "digit_colour",
    "paper_comparison",
    "ratio_vs_eps",
    "ratio_vs_resolution",
    "reachable_areas",
    "span_bars",
]

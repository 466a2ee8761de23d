"""Several hands side by side in one scene, each with its own detections and ratios.

A design review puts candidates next to each other. :func:`compare_viewer` draws each hand
with a :class:`handpinch.viz.HandViewer` of its own under ``/handpinch/<label>`` in one shared
meshcat scene, placed in a row across the screen (each hand drawn upright in its own hand
frame, so the row reads the same whatever the models' world frames), and writes one legend:
a table of every pinch ratio, one column per hand, then each hand's own legend with its
toggles.
"""

from __future__ import annotations

import html
import re
from collections.abc import Sequence
from typing import TYPE_CHECKING

import numpy as np

from .._optional import require
from ..errors import OptionError
from ..hand import Hand
from ..report.tables import fmt_bounds
from ..results import PINCH_TITLES, Evaluation
from . import layers as L
from .legend import grid_label
from .page import PageOutput
from .recorder import SceneRecorder, static_html
from .viewer import _VIEW_DIRECTION, HandViewer, fill, place_camera

if TYPE_CHECKING:
    import meshcat
else:
    meshcat = require("meshcat", "viz")

# Space between neighbouring hands, as a fraction of their radii.
_GAP = 0.15


def scene_labels(names: Sequence[str]) -> list[str]:
    """Scene-path names of hands: their names made path-safe, repeats numbered (``case4_2``)."""
    out: list[str] = []
    for name in names:
        base = re.sub(r"[^A-Za-z0-9_.-]+", "_", name).strip("_.") or "hand"
        label, k = base, 2
        while label in out:
            label, k = f"{base}_{k}", k + 1
        out.append(label)
    return out


class CompareViewer(PageOutput):
    """Hands side by side in one scene (see :func:`compare_viewer`).

    Attributes
    ----------
    viewers : one :class:`HandViewer` per hand, in screen order (left to right).
    labels : their scene-path names (``/handpinch/<label>``).
    evaluations : each hand's results, or None.
    """

    def __init__(self, viewers: Sequence[HandViewer], labels: Sequence[str],
                 evaluations: Sequence[Evaluation | None], recorder: SceneRecorder) -> None:
        self.viewers, self.labels = list(viewers), list(labels)
        self.evaluations = list(evaluations)
        self.recorder = recorder
        self.server = None

    def paths(self) -> list[str]:
        """Scene paths that hold an object."""
        return self.recorder.paths()

    def ratio_table_html(self) -> str:
        """Every pinch ratio (per pinch and digit), one column per hand, as an HTML table.

        Each column head names the hand's measure: ``paper`` cells read ``22.10 %``, ``converged``
        ones ``13.0 ± 0.4 % [13.0, 42.4]`` (ratio ± stderr [lower, upper bound]).
        """
        rows: dict[tuple[str, str], list[str]] = {}
        for col, ev in enumerate(self.evaluations):
            for pinch, result in (ev.pinches.items() if ev is not None else ()):
                for digit, dr in result.digits.items():
                    cells = rows.setdefault((pinch, digit), [""] * len(self.viewers))
                    cells[col] = ("n/a" if result.not_applicable else
                                  fmt_bounds(dr.ratio, dr.stderr, dr.ratio_low, dr.ratio_high, 1)
                                  if result.measure == "converged" else f"{100.0 * dr.ratio:.2f} %")
        if not rows:
            return "no results given: ratios need <i>--results</i> per hand"
        head = "".join(f"<th>{html.escape(v.hand.name)}<br>{_measure(ev)}</th>"
                       for v, ev in zip(self.viewers, self.evaluations, strict=True))
        body = "".join(
            f"<tr><td>{html.escape(PINCH_TITLES.get(p, p).split(' (')[0])}</td><td>{html.escape(d)}</td>"
            + "".join(f"<td>{c}</td>" for c in cells) + "</tr>" for (p, d), cells in rows.items())
        return (f'<table class="cmp"><tr><th>pinch</th><th>digit</th>{head}</tr>{body}</table>')

    def legend_html(self) -> str:
        """The ratio table, then each hand's legend (left to right), each foldable."""
        order = ", ".join(html.escape(v.hand.name) for v in self.viewers)
        parts = [f"<details open><summary>compare (left to right: {order})</summary>"
                 f"{self.ratio_table_html()}</details>"]
        parts += [v.legend_html().replace("<details open><summary>legend</summary>",
                                          f"<details><summary>{html.escape(v.hand.name)}: legend</summary>", 1)
                  for v in self.viewers]
        return "".join(parts)

    def static_html(self) -> str:
        """The scene as one self-contained HTML page."""
        title = "handpinch: " + " vs ".join(v.hand.name for v in self.viewers)
        return static_html(self.recorder, self.legend_html(), title=title)


def _measure(evaluation: Evaluation | None) -> str:
    """A column head's second line: the measure of the hand's ratios."""
    if evaluation is None:
        return ""
    if evaluation.settings.measure.kind == "converged":
        return "converged: ratio ± stderr [lower, upper]"
    return f"paper: grid {html.escape(grid_label(evaluation))}"


def compare_viewer(
    hands: Sequence[Hand],
    evaluations: Sequence[Evaluation | None] | None = None,
    *,
    reachable: bool = True,
    examples: str | None = None,
    max_points: int = L.DEFAULT_MAX_POINTS,
    **kwargs,
) -> CompareViewer:
    """Draw ``hands`` side by side, left to right, each with its own results.

    Parameters
    ----------
    hands : the hands, in screen order.
    evaluations : one result (or None) per hand, in the same order; None for none at all.
    reachable, examples : as for :func:`handpinch.viz.hand_viewer` (no example postures by
        default: a row of hands is busy enough).
    kwargs : passed to each :class:`HandViewer` (``point_size``, ``xacro_args``, ...).

    Raises
    ------
    OptionError
        ``evaluations`` does not give one entry per hand.
    """
    hands = list(hands)
    evaluations = list(evaluations) if evaluations is not None else [None] * len(hands)
    if len(evaluations) != len(hands):
        raise OptionError("evaluations", f"give one result per hand: {len(hands)} hands, "
                                         f"{len(evaluations)} results")
    recorder = SceneRecorder()
    vis = meshcat.Visualizer(window=recorder)
    labels = scene_labels([h.name for h in hands])
    viewers = []
    for hand, ev, label in zip(hands, evaluations, labels, strict=True):
        viewer = HandViewer(hand, max_points=max_points, vis=vis, root=f"{L.ROOT}/{label}", camera=False, **kwargs)
        fill(viewer, ev, reachable=reachable, examples=examples)
        viewers.append(viewer)
    radius = _place_in_a_row(viewers)
    place_camera(vis, radius)
    return CompareViewer(viewers, labels, evaluations, recorder)


def _place_in_a_row(viewers: Sequence[HandViewer]) -> float:
    """Offset each hand along the screen's left-to-right axis; the radius that fits the row."""
    d = _VIEW_DIRECTION / np.linalg.norm(_VIEW_DIRECTION)
    right = np.cross(-d, [0.0, 0.0, 1.0])  # the camera looks along -d with z up
    right /= np.linalg.norm(right)
    radii = [v.extent()[1] for v in viewers]
    centres = [0.0]
    for a, b in zip(radii, radii[1:], strict=False):
        centres.append(centres[-1] + (a + b) * (1.0 + _GAP) * 0.7)
    mid = (centres[0] + centres[-1]) / 2
    for viewer, c in zip(viewers, centres, strict=True):
        viewer.offset = (c - mid) * right
        viewer._frame()
    return max(abs(c - mid) + r for c, r in zip(centres, radii, strict=True))

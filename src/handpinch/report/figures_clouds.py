"""Point-cloud figures in the hand frame: reachable fingertip areas (Fig. 6) and detected
configurations (Figs. 10 and 12).

Positions are divided by the hand length, so axes read in hand lengths (HL) whatever unit
the model uses. All panels of a figure share one scale so that cases and digits compare.
"""

from __future__ import annotations

import math
from collections.abc import Mapping

import numpy as np
from matplotlib.figure import Figure
from matplotlib.lines import Line2D
from matplotlib.ticker import MaxNLocator

from ..errors import NotFoundError
from ..hand import Hand
from ..kinematics import frame_positions, sample_digit
from ..results import PINCH_TITLES, Evaluation, PinchResult
from ..settings import AlignmentSettings, PinchSettings
from .figures_base import (
    NEUTRAL,
    case_label,
    digit_colour,
    new_figure,
    note_axes,
    ordered_digits,
    subsample,
)

_AXIS_LABELS = (r"$x_o$ (HL)", r"$y_o$ (HL)", r"$z_o$ (HL)")
# Looking into the palm from slightly above, fingers up: each finger's fan stands apart along
# -y_o and the thumb's sweep lies in front of them instead of hiding behind.
_ELEV, _AZIM = 28.0, -25.0


def reachable_areas(
    hands: Mapping[str, Hand],
    resolution: str = "res1",
    max_points: int = 20000,
) -> Figure:
    """Reachable fingertip positions of each digit, one 3D panel per hand (the paper's Fig. 6).

    Parameters
    ----------
    hands : panel title (e.g. ``case1``) -> hand.
    resolution : joint grid preset the tips are sampled on.
    max_points : at most this many tips per digit are drawn, chosen by a fixed-seed random
        subsample (stated in the figure title).

    Returns
    -------
    Figure
        ``len(hands)`` 3D axes in hand-frame coordinates (HL) and one digit legend.
    """
    clouds: dict[str, dict[str, np.ndarray]] = {}
    totals: dict[str, dict[str, int]] = {}
    for name, hand in hands.items():
        clouds[name], totals[name] = {}, {}
        for digit in ordered_digits(hand.digits):
            tip = hand.digit(digit).tip
            positions = sample_digit(hand, digit, resolution=resolution, frames=[tip]).positions[tip]
            keep = subsample(np.arange(len(positions)), max_points)
            clouds[name][digit] = positions[keep] / hand.hand_length
            totals[name][digit] = len(positions)
    digits = ordered_digits(d for c in clouds.values() for d in c)
    bounds = _bounds([p for c in clouds.values() for p in c.values()])
    rows, cols = _grid(len(hands))
    fig = new_figure(height_in=3.9 * rows + 0.6)
    for k, (name, cloud) in enumerate(clouds.items()):
        ax = fig.add_subplot(rows, cols, k + 1, projection="3d")
        for digit, xyz in cloud.items():
            _scatter(ax, xyz, digit_colour(digit, digits))
        _frame(ax, bounds, f"{case_label(name)}: {_counts(totals[name])}")
    fig.legend(handles=_legend(digits), loc="outside lower center", ncols=len(digits), fontsize=9,
               frameon=False)
    fig.suptitle(f"Reachable fingertip areas ({resolution}; hand frame, HL; "
                 f"at most {max_points:,} random tips per digit shown)", fontsize=11)
    return fig


def detected_regions(
    hand: Hand,
    evaluation: Evaluation,
    pinch: str = "alignment",
    max_points: int = 20000,
) -> Figure:
    """Fingertips of a pinch's detected configurations over all evaluated ones (Figs. 10, 12).

    One 3D panel per digit: the tips of every configuration of the digit's grid in light grey
    and those of detected configurations in the digit's colour; a last panel overlays the
    detected tips of all digits.

    Parameters
    ----------
    hand : the hand the evaluation was run on (its kinematics place the tips).
    evaluation : the evaluation holding the pinch's masks.
    pinch : pinch type (``alignment``, ``no_thumb``, ``lateral``, ``tip``).
    max_points : at most this many grey and this many coloured tips per digit, chosen by a
        fixed-seed random subsample.

    Returns
    -------
    Figure
        One 3D axes per digit plus one overlay (none for a single digit); one 2D axes with a
        note when the pinch is not applicable to the hand.

    Raises
    ------
    NotFoundError
        The evaluation has no result for ``pinch``.
    """
    if pinch not in evaluation.pinches:
        raise NotFoundError("pinch result", pinch, evaluation.pinches, where=f"evaluation of {evaluation.hand}")
    result = evaluation.pinches[pinch]
    title = f"{PINCH_TITLES.get(pinch, pinch)}: detected fingertips, {case_label(evaluation.hand)}"
    if result.not_applicable or not result.digits:
        fig = new_figure(height_in=2.5)
        note_axes(fig.add_subplot(), f"not applicable: {result.not_applicable or 'no digits evaluated'}")
        fig.suptitle(title, fontsize=11)
        return fig
    digits = ordered_digits(result.digits)
    panels = len(digits) + (len(digits) > 1)
    rows, cols = _grid(panels, max_cols=3)
    fig = new_figure(height_in=3.3 * rows + 0.7)
    _digit_panels(fig, rows, cols, hand, result, digits, max_points)
    handles = [Line2D([], [], ls="", marker="o", ms=6, color=NEUTRAL, label="evaluated")]
    fig.legend(handles=handles + _legend(digits, suffix=" detected"), loc="outside lower center",
               ncols=len(digits) + 1, fontsize=9, frameon=False)
    fig.suptitle(f"{title}\n({evaluation.settings.grid.resolution or 'custom grid'}; "
                 f"{_settings_text(result.settings)}; "
                 f"at most {max_points:,} random tips per set shown)", fontsize=10)
    return fig


def detected_regions_cases(
    hands: Mapping[str, Hand],
    evaluations: Mapping[str, Evaluation],
    pinch: str = "alignment",
    max_points: int = 20000,
) -> Figure:
    """Detected fingertips of every digit, one 3D panel per case (the paper's Fig. 10).

    Each panel draws all evaluated tips of the case in light grey and the detected ones in
    their digit's colour; ``detected_regions`` shows one case digit by digit instead.

    Parameters
    ----------
    hands : case name -> hand; evaluations : case name -> its evaluation (same keys).
    pinch : pinch type; max_points : at most this many tips per digit and set.

    Returns
    -------
    Figure
        One 3D axes per case in ``evaluations`` (a 2D note for a pinch not applicable).
    """
    panels = {}
    for name, ev in evaluations.items():
        if name not in hands:
            raise NotFoundError("hand", name, hands, where="detected_regions_cases")
        result = ev.pinches.get(pinch)
        if result is None:
            raise NotFoundError("pinch result", pinch, ev.pinches, where=f"evaluation of {ev.hand}")
        panels[name] = (result, _tip_clouds(hands[name], result, max_points) if result.digits else ({}, {}))
    digits = ordered_digits(d for result, _ in panels.values() for d in result.digits)
    bounds = _bounds([p for _, (every, _) in panels.values() for p in every.values()])
    rows, cols = _grid(len(panels))
    fig = new_figure(height_in=4.2 * rows + 0.8)
    for k, (name, (result, (every, detected))) in enumerate(panels.items()):
        if result.not_applicable or not result.digits:
            note_axes(fig.add_subplot(rows, cols, k + 1), f"{case_label(name)}: not applicable")
            continue
        ax = fig.add_subplot(rows, cols, k + 1, projection="3d")
        for digit in every:
            _scatter_evaluated(ax, every[digit])
        for digit in detected:
            _scatter(ax, detected[digit], digit_colour(digit, digits))
        ratios = ", ".join(f"{d} {100 * r.ratio:.1f}" for d, r in result.digits.items())
        _frame(ax, bounds, f"{case_label(name)}: {ratios} %", call_order=True)
    handles = [Line2D([], [], ls="", marker="o", ms=6, color=NEUTRAL, label="evaluated")]
    fig.legend(handles=handles + _legend(digits, suffix=" detected"), loc="outside lower center",
               ncols=len(digits) + 1, fontsize=9, frameon=False)
    first = next(iter(evaluations.values()), None)
    res = (first.settings.grid.resolution or "custom grid") if first else ""
    fig.suptitle(f"{PINCH_TITLES.get(pinch, pinch)}: detected fingertips per case\n"
                 f"({res}; at most {max_points:,} random tips per digit and set shown)", fontsize=10)
    return fig


# --------------------------------------------------------------------------- helpers


def _digit_panels(fig: Figure, rows: int, cols: int, hand: Hand, result: PinchResult,
                  digits: list[str], max_points: int) -> None:
    """One 3D panel per digit, evaluated tips grey and detected ones coloured, then the overlay."""
    everything, detected = _tip_clouds(hand, result, max_points)
    bounds = _bounds(list(everything.values()))
    for k, digit in enumerate(digits):
        r = result.digits[digit]
        ax = fig.add_subplot(rows, cols, k + 1, projection="3d")
        _scatter_evaluated(ax, everything[digit])
        _scatter(ax, detected[digit], digit_colour(digit, digits))
        _frame(ax, bounds, f"{digit}: {100 * r.ratio:.2f} % ({r.detected:,} / {r.evaluated:,})", call_order=True)
    if len(digits) > 1:
        ax = fig.add_subplot(rows, cols, len(digits) + 1, projection="3d")
        for digit in digits:
            _scatter(ax, detected[digit], digit_colour(digit, digits))
        _frame(ax, bounds, "all digits, detected")


def _tip_clouds(hand: Hand, result: PinchResult,
                max_points: int) -> tuple[dict[str, np.ndarray], dict[str, np.ndarray]]:
    """Tips (HL) of all and of detected configurations per digit, each subsampled."""
    everything: dict[str, np.ndarray] = {}
    detected: dict[str, np.ndarray] = {}
    for digit in ordered_digits(result.digits):
        r = result.digits[digit]
        tip = hand.digit(digit).tip
        for out, idx in ((everything, np.arange(r.grid.size)), (detected, np.flatnonzero(r.mask))):
            idx = subsample(idx, max_points)
            out[digit] = (frame_positions(hand, digit, r.grid.angles(idx), frames=[tip])[tip] / hand.hand_length
                          if idx.size else np.empty((0, 3)))
    return everything, detected


def _settings_text(settings: PinchSettings) -> str:
    """The tolerances of a pinch result, e.g. 'eps 1e-5, overlap open' or 'eps 1e-5 HL'."""
    if isinstance(settings, AlignmentSettings):
        return f"{_eps_text(settings.eps)}, overlap {settings.overlap}"
    return f"{_eps_text(settings.eps_hl)} HL"


def _eps_text(eps: float) -> str:
    return f"eps {eps:g}".replace("e-0", "e-")


def _scatter_evaluated(ax, xyz: np.ndarray) -> None:
    """Grey cloud of all evaluated tips, faint but visible around the detected ones."""
    _scatter(ax, xyz, NEUTRAL, size=_marker_size(len(xyz)), alpha=float(np.clip(1500.0 / max(len(xyz), 1), 0.12, 0.5)))


def _marker_size(n: int) -> float:
    """Bigger markers for sparse clouds, so a 594-point finger is as visible as a dense thumb."""
    return float(np.clip(4000.0 / max(n, 1), 1.0, 6.0))


def _counts(totals: dict[str, int]) -> str:
    """'thumb 6,561, fingers 594 each tips', or each digit's count when they differ."""
    fingers = {n for d, n in totals.items() if d != "thumb"}
    if "thumb" in totals and len(fingers) == 1 and len(totals) > 2:
        return f"thumb {totals['thumb']:,}, fingers {fingers.pop():,} each"
    return ", ".join(f"{d} {n:,}" for d, n in totals.items())


def _grid(n: int, max_cols: int = 2) -> tuple[int, int]:
    cols = min(max_cols, max(1, n))
    return math.ceil(n / cols), cols


def _bounds(clouds: list[np.ndarray]) -> np.ndarray:
    """(2, 3) common lower / upper corner of all clouds, padded by 5 %."""
    points = [c for c in clouds if len(c)]
    if not points:
        return np.array([[-1.0, -1.0, 0.0], [1.0, 1.0, 1.0]])
    stacked = np.concatenate(points)
    lo, hi = stacked.min(axis=0), stacked.max(axis=0)
    pad = 0.05 * max(float(np.max(hi - lo)), 1e-9)
    return np.stack([lo - pad, hi + pad])


def _scatter(ax, xyz: np.ndarray, colour: str, size: float | None = None, alpha: float | None = None) -> None:
    """Scatter tips; by default sparse clouds get bigger, more opaque markers than dense ones."""
    n = len(xyz)
    size = _marker_size(n) if size is None else size
    alpha = float(np.clip(2500.0 / max(n, 1), 0.25, 0.9)) if alpha is None else alpha
    if n:
        # depthshade off: fading by depth would make one digit look like two colours.
        ax.scatter(xyz[:, 0], xyz[:, 1], xyz[:, 2], s=size, c=colour, alpha=alpha, lw=0,
                   depthshade=False, rasterized=True)


def _frame(ax, bounds: np.ndarray, title: str, call_order: bool = False) -> None:
    """Hand-frame axes with equal scale in x, y and z.

    ``call_order`` draws collections in the order they were added (grey "evaluated" first,
    detected on top) instead of mplot3d's per-collection depth sort, which can bury a detected
    cloud under the grey one of the same digit; clouds of different digits want the sort.
    """
    ax.set_xlim(bounds[0, 0], bounds[1, 0])
    ax.set_ylim(bounds[0, 1], bounds[1, 1])
    ax.set_zlim(bounds[0, 2], bounds[1, 2])
    # Zoomed out a little: constrained layout does not see 3D axis labels and would clip z_o's.
    ax.set_box_aspect(tuple(bounds[1] - bounds[0]), zoom=0.8)
    # Few ticks: x_o and y_o tick labels meet at the front corner of the box.
    for axis, bins in ((ax.xaxis, 3), (ax.yaxis, 4), (ax.zaxis, 4)):
        axis.set_major_locator(MaxNLocator(bins))
    for setter, label in zip((ax.set_xlabel, ax.set_ylabel, ax.set_zlabel), _AXIS_LABELS, strict=True):
        setter(label, fontsize=8, labelpad=-2)
    ax.tick_params(labelsize=7, pad=0)
    ax.view_init(elev=_ELEV, azim=_AZIM)
    ax.computed_zorder = not call_order
    ax.set_title(title, fontsize=9)


def _legend(digits: list[str], suffix: str = "") -> list[Line2D]:
    return [Line2D([], [], ls="", marker="o", ms=6, color=digit_colour(d, digits), label=d + suffix)
            for d in digits]

"""The legend drawn over the viewer's page, as an HTML fragment.

Each ratio says its measure, so the two are never confused: the paper's grid counts as
``paper 22.10 % (5,281 of 5,346)`` and the converged measure's as
``converged 13.0 ± 0.4 % [13.0, 42.4] (133 of 1,024)``: the ratio (its proven lower bound) ±
its standard error over the replicates, [lower, upper bound]. Under each pinch's heading one
line gives the measure's grid and tolerance (paper) or its sample set (converged).

Every value put into the HTML is escaped with :func:`html.escape`: digit names come from hand
specs and scene paths and notes from callers, so none of them may be read as markup.
"""

from __future__ import annotations

import html
import json
from collections.abc import Iterable, Sequence

import numpy as np

from ..hand import Hand
from ..report.tables import fmt_bounds, fmt_percent
from ..results import PINCH_TITLES, DigitResult, Evaluation, PinchResult, replicate_stderr
from .layers import ROOT, PointLayer
from .pairs import PinchExample, describe_pair
from .postures import Posture


def hex_colour(colour: Iterable[float]) -> int:
    """An RGB colour in 0..1 as the integer ``0xRRGGBB`` meshcat takes."""
    r, g, b = (int(round(255 * float(c))) for c in list(colour)[:3])
    return (r << 16) | (g << 8) | b


def css_colour(colour: Iterable[float]) -> str:
    """An RGB colour in 0..1 as a CSS ``#rrggbb``."""
    return f"#{hex_colour(colour):06x}"


def _e(value: object) -> str:
    return html.escape(str(value), quote=True)


def _toggle(paths: Sequence[str], checked: bool, label_html: str) -> str:
    """A checkbox that shows or hides ``paths`` (the page's script reads ``data-paths``)."""
    data = _e(json.dumps(list(paths)))
    return (f'<label><input type="checkbox" data-paths="{data}"{" checked" if checked else ""}> '
            f"{label_html}</label>")


def _swatches(layers: Sequence[PointLayer]) -> str:
    return "".join(f'<span class="sw" title="{_e(x.label)}" style="background:{css_colour(x.colour)}"></span>'
                   for x in layers)


def grid_label(evaluation: Evaluation) -> str:
    """The evaluation's grid: ``res1`` or ``step 30°``."""
    grid = evaluation.settings.grid
    return grid.resolution or f"step {grid.step_deg:g}°"


def measure_text(evaluation: Evaluation, result: PinchResult) -> str:
    """What a pinch's ratios are: the measure with its grid and tolerance, or its sample set."""
    if result.measure != "converged":
        eps = getattr(result.settings, "eps", None)
        tol = (f", eps {eps:g}" if eps is not None else
               f", eps {result.settings.eps_hl:g} HL" if hasattr(result.settings, "eps_hl") else "")
        return f"paper measure: grid {grid_label(evaluation)}{tol}"
    m = evaluation.settings.measure
    first = next(iter(result.digits.values()), None)
    if first is None or first.samples is None:
        sample_set = f"each digit's grid {grid_label(evaluation)} as its samples"
    else:
        sample_set = (f"{first.evaluated:,} Sobol samples per digit ({m.replicates} replicates, seed {m.seed}), "
                      f"partner seed grid {grid_label(evaluation)}")
    return f"converged measure: {sample_set}; ratio ± stderr [lower, upper bound]"


def ratio_text(result: PinchResult, dr: DigitResult, mask: np.ndarray | None = None) -> str:
    """A digit's ratio as HTML, named by its measure (see the module's docstring).

    With ``mask`` (a subset of the detections: with one partner), that ratio, without the
    measure's name (the digit's row above has it) and, under the converged measure, ± its
    standard error but no bounds (the upper bound is the digit's).
    """
    n, count = dr.evaluated, int(np.count_nonzero(dr.mask if mask is None else mask))
    name = "" if mask is not None else f"{result.measure} "
    if result.measure != "converged":
        pct = 100.0 * count / n if n else float("nan")
        return f"{name}<b>{pct:.2f} %</b> ({count:,} of {n:,})"
    if mask is None:
        value = fmt_bounds(dr.ratio, dr.stderr, dr.ratio_low, dr.ratio_high, digits=1)
    else:
        err = float(replicate_stderr(np.asarray(mask, dtype=bool), dr.replicate))
        value = fmt_percent(100.0 * count / n if n else float("nan"), 1) + (
            "" if np.isnan(err) else f" ± {fmt_percent(100 * err, 1)}") + " %"
    return f"{name}<b>{_e(value)}</b> ({count:,} of {n:,})"


def _drawn(layers: Sequence[PointLayer]) -> str:
    total, shown = sum(x.total for x in layers), sum(x.shown for x in layers)
    return "" if total == shown else f", {shown:,} drawn"


def _pinch_rows(ev: Evaluation, pinch: str, result: PinchResult, layers: Sequence[PointLayer],
                base: str) -> list[str]:
    """A heading for the pinch, then per digit a toggle with its ratio, partners and spans."""
    title = PINCH_TITLES.get(pinch, pinch)
    rows = [f'<div class="grp">{_e(title)}</div>', _e(measure_text(ev, result))]
    for digit, dr in result.digits.items():
        mine = [x for x in layers if x.path.startswith(f"{base}/{pinch}/{digit}/")]
        extra = ""
        if result.spans is not None and dr.by_span is not None:
            counts = np.count_nonzero(dr.by_span, axis=1)
            hit = [f"{s:g}" for s, c in zip(result.spans, counts, strict=True) if c]
            extra = f"; spans {_e(hit[0])}-{_e(hit[-1])} HL, dark to bright" if hit else ""
        head = f"{_swatches(mine[:1] if result.spans is not None else [])}{_e(digit)} {ratio_text(result, dr)}"
        rows.append(_toggle([x.path for x in mine], any(x.visible for x in mine), head + extra + _drawn(mine)))
        if result.spans is None and len(dr.by_partner) > 1:  # the reference digit, split by partner
            for partner, mask in dr.by_partner.items():
                sub = [x for x in mine if x.path.endswith(f"/with_{partner}")]
                label = f"{_swatches(sub)}with {_e(partner)} {ratio_text(result, dr, mask)}"
                rows.append(f'<div class="sub">{_toggle([x.path for x in sub], any(x.visible for x in sub), label)}</div>')
    return rows


def legend_html(
    hand: Hand,
    layers: Sequence[PointLayer],
    examples: Sequence[PinchExample],
    notes: Sequence[str],
    max_points: int,
    *,
    evaluations: Sequence[Evaluation] = (),
    root: str = ROOT,
    postures: Sequence[Posture] = (),
    open_: bool = True,
) -> str:
    """The legend, folded in a ``<details>``: per pinch and digit a toggle with its ratio.

    Rows: the hand; the reachable clouds (one toggle per digit, with its count); per pinch type
    of each evaluation a heading with the pinch's measure and per digit a toggle with its
    detection ratio (and the reference digit's ratio per partner, or the spans drawn); the
    example postures; the posture browser; notes; the subsampling cap. Each toggle lists the
    scene paths it shows (``data-paths``), so the reader never needs the raw paths.
    """
    rows = [f"<b>{_e(hand.name)}</b> (HL = {_e(f'{hand.hand_length:g}')} model units)"]
    rows.append(_toggle([f"{root}/hand"], True, "hand"))
    reach = [x for x in layers if x.path.startswith(f"{root}/reachable/")]
    if reach:
        rows.append('<div class="grp">reachable fingertips</div>')
        rows += [_toggle([x.path], x.visible, f"{_swatches([x])}{_e(x.path.rsplit('/', 1)[1])} "
                         f"{x.total:,} configurations{_drawn([x])}") for x in reach]
    base = f"{root}/detections"
    for ev in evaluations:
        for pinch, result in ev.pinches.items():
            if result.not_applicable or not result.digits:
                rows.append(f'<div class="grp">{_e(PINCH_TITLES.get(pinch, pinch))}</div>'
                            f"not applicable: {_e(result.not_applicable)}")
                continue
            rows += _pinch_rows(ev, pinch, result, layers, base)
    known = {x.path for x in reach} | {x.path for x in layers if any(
        x.path.startswith(f"{base}/{p}/") for ev in evaluations for p in ev.pinches)}
    for x in layers:  # clouds added by hand, outside any evaluation
        if x.path not in known:
            rows.append(_toggle([x.path], x.visible, f"{_swatches([x])}{_e(x.label)}: {x.total:,}{_drawn([x])}"))
    if examples:
        rows.append('<div class="grp">example postures</div>')
    for e in examples:
        span = "" if e.span_hl is None else f" at {e.span_hl:g} HL"
        rows.append(_toggle([f"{root}/postures/{e.name}"], False,
                            f"{_e(e.pinch)}: "
                            f"{_e(describe_pair(e.reference, e.reference_index, e.partner, e.partner_index, e.measure))}"
                            f"{span}"))
    if postures:
        kinds = sorted({(p.partner, p.span_hl) for p in postures}, key=lambda k: (k[0], k[1] or 0.0))
        rows.append('<div class="grp">posture browser</div>')
        rows.append(_toggle([f"{root}/browser"], True, f"{len(postures)} {_e(postures[0].pinch)} pinch postures "
                              f"({len(kinds)} partner and span combinations), spread over the detected set: "
                              "bars mark the contacting phalanges, spheres the contact points"))
    rows += [_e(n) for n in notes]
    capped = any(x.total > x.shown for x in layers)
    rows.append(f"clouds subsampled to at most {int(max_points):,} points each"
                + ("" if capped else " (none needed it)"))
    # <details> lets the reader fold the legend away when it hides the scene.
    body = "".join(r if r.startswith("<div") else f"<div>{r}</div>" for r in rows)
    return f"<details{' open' if open_ else ''}><summary>legend</summary>{body}</details>"

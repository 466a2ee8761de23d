"""The legend drawn over the viewer's page, as an HTML fragment.

Every value put into the HTML is escaped with :func:`html.escape`: digit names come from hand
specs and scene paths and notes from callers, so none of them may be read as markup.
"""

from __future__ import annotations

import html
import json
from collections.abc import Iterable, Sequence

import numpy as np

from ..hand import Hand
from ..results import PINCH_TITLES, Evaluation, PinchResult
from .layers import ROOT, PointLayer
from .pairs import PinchExample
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


def _ratio(detected: int, evaluated: int) -> str:
    pct = 100.0 * detected / evaluated if evaluated else float("nan")
    return f"<b>{pct:.2f} %</b> ({detected:,} of {evaluated:,})"


def _drawn(layers: Sequence[PointLayer]) -> str:
    total, shown = sum(x.total for x in layers), sum(x.shown for x in layers)
    return "" if total == shown else f", {shown:,} drawn"


def _pinch_rows(pinch: str, result: PinchResult, layers: Sequence[PointLayer], base: str) -> list[str]:
    """A heading for the pinch, then per digit a toggle with its ratio, partners and spans."""
    title = PINCH_TITLES.get(pinch, pinch)
    rows = [f'<div class="grp">{_e(title)}</div>']
    for digit, dr in result.digits.items():
        mine = [x for x in layers if x.path.startswith(f"{base}/{pinch}/{digit}/")]
        extra = ""
        if result.spans is not None and dr.by_span is not None:
            counts = np.count_nonzero(dr.by_span, axis=1)
            hit = [f"{s:g}" for s, c in zip(result.spans, counts, strict=True) if c]
            extra = f"; spans {_e(hit[0])}-{_e(hit[-1])} HL, dark to bright" if hit else ""
        head = f"{_swatches(mine[:1] if result.spans is not None else [])}{_e(digit)} {_ratio(dr.detected, dr.evaluated)}"
        rows.append(_toggle([x.path for x in mine], any(x.visible for x in mine), head + extra + _drawn(mine)))
        if result.spans is None and len(dr.by_partner) > 1:  # the reference digit, split by partner
            for partner, mask in dr.by_partner.items():
                sub = [x for x in mine if x.path.endswith(f"/with_{partner}")]
                label = f"{_swatches(sub)}with {_e(partner)} {_ratio(int(np.count_nonzero(mask)), dr.evaluated)}"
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
            rows += _pinch_rows(pinch, result, layers, base)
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
                            f"{_e(e.pinch)}: {_e(e.reference)} #{int(e.reference_index)} with "
                            f"{_e(e.partner)} #{int(e.partner_index)}{span}"))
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

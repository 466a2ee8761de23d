"""The legend drawn over the viewer's page, as an HTML fragment.

Every value put into the HTML is escaped with :func:`html.escape`: digit names come from hand
specs and scene paths and notes from callers, so none of them may be read as markup.
"""

from __future__ import annotations

import html
from collections.abc import Iterable, Sequence

from ..hand import Hand
from .layers import ROOT, PointLayer
from .pairs import PinchExample


def hex_colour(colour: Iterable[float]) -> int:
    """An RGB colour in 0..1 as the integer ``0xRRGGBB`` meshcat takes."""
    r, g, b = (int(round(255 * float(c))) for c in list(colour)[:3])
    return (r << 16) | (g << 8) | b


def css_colour(colour: Iterable[float]) -> str:
    """An RGB colour in 0..1 as a CSS ``#rrggbb``."""
    return f"#{hex_colour(colour):06x}"


def _e(value: object) -> str:
    return html.escape(str(value), quote=True)


def legend_html(
    hand: Hand,
    layers: Sequence[PointLayer],
    examples: Sequence[PinchExample],
    notes: Sequence[str],
    max_points: int,
) -> str:
    """Colours, counts, postures, notes and the subsampling cap, folded in a ``<details>``."""
    rows = [f"<b>{_e(hand.name)}</b> (HL = {_e(f'{hand.hand_length:g}')} model units)"]
    capped = any(x.total > x.shown for x in layers)
    rows.append(f"clouds subsampled to at most {int(max_points):,} points each"
                + ("" if capped else " (none needed it)"))
    # One row per cloud, except span clouds: one row per pinch and digit, a swatch per span.
    rows_by_key: dict[str, list[PointLayer]] = {}
    for layer in layers:
        name = layer.path[len(ROOT) + 1:]
        key = name.rsplit("/", 1)[0] + "/span_*" if name.rsplit("/", 1)[-1].startswith("span_") else name
        rows_by_key.setdefault(key, []).append(layer)
    for key, items in rows_by_key.items():
        swatches = "".join(f'<span class="sw" title="{_e(x.path.rsplit("/", 1)[1])}" '
                           f'style="background:{css_colour(x.colour)}"></span>' for x in items)
        total, shown = sum(x.total for x in items), sum(x.shown for x in items)
        count = f"{total:,}" if total == shown else f"{shown:,} of {total:,}"
        spans = ""
        if len(items) > 1 or key.endswith("span_*"):
            first, last = (x.path.rsplit("_", 1)[1] for x in (items[0], items[-1]))
            spans = f" (spans {_e(first)}-{_e(last)} HL)"
        rows.append(f"{swatches}{_e(key)}: {count}{spans}")
    for e in examples:
        span = "" if e.span_hl is None else f" at {e.span_hl:g} HL"
        rows.append(f"posture <i>{_e(e.name)}</i>: {_e(e.pinch)}, {_e(e.reference)} "
                    f"#{int(e.reference_index)} with {_e(e.partner)} #{int(e.partner_index)}{span}")
    rows += [_e(n) for n in notes]
    rows.append("<i>Open Controls</i> (top right) has a checkbox per path.")
    # <details> lets the reader fold the legend away when it hides the scene.
    return "<details open><summary>legend</summary>" + "<br>".join(rows) + "</details>"

"""One colour per digit, shared by the report's figures and the 3D viewer."""

from __future__ import annotations

import zlib
from collections.abc import Iterable

from .errors import OptionError

#: matplotlib's tab10 hues, so figures and the viewer read alike.
DIGIT_COLOURS: dict[str, str] = {
    "thumb": "#ff7f0e",  # orange
    "index": "#1f77b4",  # blue
    "middle": "#2ca02c",  # green
    "ring": "#9467bd",  # purple
    "little": "#8c564b",  # brown
}
# Digits of a user's hand that are not named like the paper's get these, in order of appearance.
EXTRA_COLOURS: tuple[str, ...] = ("#e377c2", "#17becf", "#bcbd22", "#d62728")


def digit_colour(name: str, others: Iterable[str] = ()) -> str:
    """Hex colour of a digit; unknown digits get a spare colour by their rank in ``others``."""
    if name in DIGIT_COLOURS:
        return DIGIT_COLOURS[name]
    unknown = [d for d in dict.fromkeys(others) if d not in DIGIT_COLOURS]
    k = unknown.index(name) if name in unknown else zlib.crc32(name.encode())
    return EXTRA_COLOURS[k % len(EXTRA_COLOURS)]


def rgb(colour: str) -> tuple[float, float, float]:
    """``#rrggbb`` as RGB in 0..1; OptionError names the colour when it is not of that form."""
    h = colour.lstrip("#")
    try:
        if len(h) != 6:
            raise ValueError(h)
        r, g, b = (int(h[k : k + 2], 16) / 255.0 for k in (0, 2, 4))
    except ValueError:
        raise OptionError("colour", f"expected #rrggbb, got {colour!r}") from None
    return r, g, b

"""Point clouds to draw, as plain data: what goes where in the scene tree, in which colour.

Nothing here touches meshcat. A :class:`PointLayer` is one cloud: its scene path (meshcat gives
each path a checkbox, so the paths are organised as ``/handpinch/<group>/<pinch>/<digit>/<set>``),
its points in the model's world frame, its colour and how many points it stood for before
subsampling. Positions come from :mod:`handpinch.kinematics` in the hand frame and are moved to
the world frame with ``hand.world_from_hand`` here, because the hand's visual geometry is placed
in the world frame by Pinocchio. For a left hand that transform is a reflection (the hand is
evaluated as its mirror right hand), and mapping back through it puts every point on the left
hand itself.
"""

from __future__ import annotations

import zlib
from collections.abc import Iterable, Mapping
from dataclasses import dataclass

import numpy as np

from ..colours import DIGIT_COLOURS as _HEX_COLOURS
from ..colours import digit_colour as _hex_colour
from ..colours import rgb
from ..grid import JointGrid
from ..hand import Hand
from ..kinematics import frame_positions, sample_digit
from ..results import DigitResult, Evaluation

#: Default largest number of points drawn per cloud (a point costs about 16 bytes of HTML).
DEFAULT_MAX_POINTS = 20_000
#: Root of everything handpinch draws.
ROOT = "/handpinch"

#: Digit colours (RGB 0..1), the report's palette, for reachable clouds and alignment partners.
DIGIT_COLOURS: dict[str, tuple[float, float, float]] = {d: rgb(c) for d, c in _HEX_COLOURS.items()}


@dataclass(frozen=True)
class PointLayer:
    """One point cloud of the scene.

    Attributes
    ----------
    path : scene path, e.g. ``/handpinch/detections/tip/index/span_0.4``.
    points_world : (n, 3) positions in the model's world frame, after subsampling.
    colour : RGB in 0..1.
    label : what the cloud shows, for the legend.
    total : number of points before subsampling (``len(points_world)`` when not subsampled).
    visible : shown when the scene opens (the checkbox can change it).
    """

    path: str
    points_world: np.ndarray
    colour: tuple[float, float, float]
    label: str
    total: int
    visible: bool = True

    @property
    def shown(self) -> int:
        """Number of points drawn."""
        return int(self.points_world.shape[0])


def digit_colour(digit: str, order: Iterable[str] = ()) -> tuple[float, float, float]:
    """RGB colour of a digit (the report's palette); other names get a spare colour by position."""
    return rgb(_hex_colour(digit, order))


#: matplotlib's "plasma" from 0.05 to 0.90 in ten even steps (dark purple to yellow), so the
#: viewer draws spans as the report's figures do without needing matplotlib.
_SPAN_SCALE = np.array([
    (0.1641, 0.0202, 0.5775), (0.3251, 0.0069, 0.6395), (0.4773, 0.0070, 0.6595),
    (0.6107, 0.0902, 0.6200), (0.7234, 0.1962, 0.5390), (0.8161, 0.3024, 0.4518),
    (0.8932, 0.4110, 0.3698), (0.9555, 0.5331, 0.2855), (0.9899, 0.6638, 0.2049),
    (0.9886, 0.8096, 0.1454),
])


def span_colour(span: float, span_max: float) -> tuple[float, float, float]:
    """Colour of a pinch span on a sequential scale (short spans dark, long spans bright)."""
    t = 0.0 if span_max <= 0 else float(np.clip(span / span_max, 0.0, 1.0))
    stops = np.linspace(0.0, 1.0, len(_SPAN_SCALE))
    r, g, b = (float(np.interp(t, stops, _SPAN_SCALE[:, k])) for k in range(3))
    return (r, g, b)


def subsample(points: np.ndarray, max_points: int, seed: int = 0) -> np.ndarray:
    """At most ``max_points`` rows of ``points``, chosen at random without replacement.

    Random rather than strided, because a grid's flat order is a Cartesian product and every
    k-th configuration would leave regular holes. The seed makes the page reproducible.
    """
    if max_points <= 0:
        raise ValueError(f"max_points must be positive, got {max_points}")
    n = points.shape[0]
    if n <= max_points:
        return points
    keep = np.sort(np.random.default_rng(seed).choice(n, size=max_points, replace=False))
    return points[keep]


def to_world(hand: Hand, points_hand: np.ndarray) -> np.ndarray:
    """Hand-frame positions (n, 3) mapped to the model's world frame."""
    t = hand.world_from_hand
    return points_hand @ t[:3, :3].T + t[:3, 3]


def span_key(span_hl: float) -> str:
    """Scene-path name of a span in hand lengths: ``span_0.4``."""
    return f"span_{round(float(span_hl), 6):g}"


class TipCache:
    """Fingertip positions (hand frame) per digit and grid, computed once.

    The pinch results may use grids other than the default (tip pinch restricts the fingers'
    MCP range), so positions are keyed by the grid's sample values, not only by the digit.
    """

    def __init__(self, hand: Hand) -> None:
        self.hand = hand
        self._cache: dict[tuple, np.ndarray] = {}

    def tips(self, digit: str, grid: JointGrid) -> np.ndarray:
        """(N, 3) fingertip positions of ``digit`` over ``grid`` in the hand frame."""
        key = (digit, grid.joints, tuple(v.tobytes() for v in grid.values))
        if key not in self._cache:
            d = self._digit(digit, grid.joints)
            self._cache[key] = sample_digit(self.hand, d, grid, frames=[d.tip]).tip
        return self._cache[key]

    def of(self, digit: str, result: DigitResult) -> np.ndarray:
        """(N, 3) fingertips of the configurations ``result``'s masks index, in the hand frame.

        That is the digit's own sample set under the converged measure (``result.samples``),
        else its grid.
        """
        if result.samples is None:
            return self.tips(digit, result.grid)
        samples = np.asarray(result.samples, dtype=float)
        key = (digit, result.grid.joints, "samples", samples.shape, samples.tobytes())
        if key not in self._cache:
            d = self._digit(digit, result.grid.joints)
            self._cache[key] = frame_positions(self.hand, d, samples, frames=[d.tip])[d.tip]
        return self._cache[key]

    def _digit(self, digit: str, joints: Iterable[str]):
        d = self.hand.digit(digit)
        if tuple(joints) != tuple(d.joints):
            from ..errors import ResultsError

            raise ResultsError(
                None,
                f"results for digit {digit} use joints {list(joints)}, but hand "
                f"'{self.hand.name}' has {list(d.joints)}: were they computed for another hand?"
            )
        return d


def reachable_layers(
    hand: Hand,
    grids: Mapping[str, JointGrid] | None = None,
    *,
    resolution: str = "res1",
    max_points: int = DEFAULT_MAX_POINTS,
    cache: TipCache | None = None,
    visible: bool = True,
) -> list[PointLayer]:
    """The reachable fingertip cloud of each digit (Fig. 6), one layer per digit.

    Parameters
    ----------
    grids : digit -> grid; default each digit's grid at ``resolution``.
    max_points : cap per cloud; larger clouds are subsampled.
    """
    cache = cache or TipCache(hand)
    out = []
    for name, digit in hand.digits.items():
        grid = grids[name] if grids and name in grids else JointGrid.for_digit(digit, resolution)
        tips = cache.tips(name, grid)
        out.append(PointLayer(
            path=f"{ROOT}/reachable/{name}",
            points_world=to_world(hand, subsample(tips, max_points)),
            colour=digit_colour(name, hand.digits),
            label=f"{name} reachable fingertips",
            total=tips.shape[0],
            visible=visible,
        ))
    return out


def detection_layers(
    hand: Hand,
    evaluation: Evaluation,
    *,
    max_points: int = DEFAULT_MAX_POINTS,
    cache: TipCache | None = None,
    visible: Mapping[str, bool] | None = None,
) -> list[PointLayer]:
    """Fingertips of the detected configurations, per pinch type, digit, and partner or span.

    Paths: for alignment and no-thumb pinch, ``/handpinch/detections/<pinch>/<partner>/all``
    in the partner's colour, and the reference digit's cloud split by partner,
    ``.../<reference>/with_<partner>``, in that partner's colour too (so a colour names a pair);
    for lateral and tip pinch, ``/handpinch/detections/<pinch>/<digit>/span_<s>`` coloured by
    span (the thumb's span cloud is the union over its partners). Lateral pinch draws fingertips too, although the detector works on the whole phalanx
    segments, so that every pinch type is read the same way.

    Parameters
    ----------
    visible : pinch -> shown when the page opens (default: only the first pinch evaluated).
    """
    cache = cache or TipCache(hand)
    applicable = [p for p, r in evaluation.pinches.items() if not r.not_applicable and r.digits]
    shown = dict(visible) if visible is not None else {p: p == applicable[0] for p in applicable[:1]}
    out: list[PointLayer] = []
    for pinch in applicable:
        result = evaluation.pinches[pinch]
        on = bool(shown.get(pinch, False))
        # evaluate() lists the reference digit first; no_thumb also records it in its settings.
        reference = getattr(result.settings, "reference", None) or next(iter(result.digits))
        for digit, dr in result.digits.items():
            tips = cache.of(digit, dr)
            base = f"{ROOT}/detections/{pinch}/{digit}"
            if result.spans is not None and dr.by_span is not None:
                span_max = float(np.max(result.spans)) if result.spans.size else 1.0
                for s, span in enumerate(result.spans):
                    out += _layer(hand, f"{base}/{span_key(span)}", tips, dr.by_span[s],
                                  span_colour(span, span_max), f"{pinch} {digit} span {span:g} HL",
                                  max_points, on)
            elif digit == reference:
                for partner, mask in dr.by_partner.items():
                    out += _layer(hand, f"{base}/with_{partner}", tips, mask,
                                  digit_colour(partner, hand.digits),
                                  f"{pinch} {digit} with {partner}", max_points, on)
            else:
                out += _layer(hand, f"{base}/all", tips, dr.mask, digit_colour(digit, hand.digits),
                              f"{pinch} {digit}", max_points, on)
    return out


def _layer(hand, path, tips, mask, colour, label, max_points, visible) -> list[PointLayer]:
    mask = np.asarray(mask, dtype=bool)
    if mask.shape != (tips.shape[0],):
        from ..errors import ResultsError

        raise ResultsError(None, f"{label}: mask of {mask.shape[0]} configurations for a grid of {tips.shape[0]}")
    hits = tips[mask]
    if hits.shape[0] == 0:
        return []
    seed = zlib.crc32(path.encode())  # str hash() changes between runs
    return [PointLayer(path, to_world(hand, subsample(hits, max_points, seed=seed)), colour, label,
                       hits.shape[0], visible)]

"""Typed options of an evaluation: one frozen dataclass per family, composed by ``Settings``.

Every default is read from :mod:`handpinch.paper`, so each is defined once. A family checks its
values when it is built and raises :class:`~handpinch.errors.OptionError` naming the field at
fault (``lateral.eps_hl``). ``to_dict`` / ``from_dict`` give the plain-data form used by
results files and by ``handpinch evaluate --json`` (``"settings": {"resolution", "eps", ...}``).

Units: alignment's ``eps`` is dimensionless (``|1 - v_t . v_f|``); the spans and distance
tolerances of lateral and tip pinch are in hand lengths (HL).

Adding a family takes five steps (``MeasureSettings``, no pinch's, skips the third and fifth):

1. a frozen dataclass here deriving from ``_Family``, defaults from ``paper``, checks in ``_check``;
2. a field of ``Settings`` (see the marked place) and its name in ``_KINDS`` and ``_NESTED``
   (its dict form nests under that name, so files without it still read, with its defaults);
3. its pinch name in ``PINCH_SETTINGS`` and ``_PINCH_FAMILY``;
4. flat option names in ``OPTIONS`` if ``evaluate(hand, name=value)`` should accept them;
5. a runner in ``handpinch.evaluate.RUNNERS``.
"""

from __future__ import annotations

import math
import numbers
from collections.abc import Mapping
from dataclasses import dataclass, field, fields, replace
from typing import Any, ClassVar, NoReturn

from . import paper
from .detect.geometry import OVERLAPS
from .errors import NotFoundError, OptionError
from .grid import RESOLUTIONS


class _Family:
    """Validation and the dict form shared by the settings families (frozen dataclasses)."""

    #: The family's name, the prefix of its fields in error messages.
    _NAME: ClassVar[str] = ""

    def __post_init__(self) -> None:
        self._check()

    def _check(self) -> None:
        """Check and normalise the fields (``_set``); raise ``OptionError`` via ``_fail``."""

    def _set(self, name: str, value: Any) -> None:
        object.__setattr__(self, name, value)  # normalising a frozen dataclass while it is built

    def _fail(self, name: str, message: str) -> NoReturn:
        raise OptionError(f"{self._NAME}.{name}", message)

    def _positive(self, name: str, below: float = math.inf) -> None:
        """Field ``name`` as a positive finite float (less than ``below``)."""
        value = getattr(self, name)
        if not _is_number(value) or not (math.isfinite(value) and value > 0):
            self._fail(name, f"must be a positive finite number, got {value!r}")
        if value >= below:
            self._fail(name, f"must be below {below:g}, got {value!r}")
        self._set(name, float(value))

    def _spans(self, name: str) -> None:
        """Field ``name`` as a non-empty tuple of finite spans >= 0."""
        value = getattr(self, name)
        try:
            spans = tuple(value)
        except TypeError:
            self._fail(name, f"must be a sequence of spans (HL), got {value!r}")
        if not spans:
            self._fail(name, "must name at least one span")
        for s in spans:
            if not _is_number(s) or not (math.isfinite(s) and s >= 0):
                self._fail(name, f"spans must be finite numbers >= 0 (HL), got {s!r}")
        self._set(name, tuple(float(s) for s in spans))

    def _whole(self, name: str, minimum: int) -> None:
        """Field ``name`` as a whole number >= ``minimum`` (never a bool)."""
        n = getattr(self, name)
        if not _is_number(n) or not math.isfinite(n) or n != int(n) or n < minimum:
            self._fail(name, f"must be a whole number >= {minimum}, got {n!r}")
        self._set(name, int(n))

    def _flag(self, name: str) -> None:
        value = getattr(self, name)
        if not isinstance(value, bool):
            self._fail(name, f"must be true or false, got {value!r}")

    def to_dict(self) -> dict[str, Any]:
        """Plain data (lists, dicts, numbers, strings), as written to JSON and results files."""
        return {f.name: _plain(getattr(self, f.name)) for f in fields(self)}  # type: ignore[arg-type]

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Any:
        """Build from ``to_dict``'s form, missing fields at their defaults (``OptionError`` for data
        that is not a mapping, a key that is not a field or a value that is not valid)."""
        if not isinstance(data, Mapping):
            raise OptionError(cls._NAME, f"must be a mapping, got {type(data).__name__}")
        names = [f.name for f in fields(cls)]  # type: ignore[arg-type]
        for key in data:
            if key not in names:
                raise OptionError(f"{cls._NAME}.{key}", f"unknown setting; valid: {', '.join(names)}")
        return cls(**data)


@dataclass(frozen=True)
class GridSettings(_Family):
    """The joint grid of every digit.

    Attributes
    ----------
    resolution : preset ``res1`` .. ``res5`` (Res 1-3 the paper's); None when ``step_deg`` sets the grid.
    step_deg : largest spacing between samples, degrees; given, it replaces the preset.
    """

    _NAME: ClassVar[str] = "grid"

    resolution: str | None = paper.RESOLUTION
    step_deg: float | None = None

    def _check(self) -> None:
        if self.step_deg is not None:
            self._positive("step_deg")
            self._set("resolution", None)  # the step decides; one grid has one description
        elif self.resolution not in RESOLUTIONS:
            self._fail("resolution", f"must be one of {', '.join(RESOLUTIONS)} (or give step_deg), "
                                     f"got {self.resolution!r}")


@dataclass(frozen=True)
class AlignmentSettings(_Family):
    """Distal phalanx alignment (Algorithm 1).

    Attributes
    ----------
    eps : tolerance on ``|1 - v_t . v_f|`` (dimensionless).
    overlap : ``open`` (L > 0, Algorithm 1) or ``closed`` (L >= 0, the text of Section 4.1).
    """

    _NAME: ClassVar[str] = "alignment"

    eps: float = paper.ALIGNMENT_EPS
    overlap: str = paper.ALIGNMENT_OVERLAP

    def _check(self) -> None:
        self._positive("eps")
        if self.overlap not in OVERLAPS:
            self._fail("overlap", f"must be {' or '.join(map(repr, OVERLAPS))}, got {self.overlap!r}")


@dataclass(frozen=True)
class NoThumbSettings(AlignmentSettings):
    """No-thumb pinch: alignment's tolerances, with a finger as the reference digit.

    ``Settings`` has no family of its own for it: it is alignment's, recorded with the
    reference digit in the pinch's results (``Settings.for_pinch("no_thumb")``).
    """

    _NAME: ClassVar[str] = "no_thumb"

    reference: str = paper.NO_THUMB_REFERENCE

    def _check(self) -> None:
        super()._check()
        if not (isinstance(self.reference, str) and self.reference):
            self._fail("reference", f"must be a digit name, got {self.reference!r}")


@dataclass(frozen=True)
class LateralSettings(_Family):
    """Lateral pinch (Algorithm 2): thumb pad against the index phalanges.

    Attributes
    ----------
    eps_hl : distance tolerance, HL.
    spans_hl : pinch spans, HL.
    samples : points sampled per phalanx segment, endpoints included (at least 2).
    """

    _NAME: ClassVar[str] = "lateral"

    eps_hl: float = paper.LATERAL.eps_hl
    spans_hl: tuple[float, ...] = paper.LATERAL.spans_hl
    samples: int = paper.LATERAL_SAMPLES

    def _check(self) -> None:
        self._positive("eps_hl")
        self._spans("spans_hl")
        self._whole("samples", 2)


@dataclass(frozen=True)
class TipSettings(_Family):
    """Tip pinch (Algorithm 3): fingertip distance.

    Attributes
    ----------
    eps_hl : distance tolerance, HL.
    spans_hl : pinch spans, HL.
    finger_ranges : joint ranges used for the fingers in tip pinch only: a joint-name suffix
        (``mcp_fe`` matches ``index_mcp_fe``) -> ``(lower, upper)``, radians. Empty: the
        model's ranges (``paper.TIP_FINGER_RANGE`` is the one that reproduces Table 15).
    full_denominator : with ``finger_ranges``, divide by the full grid's size (the paper's
        inferred setting) instead of the restricted grid's.
    """

    _NAME: ClassVar[str] = "tip"

    eps_hl: float = paper.TIP.eps_hl
    spans_hl: tuple[float, ...] = paper.TIP.spans_hl
    finger_ranges: Mapping[str, tuple[float, float]] = field(default_factory=dict, hash=False)
    full_denominator: bool = paper.TIP_FULL_DENOMINATOR

    def _check(self) -> None:
        self._positive("eps_hl")
        self._spans("spans_hl")
        self._flag("full_denominator")
        if not isinstance(self.finger_ranges, Mapping):
            self._fail("finger_ranges", f"must map joint suffixes to (lower, upper), got {self.finger_ranges!r}")
        ranges = {}
        for suffix, pair in self.finger_ranges.items():
            if not (isinstance(suffix, str) and suffix):
                self._fail("finger_ranges", f"keys must be joint-name suffixes, got {suffix!r}")
            ok = isinstance(pair, list | tuple) and len(pair) == 2 and all(_is_number(v) and math.isfinite(v)
                                                                             for v in pair)
            if not ok or pair[0] > pair[1]:
                self._fail("finger_ranges", f"'{suffix}' must be (lower, upper) with finite lower <= upper "
                                            f"(radians), got {pair!r}")
            ranges[suffix] = (float(pair[0]), float(pair[1]))
        self._set("finger_ranges", ranges)


#: What ``--samples`` (and a sweep's ``evaluate.samples``) say for ``samples=None``: each digit's
#: own grid is its sample set.
GRID_SAMPLES = "grid"


@dataclass(frozen=True)
class MeasureSettings(_Family):
    """What a ratio measures: the paper's grid counts, or the converged measure (beyond the paper).

    Attributes
    ----------
    kind : ``paper`` (Algorithms 1-3 on the grids) or ``converged`` (the fraction of a digit's joint
        box from which the pinch forms with some partner configuration in the partner's continuous
        box: proven lower and upper bounds and a standard error).
    samples : scrambled-Sobol samples of each digit's box (default ``paper.CONVERGED_DEFAULT_SAMPLES``);
        None: the digit's own grid is the sample set.
    seed : seed of the scrambles; replicates : independent scrambles (at most ``samples``).
    angle_tol, contact_tol_hl : the solver's tolerances: parallel (radians) and contact (HL).
    seeds : partner starting configurations searched from per sample.
    """

    _NAME: ClassVar[str] = "measure"
    #: Fewest samples of a Sobol sample set; the parallel tolerance stays below this (radians).
    MIN_SAMPLES: ClassVar[int] = 16
    MAX_ANGLE_TOL: ClassVar[float] = 0.1

    kind: str = paper.MEASURE
    samples: int | None = paper.CONVERGED_DEFAULT_SAMPLES
    seed: int = paper.CONVERGED_SEED
    replicates: int = paper.CONVERGED_REPLICATES
    angle_tol: float = paper.CONVERGED_ANGLE_TOL
    contact_tol_hl: float = paper.CONVERGED_CONTACT_TOL_HL
    seeds: int = paper.CONVERGED_SEEDS

    def _check(self) -> None:
        if self.kind not in paper.MEASURES:
            self._fail("kind", f"must be one of {', '.join(paper.MEASURES)}, got {self.kind!r}")
        if self.samples is not None:
            self._whole("samples", self.MIN_SAMPLES)
        for name, minimum in (("seed", 0), ("replicates", 2), ("seeds", 1)):
            self._whole(name, minimum)
        if self.samples is not None and self.replicates > self.samples:
            self._fail("replicates", f"must be at most samples ({self.samples}), got {self.replicates}")
        self._positive("angle_tol", below=self.MAX_ANGLE_TOL)
        self._positive("contact_tol_hl")


#: The settings a pinch's results carry, by pinch type.
PinchSettings = AlignmentSettings | LateralSettings | TipSettings
PINCH_SETTINGS: dict[str, type[PinchSettings]] = {
    "alignment": AlignmentSettings, "no_thumb": NoThumbSettings, "lateral": LateralSettings, "tip": TipSettings}
#: The family of ``Settings`` each pinch reads.
_PINCH_FAMILY = {"alignment": "alignment", "no_thumb": "alignment", "lateral": "lateral", "tip": "tip"}

#: Flat option names (``evaluate``'s keyword overrides, the CLI's and notebooks' vocabulary)
#: -> (family, field).
OPTIONS: dict[str, tuple[str, str]] = {
    "resolution": ("grid", "resolution"), "step_deg": ("grid", "step_deg"),
    "eps": ("alignment", "eps"), "overlap": ("alignment", "overlap"),
    "lateral_eps": ("lateral", "eps_hl"), "lateral_spans": ("lateral", "spans_hl"), "lateral_samples": ("lateral", "samples"),
    "tip_eps": ("tip", "eps_hl"), "tip_spans": ("tip", "spans_hl"), "tip_ranges": ("tip", "finger_ranges"),
    "tip_full_denominator": ("tip", "full_denominator"),
    "measure": ("measure", "kind"), "samples": ("measure", "samples"), "seed": ("measure", "seed"),
    "replicates": ("measure", "replicates"), "angle_tol": ("measure", "angle_tol"), "contact_tol": ("measure", "contact_tol_hl"),
}
_FLAT_NAME = {f"{family}.{name}": flat for flat, (family, name) in OPTIONS.items()}


@dataclass(frozen=True, init=False)
class Settings:
    """Every option of one evaluation; the defaults are the paper's (``handpinch.paper``).

    ``Settings(grid=GridSettings(step_deg=5))`` sets a family; flat option names (those of
    ``OPTIONS``, e.g. ``Settings(eps=1e-4, tip_ranges=paper.TIP_FINGER_RANGE)``) set single
    fields over the families given. A family of the wrong type, an unknown flat option or a
    value a family refuses raise :class:`~handpinch.errors.OptionError`.

    Attributes
    ----------
    grid : the joint grid; alignment : alignment and no-thumb pinch; lateral, tip : the span
        sweeps of lateral and tip pinch; measure : the paper's measure or the converged one.
    """

    grid: GridSettings
    alignment: AlignmentSettings
    lateral: LateralSettings
    tip: TipSettings
    measure: MeasureSettings  # a new family becomes a field here (and a parameter below)

    def __init__(self, grid: GridSettings | None = None, alignment: AlignmentSettings | None = None,
                 lateral: LateralSettings | None = None, tip: TipSettings | None = None,
                 measure: MeasureSettings | str | None = None, **options: Any) -> None:
        if isinstance(measure, str):  # the flat option ``measure`` (the measure's kind), not the family
            options, measure = {"measure": measure, **options}, None
        given: dict[str, Any] = {"grid": grid, "alignment": alignment, "lateral": lateral, "tip": tip, "measure": measure}
        for name, value in given.items():
            kind = _KINDS[name]
            if value is None:
                value = kind()
            elif type(value) is not kind:
                raise OptionError(name, f"must be a {kind.__name__}, got {type(value).__name__}")
            object.__setattr__(self, name, value)
        self._apply(options)

    def _apply(self, options: Mapping[str, Any]) -> None:
        """Set flat options over the families, while this object is being built."""
        changes: dict[str, dict[str, Any]] = {}
        for name, value in options.items():
            if name not in OPTIONS:
                raise OptionError(name, f"unknown option; valid: {', '.join(OPTIONS)}")
            family, key = OPTIONS[name]
            changes.setdefault(family, {})[key] = value
        for family, values in changes.items():
            try:
                object.__setattr__(self, family, replace(getattr(self, family), **values))
            except OptionError as exc:  # name the option as the caller wrote it
                raise OptionError(_FLAT_NAME.get(exc.option, exc.option), exc.message) from None

    def with_options(self, **options: Any) -> Settings:
        """A copy with flat options (``OPTIONS``: ``resolution=``, ``tip_eps=`` ...) applied."""
        copy = Settings(**{f.name: getattr(self, f.name) for f in fields(self)})
        copy._apply(options)  # not through __init__: ``measure`` names a family and a flat option
        return copy

    def for_pinch(self, pinch: str) -> PinchSettings:
        """The settings a pinch reads, as its results record them (no-thumb adds its reference)."""
        if pinch not in PINCH_SETTINGS:
            raise NotFoundError("pinch type", pinch, PINCH_SETTINGS)
        family, kind = getattr(self, _PINCH_FAMILY[pinch]), PINCH_SETTINGS[pinch]
        return family if type(family) is kind else kind(**vars(family))

    def to_dict(self) -> dict[str, Any]:
        """The JSON form: grid and alignment fields at the top level, the others nested."""
        out: dict[str, Any] = {k: v for name in _TOP for k, v in getattr(self, name).to_dict().items()}
        return out | {name: getattr(self, name).to_dict() for name in _NESTED}

    @classmethod
    def from_dict(cls, data: Mapping[str, Any]) -> Settings:
        """Read ``to_dict``'s form, missing families and fields at their defaults (``OptionError``,
        naming the key, for an unknown key or a value a family refuses)."""
        if not isinstance(data, Mapping):
            raise OptionError("settings", f"must be a mapping, got {type(data).__name__}")
        owner = {f.name: family for family in _TOP for f in fields(_KINDS[family])}  # type: ignore[arg-type]
        parts: dict[str, dict[str, Any]] = {family: {} for family in _TOP}
        for key, value in ((k, v) for k, v in data.items() if k not in _NESTED):
            if key not in owner:
                raise OptionError(key, f"unknown setting; valid: {', '.join([*owner, *_NESTED])}")
            parts[owner[key]][key] = value
        families = {name: _KINDS[name].from_dict(parts[name]) for name in _TOP}
        families.update({name: _KINDS[name].from_dict(data[name]) for name in _NESTED if name in data})
        return cls(**families)


#: The type of each family of ``Settings``.
_KINDS: dict[str, type[_Family]] = {"grid": GridSettings, "alignment": AlignmentSettings,
                                    "lateral": LateralSettings, "tip": TipSettings, "measure": MeasureSettings}
#: Families whose fields sit at the top of the dict form (the JSON contract's ``resolution``,
#: ``eps``), and families nested under their own name (where a new family goes).
_TOP = ("grid", "alignment")
_NESTED = ("lateral", "tip", "measure")


def _is_number(value: Any) -> bool:
    """A real number (numpy scalars included), never a bool."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _plain(value: Any) -> Any:
    if isinstance(value, tuple | list):
        return [_plain(v) for v in value]
    if isinstance(value, Mapping):
        return {str(k): _plain(v) for k, v in value.items()}
    return value

"""The sweep file: which models, which xacro args vary and how, what is evaluated, what ranks.

``read_sweep`` checks the whole file before anything runs or is written: unknown keys, empty
ranges, parameters the xacro does not declare, model files that do not exist and evaluation
options the settings refuse are each one :class:`~handpinch.errors.SpecError` naming the file
and the key (``parameters.finger_a3.range``). Only plain YAML is read (``yaml.safe_load``).
"""

from __future__ import annotations

import math
import numbers
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import yaml

from ..errors import HandpinchError, SpecError
from ..loaders.xmlsafe import parse_xml_text
from ..paper import MEASURES, data_dir
from ..results import PINCHES
from ..settings import GRID_SAMPLES, Settings

TOP_KEYS = ("model", "args", "parameters", "design", "evaluate", "objectives", "pareto")
DESIGNS = ("grid", "sobol", "random")
#: ``evaluate.measure`` when the sweep file does not name one.
DEFAULT_MEASURE = "paper"
#: ``evaluate:`` key -> ``handpinch.evaluate`` option.
EVALUATE_OPTIONS = {"resolution": "resolution", "step": "step_deg", "eps": "eps",
                    "lateral_eps": "lateral_eps", "tip_eps": "tip_eps", "samples": "samples",
                    "seed": "seed", "replicates": "replicates", "angle_tol": "angle_tol",
                    "contact_tol": "contact_tol"}
EVALUATE_KEYS = ("pinches", "measure", "spec", *EVALUATE_OPTIONS)
#: ``evaluate:`` keys that only the converged measure reads.
CONVERGED_ONLY = ("samples", "seed", "replicates", "angle_tol", "contact_tol")
MODEL_SUFFIXES = {".xacro": "xacro", ".urdf": "urdf", ".xml": "mjcf"}
#: Objective ``digit:`` value meaning the mean over the hand's fingers.
FINGERS = "fingers"
_XACRO_NS = "http://www.ros.org/wiki/xacro"


@dataclass(frozen=True)
class Parameter:
    """A xacro arg that varies: explicit ``values`` or a ``range`` [lo, hi] with ``samples``."""

    name: str
    values: tuple[Any, ...] = ()
    lo: float | None = None
    hi: float | None = None
    samples: int | None = None

    def grid_values(self) -> tuple[Any, ...]:
        """The values a grid design takes: ``values``, or ``samples`` evenly spaced in the range."""
        if self.values:
            return self.values
        assert self.lo is not None and self.hi is not None and self.samples
        if self.samples == 1:
            return ((self.lo + self.hi) / 2,)
        step = (self.hi - self.lo) / (self.samples - 1)
        return tuple(self.lo + i * step for i in range(self.samples))

    def at(self, u: float) -> Any:
        """The value at ``u`` in [0, 1): a point of the range, or one of the ``values``."""
        if self.values:
            return self.values[min(int(u * len(self.values)), len(self.values) - 1)]
        assert self.lo is not None and self.hi is not None
        return self.lo + u * (self.hi - self.lo)


@dataclass(frozen=True)
class Objective:
    """A number to rank candidates by: a pinch's ratio for a digit (or the fingers' mean),
    optionally at one span (hand lengths); ``goal`` is ``max`` or ``min``."""

    name: str
    pinch: str
    digit: str
    span: float | None = None
    goal: str = "max"


@dataclass(frozen=True)
class SweepSpec:
    """A checked sweep file.

    Attributes
    ----------
    path : the sweep file; text : its text (copied into the output folder).
    models : model files (one ``.xacro`` with parameters, or files compared as they are).
    args : fixed xacro args; parameters : the args that vary.
    design : ``grid``, ``sobol`` or ``random``; n, seed : size and seed of the last two.
    pinches, options : what ``handpinch.evaluate`` is given (flat options).
    hand_spec : a hand spec file applied to every candidate, or None.
    objectives : what the report ranks by; pareto : the two objectives of the Pareto front.
    """

    path: Path
    text: str
    models: tuple[Path, ...]
    args: dict[str, str]
    parameters: tuple[Parameter, ...]
    design: str
    n: int | None
    seed: int
    pinches: tuple[str, ...]
    options: dict[str, Any]
    hand_spec: Path | None
    objectives: tuple[Objective, ...]
    pareto: tuple[str, str] | None = field(default=None)


def read_sweep(path: str | Path) -> SweepSpec:
    """Read and check a sweep file (``docs/sweeps.md``).

    Raises
    ------
    SpecError
        The file is missing, not plain YAML, or a key is unknown or has a value that cannot be
        used; the message names the file and the key.
    """
    path = Path(path)
    if not path.is_file():
        raise SpecError(path, None, "no such sweep file")
    try:
        text = path.read_text(encoding="utf-8")
        data = yaml.safe_load(text)
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        raise SpecError(path, None, f"not a valid YAML sweep file: {' '.join(str(exc).split())}") from None
    data = {} if data is None else data
    if not isinstance(data, dict):
        raise SpecError(path, None, f"expected a mapping of {', '.join(TOP_KEYS)}")
    _known(path, data, TOP_KEYS, None)
    models = _models(path, data.get("model"))
    args = {str(k): _scalar(path, f"args.{k}", v) for k, v in _mapping(path, data.get("args"), "args").items()}
    parameters = tuple(_parameter(path, str(k), v)
                       for k, v in _mapping(path, data.get("parameters"), "parameters").items())
    _check_xacro_args(path, models, args, parameters)
    design, n, seed = _design(path, data.get("design", "grid"), parameters)
    pinches, options, hand_spec = _evaluate(path, _mapping(path, data.get("evaluate"), "evaluate"))
    objectives = _objectives(path, data.get("objectives"), pinches)
    pareto = _pareto(path, data.get("pareto"), objectives)
    return SweepSpec(path, text, models, args, parameters, design, n, seed, pinches, options,
                     hand_spec, objectives, pareto)


# --------------------------------------------------------------------------- parts


def _known(path: Path, data: dict, keys: tuple[str, ...], where: str | None) -> None:
    for k in data:
        if k not in keys:
            key = f"{where}.{k}" if where else str(k)
            raise SpecError(path, key, f"unknown key; valid: {', '.join(keys)}")


def _mapping(path: Path, value: Any, key: str) -> dict:
    if value is None:
        return {}
    if not isinstance(value, dict):
        raise SpecError(path, key, f"expected a mapping, got {type(value).__name__}")
    return value


def _number(path: Path, key: str, value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, numbers.Real) or not math.isfinite(value):
        raise SpecError(path, key, f"expected a finite number, got {value!r}")
    return float(value)


def _count(path: Path, key: str, value: Any) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise SpecError(path, key, f"expected a whole number of at least 1, got {value!r}")
    return value


def _scalar(path: Path, key: str, value: Any) -> str:
    if isinstance(value, bool) or not isinstance(value, str | numbers.Real):
        raise SpecError(path, key, f"expected a number or a string, got {value!r}")
    return str(value)


def _models(path: Path, value: Any) -> tuple[Path, ...]:
    if value is None:
        return (data_dir("xacro") / "hand.xacro",)
    items = value if isinstance(value, list) else [value]
    if not items:
        raise SpecError(path, "model", "names no model file")
    out = []
    for i, item in enumerate(items):
        key = f"model[{i}]" if isinstance(value, list) else "model"
        if not isinstance(item, str) or not item.strip():
            raise SpecError(path, key, f"expected a file name, got {item!r}")
        file = (path.parent / item).resolve()
        if not file.is_file():
            raise SpecError(path, key, f"{item}: no such model file")
        if file.suffix.lower() not in MODEL_SUFFIXES:
            raise SpecError(path, key, f"{item}: expected one of {', '.join(MODEL_SUFFIXES)}")
        out.append(file)
    return tuple(out)


def _parameter(path: Path, name: str, value: Any) -> Parameter:
    key = f"parameters.{name}"
    if isinstance(value, list):
        value = {"values": value}
    value = _mapping(path, value, key)
    _known(path, value, ("values", "range", "samples"), key)
    if ("values" in value) == ("range" in value):
        raise SpecError(path, key, "give either values: [...] or range: [lo, hi]")
    if "values" in value:
        values = value["values"]
        if not isinstance(values, list) or not values:
            raise SpecError(path, f"{key}.values", "expected a non-empty list")
        if "samples" in value:
            raise SpecError(path, f"{key}.samples", "only a range takes samples")
        for i, v in enumerate(values):
            _scalar(path, f"{key}.values[{i}]", v)
        return Parameter(name, values=tuple(values))
    rng = value["range"]
    if not isinstance(rng, list) or len(rng) != 2:
        raise SpecError(path, f"{key}.range", f"expected [lo, hi], got {rng!r}")
    lo, hi = (_number(path, f"{key}.range", v) for v in rng)
    if not lo < hi:
        raise SpecError(path, f"{key}.range", f"empty range [{lo:g}, {hi:g}]: lo must be below hi")
    samples = _count(path, f"{key}.samples", value["samples"]) if "samples" in value else None
    return Parameter(name, lo=lo, hi=hi, samples=samples)


def xacro_sources(xacro: Path) -> list[Path]:
    """A xacro file and the files it includes by a plain path (not ``$(find ...)``), in order."""
    seen: list[Path] = []
    todo = [xacro.resolve()]
    while todo:
        file = todo.pop(0)
        if file in seen or not file.is_file():
            continue
        seen.append(file)
        for el in _xacro_root(file).iter(f"{{{_XACRO_NS}}}include"):
            target = el.get("filename", "")
            if target and "$" not in target:
                todo.append((file.parent / target).resolve())
    return seen


def declared_args(xacro: Path) -> set[str]:
    """The ``<xacro:arg>`` names of a xacro file and of the files it includes by a plain path."""
    return {el.get("name", "") for file in xacro_sources(xacro)
            for el in _xacro_root(file).iter(f"{{{_XACRO_NS}}}arg") if el.get("name")}


def _xacro_root(file: Path):
    return parse_xml_text(file.read_bytes(), str(file))


def _check_xacro_args(path: Path, models: tuple[Path, ...], args: dict, parameters: tuple) -> None:
    given = [("args", k) for k in args] + [("parameters", p.name) for p in parameters]
    if not given:
        return
    for i, model in enumerate(models):
        mkey = f"model[{i}]" if len(models) > 1 else "model"
        if model.suffix.lower() != ".xacro":
            raise SpecError(path, given[0][0], f"only a .xacro model takes args; {mkey} is {model.name}")
        try:
            declared = declared_args(model)
        except HandpinchError as exc:
            raise SpecError(path, mkey, str(exc)) from None
        for where, name in given:
            if name not in declared:
                raise SpecError(path, f"{where}.{name}", f"{model.name} declares no xacro arg '{name}'; "
                                f"valid: {', '.join(sorted(declared)) or '(none)'}")
    dup = {p.name for p in parameters} & set(args)
    if dup:
        raise SpecError(path, f"args.{sorted(dup)[0]}", "is also a varied parameter")


def _design(path: Path, value: Any, parameters: tuple[Parameter, ...]) -> tuple[str, int | None, int]:
    if isinstance(value, str):
        value = {"type": value}
    value = _mapping(path, value, "design")
    _known(path, value, ("type", "n", "seed"), "design")
    kind = value.get("type", "grid")
    if kind not in DESIGNS:
        raise SpecError(path, "design.type", f"unknown design {kind!r}; valid: {', '.join(DESIGNS)}")
    seed = value.get("seed", 0)
    if isinstance(seed, bool) or not isinstance(seed, int) or seed < 0:
        raise SpecError(path, "design.seed", f"expected a whole number >= 0, got {seed!r}")
    if kind == "grid":
        if "n" in value:
            raise SpecError(path, "design.n", "a grid's size is the product of its parameters' samples")
        for p in parameters:
            if not p.values and p.samples is None:
                raise SpecError(path, f"parameters.{p.name}.samples", "a range in a grid design needs samples")
        return kind, None, seed
    if "n" not in value:
        raise SpecError(path, "design.n", f"a {kind} design needs n, the number of candidates")
    if not parameters:
        raise SpecError(path, "parameters", f"a {kind} design needs at least one parameter")
    return kind, _count(path, "design.n", value["n"]), seed


def _evaluate(path: Path, value: dict) -> tuple[tuple[str, ...], dict[str, Any], Path | None]:
    _known(path, value, EVALUATE_KEYS, "evaluate")
    measure = value.get("measure", DEFAULT_MEASURE)
    if measure not in MEASURES:
        raise SpecError(path, "evaluate.measure", f"no measure {measure!r}; valid: {', '.join(MEASURES)}")
    pinches = value.get("pinches", list(PINCHES))
    pinches = [pinches] if isinstance(pinches, str) else pinches
    if not isinstance(pinches, list) or not pinches:
        raise SpecError(path, "evaluate.pinches", f"expected a list of {', '.join(PINCHES)}")
    for p in pinches:
        if p not in PINCHES:
            raise SpecError(path, "evaluate.pinches", f"no pinch type {p!r}; valid: {', '.join(PINCHES)}")
    if value.get("samples") == GRID_SAMPLES:  # each digit's own grid as its sample set
        value = {**value, "samples": None}
    for key in CONVERGED_ONLY:
        if key in value and measure != "converged":
            raise SpecError(path, f"evaluate.{key}", f"is an option of the converged measure, not of '{measure}'")
    options = {EVALUATE_OPTIONS[k]: value[k] for k in EVALUATE_OPTIONS if k in value}
    for key, option in EVALUATE_OPTIONS.items():
        if key in value:
            try:
                Settings().with_options(measure=measure, **{option: value[key]})
            except HandpinchError as exc:
                raise SpecError(path, f"evaluate.{key}", getattr(exc, "message", str(exc))) from None
    if "step_deg" in options:
        options["resolution"] = None  # a step overrides the preset, as --step does
    options["measure"] = measure
    hand_spec = None
    if value.get("spec") is not None:
        if not isinstance(value["spec"], str):
            raise SpecError(path, "evaluate.spec", f"expected a file name, got {value['spec']!r}")
        hand_spec = (path.parent / value["spec"]).resolve()
        if not hand_spec.is_file():
            raise SpecError(path, "evaluate.spec", f"{value['spec']}: no such hand spec file")
    return tuple(dict.fromkeys(pinches)), options, hand_spec


def _objectives(path: Path, value: Any, pinches: tuple[str, ...]) -> tuple[Objective, ...]:
    if value is None:  # by default each pinch's thumb ratio (the index's for no-thumb pinch)
        return tuple(Objective(p, p, "index" if p == "no_thumb" else "thumb") for p in pinches)
    value = _mapping(path, value, "objectives")
    out = []
    for name, item in value.items():
        key = f"objectives.{name}"
        item = _mapping(path, item, key)
        _known(path, item, ("pinch", "digit", "span", "goal"), key)
        pinch = item.get("pinch")
        if pinch not in pinches:
            raise SpecError(path, f"{key}.pinch", f"expected one of the evaluated pinches "
                            f"({', '.join(pinches)}), got {pinch!r}")
        digit = item.get("digit", "thumb")
        if not isinstance(digit, str):
            raise SpecError(path, f"{key}.digit", f"expected a digit name or '{FINGERS}', got {digit!r}")
        span = item.get("span")
        if span is not None:
            if pinch not in ("lateral", "tip"):
                raise SpecError(path, f"{key}.span", "only lateral and tip pinch have spans")
            span = _number(path, f"{key}.span", span)
        goal = item.get("goal", "max")
        if goal not in ("max", "min"):
            raise SpecError(path, f"{key}.goal", f"expected max or min, got {goal!r}")
        out.append(Objective(str(name), pinch, digit, span, goal))
    return tuple(out)


def _pareto(path: Path, value: Any, objectives: tuple[Objective, ...]) -> tuple[str, str] | None:
    names = [o.name for o in objectives]
    if value is None:
        return (names[0], names[1]) if len(names) >= 2 else None
    if not isinstance(value, list) or len(value) != 2 or value[0] == value[1]:
        raise SpecError(path, "pareto", f"expected two different objective names, got {value!r}")
    for v in value:
        if v not in names:
            raise SpecError(path, "pareto", f"no objective {v!r}; valid: {', '.join(names)}")
    return (value[0], value[1])

"""Hand specs: which joints and frames of a model form each digit, and where the hand frame is.

A spec is what a designer writes (or lets handpinch detect) to tell the toolkit how to read a
hand model. ``docs/hand-spec.md`` documents the YAML form.
"""

from __future__ import annotations

import math
import os
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

import pinocchio as pin
import yaml

from .errors import SpecError
from .paper import DIGITS

#: Keys a spec file may have at the top level and per digit.
TOP_KEYS = ("name", "root", "hand_length", "hand_frame", "digits", "ranges", "couplings", "mirror")
DIGIT_KEYS = ("joints", "tip", "distal", "points", "ranges")


@dataclass(frozen=True)
class DigitSpec:
    """How one digit is read from the model.

    Attributes
    ----------
    name : digit name (``thumb``, ``index``, ``middle``, ``ring``, ``little`` or the hand's own).
    joints : the independent joints its grid spans, root to tip (mimic joints follow them);
        empty to take them from detection.
    tip : frame of the fingertip point; None to detect it.
    tip_offset : ``(parent frame, (x, y, z))``: the tip is a new frame at this offset in the
        parent frame (a link or joint frame); it is added to the model and named ``tip``
        (default ``<digit>_tip``).
    distal : frame of the distal joint (start of the distal phalanx); default: the joint frame of
        the tip frame's parent joint.
    points : frames of the phalanx points root to tip (knuckle, PIP, DIP, tip) for lateral
        pinch; default: the distinct joint origins of the chain, then the tip.
    ranges : joint range overrides ``joint -> (lower, upper)`` in radians (e.g. for continuous
        joints or to restrict a range).
    """

    name: str
    joints: tuple[str, ...]
    tip: str | None
    distal: str | None = None
    points: tuple[str, ...] | None = None
    ranges: dict[str, tuple[float, float]] = field(default_factory=dict)
    tip_offset: tuple[str, tuple[float, float, float]] | None = None


@dataclass(frozen=True)
class HandSpec:
    """How a whole hand is read from its model.

    Attributes
    ----------
    digits : digit specs in the order thumb, index, middle, ring, little (those present).
    hand_frame : name of a model frame that is the paper's hand frame ``P_o x_o y_o z_o``
        (z_o along the fingers, x_o toward the palm side, y_o toward the thumb), or None for a
        frame given by ``hand_rotation``/``hand_origin`` in the model's world frame.
    hand_rotation : 3x3 rotation (rows: nothing special; columns are x_o, y_o, z_o expressed in
        the world frame), used when ``hand_frame`` is None. None means identity.
    hand_origin : origin of the hand frame in the world frame, used when ``hand_frame`` is None.
    hand_length : hand length HL in model units; None to estimate it.
    name : hand name shown in reports.
    root : link at which the hand is cut out of a larger robot (joints above it are locked).
    ranges : joint range overrides for any digit ``joint -> (lower, upper)``.
    couplings : ``joint -> (follows, multiplier, offset)``: ``q_joint = multiplier * q_follows
        + offset``, for couplings the model does not express (MJCF tendons, linkages).
    digits_given : True when the spec lists digits (detection does not add or drop any).
    handedness : ``right`` or ``left``, measured when the hand is built (the thumb's side in
        the hand frame, times the frame's orientation) and recorded in ``hand.spec``; not a key
        of the spec file (``mirror`` is).
    mirror : False to evaluate a hand in its frame as given even when the thumb is on -y_o;
        None or True reflect such a frame so a left hand is evaluated as its mirror right hand.
    """

    digits: dict[str, DigitSpec]
    hand_frame: str | None = None
    hand_rotation: tuple[tuple[float, ...], ...] | None = None
    hand_origin: tuple[float, float, float] | None = None
    hand_length: float | None = None
    name: str | None = None
    root: str | None = None
    ranges: dict[str, tuple[float, float]] = field(default_factory=dict)
    couplings: dict[str, tuple[str, float, float]] = field(default_factory=dict)
    digits_given: bool = True
    handedness: str | None = None
    mirror: bool | None = None


def spec_from_names(model: pin.Model) -> HandSpec | None:
    """Read a hand whose joints and frames follow handpinch's naming (``index_mcp_fe``, ``thumb_tip``).

    Returns None when the model does not follow it (some digit lacks a ``<digit>_tip`` frame or
    any joint whose name starts with ``<digit>_``).
    """
    digits: dict[str, DigitSpec] = {}
    frame_names = {f.name for f in model.frames}
    for digit in DIGITS:
        tip = f"{digit}_tip"
        joints = tuple(
            model.names[j]
            for j in range(1, model.njoints)
            if model.names[j].startswith(f"{digit}_") and model.joints[j].nq > 0
        )
        if not joints:
            continue
        if tip not in frame_names:
            return None
        digits[digit] = DigitSpec(name=digit, joints=joints, tip=tip)
    if "thumb" not in digits or len(digits) < 2:
        return None
    return HandSpec(digits=digits)


# --------------------------------------------------------------------------- YAML


def read_spec(path: str | os.PathLike) -> HandSpec:
    """Read a YAML hand spec (``docs/hand-spec.md``); only plain YAML is accepted (safe_load).

    Raises
    ------
    SpecError
        The file is missing, is not plain YAML, or has unknown keys or bad values; the message
        names the file and the key.
    """
    path = Path(path)
    if not path.is_file():
        raise SpecError(path, None, "no such hand spec file")
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8"))
    except (yaml.YAMLError, UnicodeDecodeError) as exc:
        first = " ".join(str(exc).split())
        raise SpecError(path, None, f"not a valid YAML hand spec: {first}") from None
    if data is None:
        data = {}
    return spec_from_dict(data, str(path))


def spec_from_dict(data: Any, where: str) -> HandSpec:
    """A HandSpec from the plain data of a spec file (see ``read_spec``)."""
    _mapping(data, where, None)
    _known(data, TOP_KEYS, where, None)
    hand_frame, rotation, origin = _hand_frame(data.get("hand_frame"), where)
    digits = {}
    raw_digits = data.get("digits")
    if raw_digits is not None:
        _mapping(raw_digits, where, "digits")
        if not raw_digits:
            raise SpecError(where, "digits", "the spec lists no digits (digits is empty); list at least "
                            "a thumb and a finger, or leave 'digits' out to detect them")
        for name, d in raw_digits.items():
            digits[str(name)] = _digit(name, d, where)
    couplings = _couplings(data.get("couplings"), where)
    hl = data.get("hand_length")
    if hl is not None:
        hl = _num(hl, where, "hand_length")
        if hl <= 0:
            raise SpecError(where, "hand_length", f"must be positive, got {hl}")
    return HandSpec(
        digits=digits,
        hand_frame=hand_frame,
        hand_rotation=rotation,
        hand_origin=origin,
        hand_length=hl,
        name=_opt_str(data.get("name"), where, "name"),
        root=_opt_str(data.get("root"), where, "root"),
        ranges=_ranges(data.get("ranges"), where, "ranges"),
        couplings=couplings,
        digits_given=raw_digits is not None,
        mirror=_opt_bool(data.get("mirror"), where, "mirror"),
    )


def _hand_frame(frame: Any, where: str) -> tuple[str | None, tuple[tuple[float, ...], ...] | None,
                                                 tuple[float, float, float] | None]:
    """``hand_frame``: a frame name, or a mapping of ``rotation`` (3 rows) and ``origin``."""
    hand_frame = rotation = origin = None
    if isinstance(frame, str):
        hand_frame = frame
    elif frame is not None:
        _mapping(frame, where, "hand_frame")
        _known(frame, ("rotation", "origin"), where, "hand_frame")
        if "rotation" in frame:
            rows = _seq(frame["rotation"], where, "hand_frame.rotation", 3, "rows")
            rotation = tuple(_vec3(row, where, f"hand_frame.rotation[{i}]")
                             for i, row in enumerate(rows))
        if "origin" in frame:
            origin = _vec3(frame["origin"], where, "hand_frame.origin")
    return hand_frame, rotation, origin


def _digit(name: Any, d: Any, where: str) -> DigitSpec:
    """One entry of ``digits``; a tip given as a mapping is a new frame on ``parent``."""
    d = {} if d is None else d
    _mapping(d, where, f"digits.{name}")
    _known(d, DIGIT_KEYS, where, f"digits.{name}")
    tip, tip_offset = d.get("tip"), None
    if isinstance(tip, dict):
        _known(tip, ("parent", "xyz", "name"), where, f"digits.{name}.tip")
        if "parent" not in tip:
            raise SpecError(where, f"digits.{name}.tip", "needs 'parent' (a link or frame)")
        tip_offset = (_str(tip["parent"], where, f"digits.{name}.tip.parent"),
                      _vec3(tip.get("xyz", [0, 0, 0]), where, f"digits.{name}.tip.xyz"))
        tip = _str(tip.get("name", f"{name}_tip"), where, f"digits.{name}.tip.name")
    points = _names(d.get("points"), where, f"digits.{name}.points")
    return DigitSpec(
        name=str(name),
        joints=_names(d.get("joints"), where, f"digits.{name}.joints"),
        tip=_opt_str(tip, where, f"digits.{name}.tip"),
        distal=_opt_str(d.get("distal"), where, f"digits.{name}.distal"),
        points=points or None,
        ranges=_ranges(d.get("ranges"), where, f"digits.{name}.ranges"),
        tip_offset=tip_offset,
    )


def _couplings(raw: Any, where: str) -> dict[str, tuple[str, float, float]]:
    """``couplings``: follower joint -> ``follows``, ``multiplier`` (1), ``offset`` (0)."""
    couplings = {}
    if raw is not None:
        _mapping(raw, where, "couplings")
    for joint, c in (raw or {}).items():
        _mapping(c, where, f"couplings.{joint}")
        _known(c, ("follows", "multiplier", "offset"), where, f"couplings.{joint}")
        if "follows" not in c:
            raise SpecError(where, f"couplings.{joint}", "needs 'follows: <joint>'")
        couplings[str(joint)] = (_str(c["follows"], where, f"couplings.{joint}.follows"),
                                 _num(c.get("multiplier", 1.0), where, f"couplings.{joint}.multiplier"),
                                 _num(c.get("offset", 0.0), where, f"couplings.{joint}.offset"))
    return couplings


def _mapping(value: Any, where: str, what: str | None) -> None:
    """Refuse a value that is not a mapping; ``what`` None means the spec as a whole."""
    if not isinstance(value, dict):
        message = f"must be a mapping, got {type(value).__name__}"
        raise SpecError(where, what, message if what else f"the spec {message}")


def _known(value: dict, keys: tuple[str, ...], where: str, what: str | None) -> None:
    """Refuse keys outside ``keys``; ``what`` is the enclosing key, None at the top level."""
    unknown = [k for k in value if k not in keys]
    if unknown:
        key = f"{what}.{unknown[0]}" if what else str(unknown[0])
        raise SpecError(where, key, f"unknown key '{unknown[0]}'; valid: {', '.join(keys)}")


def _opt_bool(value: Any, where: str, what: str) -> bool | None:
    if value is not None and not isinstance(value, bool):
        raise SpecError(where, what, f"must be true or false, got {value!r}")
    return value


def _str(value: Any, where: str, what: str) -> str:
    if not isinstance(value, str) or not value:
        raise SpecError(where, what, f"must be a name (a non-empty string), got {value!r}")
    return value


def _opt_str(value: Any, where: str, what: str) -> str | None:
    return None if value is None else _str(value, where, what)


def _names(value: Any, where: str, what: str) -> tuple[str, ...]:
    """A list of names (joints or frames); None or an empty list give ``()``."""
    if value is None:
        return ()
    if not isinstance(value, (list, tuple)):
        raise SpecError(where, what, f"must be a list of names, got {value!r}")
    return tuple(_str(v, where, f"{what}[{i}]") for i, v in enumerate(value))


def _num(value: Any, where: str, what: str) -> float:
    if isinstance(value, bool):
        raise SpecError(where, what, f"must be a number, got {value!r}")
    try:
        out = float(value)
    except (TypeError, ValueError):
        raise SpecError(where, what, f"must be a number, got {value!r}") from None
    if not math.isfinite(out):
        raise SpecError(where, what, f"must be finite, got {value!r}")
    return out


def _seq(value: Any, where: str, what: str, n: int, items: str = "numbers") -> list:
    if not isinstance(value, (list, tuple)) or len(value) != n:
        raise SpecError(where, what, f"must be a list of {n} {items}, got {value!r}")
    return list(value)


def _vec3(value: Any, where: str, what: str) -> tuple[float, float, float]:
    x, y, z = (_num(v, where, what) for v in _seq(value, where, what, 3))
    return (x, y, z)


def _ranges(value: Any, where: str, what: str) -> dict[str, tuple[float, float]]:
    if value is None:
        return {}
    _mapping(value, where, what)
    out = {}
    for joint, pair in value.items():
        lo, hi = (_num(v, where, f"{what}.{joint}") for v in _seq(pair, where, f"{what}.{joint}", 2))
        if lo > hi:
            raise SpecError(where, f"{what}.{joint}", f"is inverted [{lo}, {hi}]")
        out[str(joint)] = (lo, hi)
    return out


def _digit_to_dict(d: DigitSpec) -> dict[str, Any]:
    entry: dict[str, Any] = {}
    if d.joints:
        entry["joints"] = list(d.joints)
    if d.tip_offset is not None:
        parent, xyz = d.tip_offset
        entry["tip"] = {"parent": parent, "xyz": [round(float(v), 9) for v in xyz], "name": d.tip}
    elif d.tip is not None:
        entry["tip"] = d.tip
    if d.distal is not None:
        entry["distal"] = d.distal
    if d.points:
        entry["points"] = list(d.points)
    if d.ranges:
        order = [j for j in d.joints if j in d.ranges] + [j for j in d.ranges if j not in d.joints]
        entry["ranges"] = {j: [float(d.ranges[j][0]), float(d.ranges[j][1])] for j in order}
    return entry


def spec_to_dict(spec: HandSpec) -> dict:
    """The plain data of a spec file for ``spec`` (what ``write_spec`` writes).

    Given the resolved spec of a loaded hand (``hand.spec``), reading the data back and loading
    the same model with it gives the same hand.
    """
    out: dict[str, Any] = {}
    if spec.name:
        out["name"] = spec.name
    if spec.root:
        out["root"] = spec.root
    if spec.hand_length is not None:
        out["hand_length"] = float(spec.hand_length)
    if spec.hand_frame is not None:
        out["hand_frame"] = spec.hand_frame
    elif spec.hand_rotation is not None or spec.hand_origin is not None:
        frame: dict[str, Any] = {}
        if spec.hand_rotation is not None:
            frame["rotation"] = [[float(v) for v in row] for row in spec.hand_rotation]
        if spec.hand_origin is not None:
            frame["origin"] = [float(v) for v in spec.hand_origin]
        out["hand_frame"] = frame
    if spec.digits_given:
        out["digits"] = {name: _digit_to_dict(d) for name, d in spec.digits.items()}
    if spec.ranges:
        out["ranges"] = {j: [float(lo), float(hi)] for j, (lo, hi) in spec.ranges.items()}
    if spec.mirror is False:
        out["mirror"] = False  # the frame above is a left hand's own, thumb on -y_o
    if spec.couplings:
        out["couplings"] = {j: {"follows": f, "multiplier": float(m), "offset": float(o)}
                            for j, (f, m, o) in spec.couplings.items()}
    return out


def write_spec(spec: HandSpec, path: str | os.PathLike) -> None:
    """Write a spec (a loaded hand's ``hand.spec``: detected or given) as YAML, a starting point
    to edit.

    Raises
    ------
    SpecError
        The file cannot be written.
    """
    header = ("# handpinch hand spec (docs/hand-spec.md). hand_frame.rotation columns are\n"
              "# x_o (palm side), y_o (toward the thumb), z_o (along the fingers) in the model frame.\n")
    text = yaml.safe_dump(spec_to_dict(spec), sort_keys=False, default_flow_style=None)
    try:
        Path(path).write_text(header + text, encoding="utf-8")
    except OSError as exc:
        raise SpecError(path, None, f"cannot write the hand spec: {exc.strerror}") from None


def with_name(spec: HandSpec, name: str) -> HandSpec:
    """A copy of ``spec`` with ``name`` set when it has none."""
    return spec if spec.name else replace(spec, name=name)

"""Evaluation results as dataclasses, with JSON export and pickle-free ``.npz`` save/load."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING, Any

import numpy as np

from .errors import HandpinchError
from .grid import JointGrid

if TYPE_CHECKING:
    from .hand import Hand

#: Pinch types, in the order they are reported.
PINCHES: tuple[str, ...] = ("alignment", "no_thumb", "lateral", "tip")
PINCH_TITLES = {
    "alignment": "distal phalanx alignment (pulp / three-jaw chuck)",
    "no_thumb": "no-thumb pinch (index as reference)",
    "lateral": "lateral pinch (thumb pad vs index phalanges)",
    "tip": "tip pinch (fingertip distance)",
}
_FORMAT = "handpinch-evaluation-1"


@dataclass(frozen=True)
class DigitResult:
    """What one pinch detected for one digit.

    Attributes
    ----------
    digit : digit name.
    grid : the joint grid evaluated.
    mask : (N,) bool, configurations of the grid detected (union over partners and spans).
    evaluated : the denominator of the ratio (normally ``grid.size``).
    by_partner : partner digit -> (N,) bool, configurations detected with that partner.
    by_span : (S, N) bool, configurations detected at each span (lateral and tip pinch).
    by_segment : (K, N) bool, configurations detected on each index phalanx (lateral pinch).
    """

    digit: str
    grid: JointGrid
    mask: np.ndarray
    evaluated: int
    by_partner: dict[str, np.ndarray] = field(default_factory=dict)
    by_span: np.ndarray | None = None
    by_segment: np.ndarray | None = None

    @property
    def detected(self) -> int:
        """Number of detected configurations."""
        return int(np.count_nonzero(self.mask))

    @property
    def ratio(self) -> float:
        """Detected / evaluated."""
        return self.detected / self.evaluated if self.evaluated else float("nan")

    def tally(self) -> dict[str, Any]:
        """Counts as plain data."""
        out: dict[str, Any] = {"evaluated": self.evaluated, "detected": self.detected, "ratio": self.ratio}
        if self.by_partner:
            out["by_partner"] = {k: int(np.count_nonzero(v)) for k, v in self.by_partner.items()}
        if self.by_span is not None:
            out["by_span"] = [int(c) for c in np.count_nonzero(self.by_span, axis=1)]
        if self.by_segment is not None:
            out["by_segment"] = [int(c) for c in np.count_nonzero(self.by_segment, axis=1)]
        return out


@dataclass(frozen=True)
class PinchResult:
    """One pinch type evaluated on a hand.

    ``spans`` are in hand lengths (lateral and tip pinch); ``not_applicable`` gives the reason
    when the hand cannot form this pinch (e.g. it has no index finger), with ``digits`` empty.
    """

    pinch: str
    settings: dict[str, Any]
    digits: dict[str, DigitResult]
    spans: np.ndarray | None = None
    seconds: float = 0.0
    not_applicable: str | None = None

    def tally(self) -> dict[str, Any]:
        """Per digit counts as plain data."""
        if self.not_applicable:
            return {"not_applicable": self.not_applicable}
        return {name: r.tally() for name, r in self.digits.items()}


@dataclass(frozen=True)
class Evaluation:
    """All pinch types evaluated on one hand.

    Attributes
    ----------
    hand : hand name; hand_info : digits, joints and grid sizes as plain data.
    settings : resolution, eps and the other options used.
    pinches : pinch type -> PinchResult.
    timing_s : seconds spent per stage.
    source : the file the results were loaded from, if any (named in error messages).
    """

    hand: str
    hand_info: dict[str, Any]
    settings: dict[str, Any]
    pinches: dict[str, PinchResult]
    timing_s: dict[str, float] = field(default_factory=dict)
    source: Path | None = field(default=None, compare=False)

    def ratio(self, pinch: str, digit: str) -> float:
        """Detection ratio of a digit for a pinch (NaN where not applicable)."""
        result = self.pinches.get(pinch)
        if result is None or digit not in result.digits:
            return float("nan")
        return result.digits[digit].ratio

    def to_dict(self) -> dict[str, Any]:
        """The JSON shape of ``handpinch evaluate --json``."""
        results = {name: p.tally() for name, p in self.pinches.items()}
        return {
            "format": _FORMAT,
            "hand": {"name": self.hand, **self.hand_info},
            "settings": self.settings,
            "results": results,
            "spans_hl": {
                name: p.spans.tolist() for name, p in self.pinches.items() if p.spans is not None
            },
            "timing_s": self.timing_s,
        }

    def to_json(self, **kwargs) -> str:
        """``to_dict`` as a JSON string."""
        return json.dumps(_plain(self.to_dict()), **kwargs)

    def save(self, path: str | os.PathLike) -> Path:
        """Write masks, grids and metadata to a ``.npz`` file (no pickle)."""
        arrays: dict[str, np.ndarray] = {}
        meta: dict[str, Any] = {"format": _FORMAT, "hand": self.hand, "hand_info": self.hand_info,
                                "settings": self.settings, "timing_s": self.timing_s, "pinches": {}}
        for pname, p in self.pinches.items():
            pm: dict[str, Any] = {"settings": p.settings, "seconds": p.seconds,
                                  "not_applicable": p.not_applicable, "digits": {}}
            if p.spans is not None:
                arrays[f"{pname}/spans"] = p.spans
            for dname, r in p.digits.items():
                key = f"{pname}/{dname}"
                arrays[f"{key}/mask"] = r.mask
                for k, v in enumerate(r.grid.values):
                    arrays[f"{key}/grid/{k}"] = v
                for partner, m in r.by_partner.items():
                    arrays[f"{key}/partner/{partner}"] = m
                if r.by_span is not None:
                    arrays[f"{key}/by_span"] = r.by_span
                if r.by_segment is not None:
                    arrays[f"{key}/by_segment"] = r.by_segment
                pm["digits"][dname] = {"joints": list(r.grid.joints), "evaluated": r.evaluated,
                                       "partners": list(r.by_partner)}
            meta["pinches"][pname] = pm
        arrays["meta"] = np.array(json.dumps(_plain(meta)))
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        np.savez_compressed(path, **arrays)
        return path

    @classmethod
    def load(cls, path: str | os.PathLike) -> Evaluation:
        """Read an Evaluation written by ``save`` (never unpickles).

        Raises
        ------
        HandpinchError
            The file is missing or is not a results file written by ``save`` (not an ``.npz``,
            pickled data, metadata or arrays missing or malformed); the message names the file
            and, where known, the key at fault.
        """
        path = Path(path)
        if not path.is_file():
            raise HandpinchError(f"{path}: no such results file")
        try:
            loaded = np.load(path, allow_pickle=False)
        except Exception:  # noqa: BLE001 -- numpy's messages (pickle advice included) are not ours
            raise HandpinchError(f"{path}: {_NOT_RESULTS}") from None
        if not isinstance(loaded, np.lib.npyio.NpzFile):  # a bare .npy array
            raise HandpinchError(f"{path}: {_NOT_RESULTS}")
        try:
            with loaded as npz:
                arrays = {k: npz[k] for k in npz.files}
        except Exception:  # noqa: BLE001 -- e.g. a pickled (object) array inside the archive
            raise HandpinchError(f"{path}: {_NOT_RESULTS}") from None
        try:
            return cls._decode(arrays, path)
        except _Malformed as exc:
            raise HandpinchError(f"{path}: {_NOT_RESULTS}: {exc}") from None
        except HandpinchError as exc:
            raise HandpinchError(f"{path}: {_NOT_RESULTS}: {exc}") from None
        except Exception:  # noqa: BLE001 -- anything else malformed: still our error
            raise HandpinchError(f"{path}: {_NOT_RESULTS}") from None

    @classmethod
    def _decode(cls, arrays: dict[str, np.ndarray], path: Path) -> Evaluation:
        if "meta" not in arrays:
            raise _Malformed("no 'meta' entry")
        raw = arrays.pop("meta")
        if raw.ndim != 0 or raw.dtype.kind != "U":
            raise _Malformed("'meta' is not a JSON string")
        try:
            meta = json.loads(str(raw))
        except ValueError:
            raise _Malformed("'meta' is not valid JSON") from None
        _need(meta, dict, "meta")
        if meta.get("format") != _FORMAT:
            raise _Malformed(f"unknown format {meta.get('format')!r} in 'meta' (expected {_FORMAT!r})")
        for key, kind in (("hand", str), ("hand_info", dict), ("settings", dict),
                          ("timing_s", dict), ("pinches", dict)):
            _need(meta.get(key, _MISSING), kind, f"meta.{key}")

        def array(key: str, required: bool = True) -> np.ndarray | None:
            if key not in arrays:
                if required:
                    raise _Malformed(f"missing array '{key}'")
                return None
            return arrays[key]

        def mask(key: str, n: int, rows: bool = False, required: bool = True) -> np.ndarray | None:
            """A bool array of shape (n,), or (any, n) with ``rows``."""
            a = array(key, required)
            if a is None:
                return None
            shape_ok = (a.ndim == 2 and a.shape[1] == n) if rows else a.shape == (n,)
            if a.dtype != bool or not shape_ok:
                want = f"(S, {n})" if rows else f"({n},)"
                raise _Malformed(f"array '{key}' must be bool of shape {want}, got {a.dtype} {a.shape}")
            return a

        pinches = {}
        for pname, pm in meta["pinches"].items():
            where = f"meta.pinches.{pname}"
            _need(pm, dict, where)
            for key, kind in (("settings", dict), ("seconds", (int, float)), ("digits", dict)):
                _need(pm.get(key, _MISSING), kind, f"{where}.{key}")
            not_applicable = pm.get("not_applicable")
            _need(not_applicable, (str, type(None)), f"{where}.not_applicable")
            spans = array(f"{pname}/spans", required=False)
            if spans is not None and (spans.ndim != 1 or spans.dtype.kind != "f"):
                raise _Malformed(f"array '{pname}/spans' must be a 1-D float array")
            digits = {}
            for dname, dm in pm["digits"].items():
                dwhere = f"{where}.digits.{dname}"
                key = f"{pname}/{dname}"
                _need(dm, dict, dwhere)
                joints = _need(dm.get("joints", _MISSING), list, f"{dwhere}.joints")
                for j in joints:
                    _need(j, str, f"{dwhere}.joints")
                evaluated = _need(dm.get("evaluated", _MISSING), int, f"{dwhere}.evaluated")
                partners = _need(dm.get("partners", _MISSING), list, f"{dwhere}.partners")
                values = []
                for k in range(len(joints)):
                    v = array(f"{key}/grid/{k}")
                    if v.ndim != 1 or v.dtype.kind != "f":
                        raise _Malformed(f"array '{key}/grid/{k}' must be a 1-D float array")
                    values.append(v)
                grid = JointGrid(tuple(joints), tuple(values))
                n = grid.size
                by_span = mask(f"{key}/by_span", n, rows=True, required=False)
                by_segment = mask(f"{key}/by_segment", n, rows=True, required=False)
                digits[dname] = DigitResult(
                    digit=dname,
                    grid=grid,
                    mask=mask(f"{key}/mask", n),
                    evaluated=evaluated,
                    by_partner={str(q): mask(f"{key}/partner/{q}", n) for q in partners},
                    by_span=by_span,
                    by_segment=by_segment,
                )
            pinches[pname] = PinchResult(pname, pm["settings"], digits, spans,
                                         float(pm["seconds"]), not_applicable)
        return cls(meta["hand"], meta["hand_info"], meta["settings"], pinches, meta["timing_s"],
                   source=path)

    def check_hand(self, hand: Hand) -> None:
        """Check that these results were computed for ``hand`` (e.g. before showing them on it).

        The hand must have every digit of the results with the same joints, each joint's grid
        within the digit's range (tolerance 1e-9), and the same hand length (relative 1e-9).

        Raises
        ------
        HandpinchError
            They do not match; the message names both hands and what differs.
        """
        hl = self.hand_info.get("hand_length") if isinstance(self.hand_info, dict) else None

        def fail(reason: str) -> None:
            ours = f"'{self.hand}'" + (f" (HL {float(hl):g})" if isinstance(hl, (int, float)) else "")
            place = f"{self.source}: " if self.source is not None else ""
            raise HandpinchError(f"{place}results were computed for hand {ours}, not for "
                                 f"'{hand.name}' (HL {hand.hand_length:g}): {reason}")

        if isinstance(hl, (int, float)) and not isinstance(hl, bool):
            if abs(float(hl) - hand.hand_length) > 1e-9 * max(abs(float(hl)), abs(hand.hand_length)):
                fail(f"hand length {float(hl):g} vs {hand.hand_length:g}")
        info_digits = self.hand_info.get("digits") if isinstance(self.hand_info, dict) else None
        expected: dict[str, tuple[str, ...]] = {}
        if isinstance(info_digits, dict):
            for name, d in info_digits.items():
                if isinstance(d, dict) and isinstance(d.get("joints"), list):
                    expected[name] = tuple(d["joints"])
        for p in self.pinches.values():
            for name, r in p.digits.items():
                expected.setdefault(name, r.grid.joints)
        for name, joints in expected.items():
            if name not in hand.digits:
                fail(f"it has no digit '{name}' (digits: {', '.join(hand.digits) or 'none'})")
            digit = hand.digits[name]
            if tuple(digit.joints) != joints:
                fail(f"digit '{name}' has joints ({', '.join(digit.joints)}), "
                     f"the results ({', '.join(joints)})")
        tol = 1e-9
        for pname, p in self.pinches.items():
            for name, r in p.digits.items():
                digit = hand.digits[name]
                if tuple(digit.joints) != tuple(r.grid.joints):
                    fail(f"digit '{name}' has joints ({', '.join(digit.joints)}), the {pname} "
                         f"results ({', '.join(r.grid.joints)})")
                for joint, v, lo, hi in zip(digit.joints, r.grid.values, digit.lower, digit.upper,
                                            strict=True):
                    first, last = float(v[0]), float(v[-1])
                    if not (lo - tol <= first <= hi + tol and lo - tol <= last <= hi + tol):
                        fail(f"{pname} grid of joint '{joint}' ({name}) spans [{first:g}, {last:g}], "
                             f"outside the hand's range [{float(lo):g}, {float(hi):g}]")


#: The message for a file that is not results written by ``Evaluation.save``.
_NOT_RESULTS = "not a handpinch results file (.npz written by handpinch evaluate --out)"
_MISSING = object()


class _Malformed(Exception):
    """Internal: a results file is malformed; the message says where."""


def _need(value: Any, kind: type | tuple[type, ...], what: str) -> Any:
    """``value`` if it is of ``kind`` (bool never counts as a number), else _Malformed naming ``what``."""
    if value is _MISSING:
        raise _Malformed(f"'{what}' is missing")
    kinds = kind if isinstance(kind, tuple) else (kind,)
    if (isinstance(value, bool) and bool not in kinds) or not isinstance(value, kinds):
        names = " or ".join("null" if k is type(None) else k.__name__ for k in kinds)
        raise _Malformed(f"'{what}' must be {names}, got {type(value).__name__}")
    return value


def _plain(obj: Any) -> Any:
    """Make numpy scalars and arrays JSON-serialisable; NaN becomes None."""
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items()}
    if isinstance(obj, list | tuple):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.ndarray):
        return _plain(obj.tolist())
    if isinstance(obj, np.generic):
        return _plain(obj.item())
    if isinstance(obj, float) and not np.isfinite(obj):
        return None
    return obj

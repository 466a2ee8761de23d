"""Evaluation results as dataclasses, with JSON export and pickle-free ``.npz`` save/load."""

from __future__ import annotations

import json
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import numpy as np

from .errors import HandpinchError
from .grid import JointGrid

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
    """

    hand: str
    hand_info: dict[str, Any]
    settings: dict[str, Any]
    pinches: dict[str, PinchResult]
    timing_s: dict[str, float] = field(default_factory=dict)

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
        """Read an Evaluation written by ``save`` (never unpickles)."""
        path = Path(path)
        try:
            with np.load(path, allow_pickle=False) as npz:
                arrays = {k: npz[k] for k in npz.files}
            meta = json.loads(str(arrays.pop("meta")))
        except (OSError, ValueError, KeyError) as exc:
            raise HandpinchError(f"{path}: not a handpinch results file ({exc})") from None
        if meta.get("format") != _FORMAT:
            raise HandpinchError(f"{path}: unknown results format {meta.get('format')!r}")
        pinches = {}
        for pname, pm in meta["pinches"].items():
            digits = {}
            for dname, dm in pm["digits"].items():
                key = f"{pname}/{dname}"
                values = tuple(arrays[f"{key}/grid/{k}"] for k in range(len(dm["joints"])))
                digits[dname] = DigitResult(
                    digit=dname,
                    grid=JointGrid(tuple(dm["joints"]), values),
                    mask=arrays[f"{key}/mask"],
                    evaluated=int(dm["evaluated"]),
                    by_partner={q: arrays[f"{key}/partner/{q}"] for q in dm["partners"]},
                    by_span=arrays.get(f"{key}/by_span"),
                    by_segment=arrays.get(f"{key}/by_segment"),
                )
            pinches[pname] = PinchResult(pname, pm["settings"], digits, arrays.get(f"{pname}/spans"),
                                         float(pm["seconds"]), pm["not_applicable"])
        return cls(meta["hand"], meta["hand_info"], meta["settings"], pinches, meta["timing_s"])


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

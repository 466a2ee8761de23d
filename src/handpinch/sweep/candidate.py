"""One candidate of a finished sweep: found by its key (or a unique prefix), its hand rebuilt.

``handpinch view --sweep DIR --key KEY`` reads ``DIR/candidates/KEY.json`` alone: a record
holds the model text the worker evaluated and the hand spec it applied, so the hand is built
again exactly as the worker built it, wherever the sweep's model files and spec are now.
Records hold ratios, not masks, so the viewer draws the hand and its reachable clouds and
gives the ratios as notes. ``ranking`` orders the evaluated candidates as the report does.
"""

from __future__ import annotations

import difflib
import json
import math
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from ..errors import OptionError, ResultsError, SpecError
from ..hand import Hand
from ..results import PINCHES
from .engine import record_path
from .spec import Objective, _objectives
from .table import objective_value

#: Near keys named when a key is unknown or ambiguous.
NEAR = 5


@dataclass(frozen=True)
class SweepCandidate:
    """A candidate's record as written by the sweep (``DIR/candidates/KEY.json``)."""

    key: str
    path: Path
    record: dict[str, Any]

    def label(self, varied: tuple[str, ...] | None = None) -> str:
        """``#INDEX KEY (name=value, ...)``, to name the candidate in a page or a message;
        ``varied`` names the args shown (default: the sweep's varied parameters, else all)."""
        index = self.record.get("index")
        args = self.record.get("args") or {}
        names = varied if varied is not None else tuple(args)
        shown = ", ".join(f"{k}={args[k]}" for k in names if k in args)
        return f"{'' if index is None else f'#{index} '}{self.key}" + (f" ({shown})" if shown else "")


def keys(out: Path) -> list[str]:
    """The keys that have a record in the sweep folder ``out``, sorted."""
    folder = Path(out) / "candidates"
    if not folder.is_dir():
        raise OptionError("--sweep", f"{out}: not a sweep folder (it has no candidates/)")
    return sorted(p.stem for p in folder.glob("*.json") if not p.name.startswith("."))


def resolve_key(out: Path, key: str) -> str:
    """The full key of ``key``: itself, or the one key it is a prefix of (as git does).

    Raises
    ------
    OptionError
        No record has that key or prefix, or several do; the message names up to ``NEAR`` of
        the nearest keys.
    """
    known = keys(out)
    if key in known:
        return key
    matches = [k for k in known if k.startswith(key)] if key else known
    if len(matches) == 1:
        return matches[0]
    if matches:
        shown = ", ".join(matches[:NEAR]) + (" ..." if len(matches) > NEAR else "")
        raise OptionError("--key", f"'{key}' is ambiguous in {out}: {len(matches)} candidates start "
                          f"with it: {shown}")
    near = _near(key, known)
    raise OptionError("--key", f"no candidate '{key}' in {out}; nearest: {', '.join(near) or '(none)'}")


def _near(key: str, known: list[str]) -> list[str]:
    """Up to ``NEAR`` keys nearest ``key``: the longest common prefix first, then similarity."""
    def common(k: str) -> int:
        n = 0
        while n < min(len(k), len(key)) and k[n] == key[n]:
            n += 1
        return n

    score = {k: (common(k), difflib.SequenceMatcher(None, key, k).ratio()) for k in known}
    return sorted(known, key=lambda k: (-score[k][0], -score[k][1], k))[:NEAR]


def find_candidate(out: str | Path, key: str) -> SweepCandidate:
    """The record of ``key`` (or of the one key it prefixes) in the sweep folder ``out``."""
    out = Path(out)
    full = resolve_key(out, key)
    path = record_path(out, full)
    try:
        record = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise ResultsError(path, f"not a readable candidate record: {' '.join(str(exc).split())}") from None
    if not isinstance(record, dict) or record.get("key") != full:
        raise ResultsError(path, "not a candidate record of this sweep (its key differs)")
    return SweepCandidate(full, path, record)


def rebuild(candidate: SweepCandidate, folder: Path) -> Hand:
    """The candidate's hand, loaded from its record's model text and hand spec, as on the worker.

    The files are written to ``folder``, which must outlive the hand where its model file is
    read again (the viewer reads the visuals from it).

    Raises
    ------
    ResultsError
        The record holds no model text: written before records held it, or a model that could
        not be expanded (the record's error says why).
    """
    from ..load import load_hand

    r = candidate.record
    if not isinstance(r.get("model_text"), str) or not isinstance(r.get("model_file"), str):
        if r.get("status") == "failed" and r.get("error"):
            raise ResultsError(candidate.path, f"the candidate failed before it was evaluated: {r['error']}")
        raise ResultsError(candidate.path, "the record holds no model text (written by an earlier "
                           "handpinch); run the sweep again to write records that do")
    folder.mkdir(parents=True, exist_ok=True)
    model = folder / Path(r["model_file"]).name
    model.write_text(r["model_text"], encoding="utf-8")
    spec = None
    if isinstance(r.get("spec_text"), str):
        spec = folder / "hand_spec.yaml"
        spec.write_text(r["spec_text"], encoding="utf-8")
    return load_hand(model, spec=spec)


def ratio_notes(candidate: SweepCandidate) -> list[str]:
    """One line per pinch of the record's ratios (``tip: thumb 12.3 %, index 4.56 %``)."""
    lines = []
    for pinch, digits in (candidate.record.get("results") or {}).items():
        if "not_applicable" in digits:
            lines.append(f"{pinch}: not applicable ({digits['not_applicable']})")
            continue
        parts = [f"{d} {100 * t['ratio']:.3g} %" for d, t in digits.items()
                 if isinstance(t, dict) and isinstance(t.get("ratio"), int | float)]
        lines.append(f"{pinch}: {', '.join(parts)}")
    return lines


def sweep_file(out: Path) -> tuple[tuple[Objective, ...], tuple[str, ...]]:
    """The objectives and the varied parameters' names of the sweep file copied into ``out``
    (``DIR/sweep.yaml``; its model paths are not read, as they are relative to the original)."""
    path = Path(out) / "sweep.yaml"
    try:
        data = yaml.safe_load(path.read_text(encoding="utf-8")) or {}
    except (OSError, yaml.YAMLError, UnicodeDecodeError) as exc:
        raise SpecError(path, None, f"cannot read the sweep's copy: {' '.join(str(exc).split())}") from None
    if not isinstance(data, dict):
        raise SpecError(path, None, "not a sweep file")
    evaluate = data.get("evaluate")
    pinches = tuple((evaluate.get("pinches") if isinstance(evaluate, dict) else None) or PINCHES)
    params = data.get("parameters")
    return _objectives(path, data.get("objectives"), pinches), tuple(map(str, params or {}))


def ranking(out: str | Path) -> tuple[tuple[Objective, ...], list[SweepCandidate]]:
    """The sweep's objectives and its evaluated candidates, best first by the first objective
    (ties by index), as in the report's table of best candidates."""
    out = Path(out)
    found = [find_candidate(out, k) for k in keys(out)]
    goals, _ = sweep_file(out)
    ok = [c for c in found if c.record.get("status") == "ok"]
    if not goals:
        return goals, sorted(ok, key=lambda c: (_index(c), c.key))
    return goals, sorted(ok, key=lambda c: (rank_value(c.record, goals[0]), _index(c), c.key))


def rank_value(record: dict[str, Any], objective: Objective) -> float:
    """Sort key of a record by ``objective``: smaller is better; NaN last."""
    v = objective_value(record, objective)
    return math.inf if math.isnan(v) else (-v if objective.goal == "max" else v)


def _index(c: SweepCandidate) -> float:
    index = c.record.get("index")
    return float(index) if isinstance(index, int) else math.inf

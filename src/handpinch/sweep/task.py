"""One candidate = one task: model text -> Hand -> evaluate -> one plain-data record.

A task carries the model's TEXT (a xacro is expanded to URDF before it is sent), never a path,
so a worker on another machine needs only handpinch installed. ``run_task`` never raises for a
bad candidate: a model handpinch refuses, a hand with no thumb or a grid too large for memory
becomes ``status: failed`` with a one-line ``error``, and the sweep goes on.
"""

from __future__ import annotations

import hashlib
import json
import os
import platform
import resource
import sys
import tempfile
import time
import warnings
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from .._version import __version__
from ..errors import HandpinchError

#: Version of a candidate record; part of every key, so a change of layout recomputes.
#: 2: records hold the candidate's index, model text and hand spec text.
RECORD_VERSION = 2


@dataclass(frozen=True)
class Task:
    """Everything a worker needs to evaluate one candidate (picklable plain data).

    Attributes
    ----------
    key : the candidate's key (``candidate_key``).
    name : file name the model text is written to on the worker (its stem names the hand).
    model_text : URDF or MJCF text.
    spec_text : a YAML hand spec applied to the model, or None.
    pinches, options : what ``handpinch.evaluate`` is given.
    """

    key: str
    name: str
    model_text: str
    spec_text: str | None
    pinches: tuple[str, ...]
    options: dict[str, Any] = field(default_factory=dict)


def candidate_key(source_texts: list[str], args: dict[str, str], settings: dict[str, Any],
                  pinches: tuple[str, ...], spec_text: str | None) -> str:
    """The key of a candidate: a hash of its model text, its args, the evaluation settings, the
    hand spec and the handpinch version (20 hex digits)."""
    blob = json.dumps({"model": source_texts, "args": dict(sorted(args.items())), "settings": settings,
                       "pinches": list(pinches), "spec": spec_text, "version": __version__,
                       "record": RECORD_VERSION}, sort_keys=True)
    return hashlib.sha256(blob.encode("utf-8")).hexdigest()[:20]


def one_line(exc: BaseException) -> str:
    """An exception as one line: handpinch's own message, or the type and message of any other."""
    text = " ".join(str(exc).split())
    if isinstance(exc, HandpinchError):
        return text
    return f"{type(exc).__name__}: {text}" if text else type(exc).__name__


def run_task(task: Task) -> dict[str, Any]:
    """Evaluate one candidate on this worker and return its record.

    Returns
    -------
    dict
        ``key``, ``status`` (``ok`` or ``failed``), ``error`` (one line, or None), ``warnings``,
        ``results`` (``Evaluation.to_dict()["results"]``), ``spans_hl``, ``hand``, ``settings``,
        ``timing_s``, ``seconds`` and ``cpu_seconds`` (wall and CPU time of the task), ``worker``
        and ``peak_rss_mb``.
    """
    from ..evaluate import evaluate
    from ..load import load_hand

    t0, cpu0 = time.perf_counter(), time.process_time()
    record: dict[str, Any] = {"key": task.key, "status": "ok", "error": None, "warnings": [],
                              "version": __version__}
    with tempfile.TemporaryDirectory(prefix="handpinch-sweep-") as tmp, \
            warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        try:
            model = Path(tmp) / task.name
            model.write_text(task.model_text, encoding="utf-8")
            spec = None
            if task.spec_text is not None:
                spec = Path(tmp) / "spec.yaml"
                spec.write_text(task.spec_text, encoding="utf-8")
            hand = load_hand(model, spec=spec)
            ev = evaluate(hand, pinches=task.pinches, **task.options)
            data = json.loads(ev.to_json())
            record.update(results=data["results"], spans_hl=data["spans_hl"], hand=data["hand"],
                          settings=data["settings"], timing_s=data["timing_s"])
        except (HandpinchError, MemoryError, Exception) as exc:  # a bad candidate, not a bad sweep
            record.update(status="failed", error=_strip(one_line(exc), tmp))
        record["warnings"] = sorted({_strip(" ".join(str(w.message).split()), tmp) for w in caught})
    record["seconds"] = time.perf_counter() - t0
    # CPU time as well: on a shared machine the wall time also counts other work's turns.
    record["cpu_seconds"] = time.process_time() - cpu0
    record["worker"] = f"{platform.node()}:{os.getpid()}"
    per_mb = 2**20 if sys.platform == "darwin" else 2**10  # ru_maxrss: bytes on macOS, KiB on Linux
    record["peak_rss_mb"] = resource.getrusage(resource.RUSAGE_SELF).ru_maxrss / per_mb
    return record


def _strip(text: str, tmp: str) -> str:
    """Messages name the worker's temporary copy of the model; name the model file alone."""
    return text.replace(tmp + os.sep, "").replace(tmp, "")

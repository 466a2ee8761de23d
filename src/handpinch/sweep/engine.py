"""Run a sweep on Dask: an embedded local cluster, or an existing one at ``scheduler``.

Each candidate has a key (``task.candidate_key``); its record is written to
``DIR/candidates/KEY.json`` the moment it arrives, atomically (a temporary file, then
``os.replace``), so a sweep stopped at any point -- Ctrl-C, a crash, a lost node -- keeps every
finished candidate, and running it again computes only the keys without a record. Records are
written by this process, not by the workers, so workers need no access to ``DIR``.

The embedded cluster is one single-threaded worker process per core (the detectors are
numpy-bound, and one thread per process keeps OpenBLAS from competing with itself); the
scheduler, the workers and their HTTP endpoints listen on free ports of 127.0.0.1 only.
"""

from __future__ import annotations

import json
import logging
import signal
import threading
import time
import xml.etree.ElementTree as ET
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .._optional import require
from ..errors import HandpinchError, OptionError
from ..files import write_atomic
from ..parallel import cores
from ..settings import Settings
from .design import Candidate, candidates
from .spec import SweepSpec, xacro_sources
from .task import Task, candidate_key, one_line, run_task

#: Seconds to wait for an existing scheduler to answer.
CONNECT_TIMEOUT_S = 20

#: The environment of the embedded cluster's workers, set before each is spawned. Two worker
#: processes share the cores, so each numpy library gets one thread (Dask's defaults say so
#: too, but a user's Dask config may replace them). Dask sets MALLOC_TRIM_THRESHOLD_, which
#: turns off glibc's adaptive mmap threshold: every large temporary array of the detectors is
#: then mapped and unmapped afresh (about 0.2 s of system time per Res 1 candidate), so the
#: workers keep glibc's default.
_WORKER_ENVIRON = {
    **{f"distributed.nanny.pre-spawn-environ.{name}": 1
       for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")},
    "distributed.nanny.pre-spawn-environ.MALLOC_TRIM_THRESHOLD_": None,
}


@dataclass(frozen=True)
class Planned:
    """A candidate with its key and the full xacro args it is built with."""

    candidate: Candidate
    key: str
    args: dict[str, str]


@dataclass
class Outcome:
    """What a run did: candidates in the sweep, reused from an earlier run, computed now,
    failed (recorded, with their error), lost (a worker died; retried by the next run)."""

    total: int
    reused: int = 0
    computed: int = 0
    failed: int = 0
    lost: int = 0
    interrupted: bool = False
    seconds: float = 0.0
    first_lost_error: str | None = None


def plan(spec: SweepSpec) -> list[Planned]:
    """Every candidate with its key; reads the model files, expands nothing."""
    settings = Settings().with_options(**spec.options).to_dict()
    spec_text = spec.hand_spec.read_text(encoding="utf-8") if spec.hand_spec else None
    texts: dict[Path, list[str]] = {}
    out = []
    for c in candidates(spec):
        if c.model not in texts:
            files = xacro_sources(c.model) if c.model.suffix.lower() == ".xacro" else [c.model]
            texts[c.model] = [f.read_text(encoding="utf-8") for f in files]
        args = {**spec.args, **{k: _arg(v) for k, v in c.params.items()}}
        out.append(Planned(c, candidate_key(texts[c.model], args, settings, spec.pinches, spec_text), args))
    return out


def record_path(out: Path, key: str) -> Path:
    """Where a candidate's record is kept."""
    return out / "candidates" / f"{key}.json"


def read_record(out: Path, key: str) -> dict[str, Any] | None:
    """A candidate's record, or None when it has none (or an unreadable one, to be recomputed)."""
    try:
        data = json.loads(record_path(out, key).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) and data.get("key") == key else None


def run_sweep(
    spec: SweepSpec,
    out: str | Path,
    *,
    scheduler: str | None = None,
    workers: int | None = None,
    on_start: Callable[[int, int], None] | None = None,
    on_record: Callable[[dict[str, Any]], None] | None = None,
) -> Outcome:
    """Compute every candidate of ``spec`` that has no record in ``out`` yet.

    Parameters
    ----------
    spec : a checked sweep file (``read_sweep``).
    out : the output folder; ``candidates/``, ``models/`` and ``sweep.yaml`` are written here.
    scheduler : address of an existing Dask scheduler (``tcp://HOST:8786``); None starts an
        embedded local cluster of ``workers`` processes (default: one per core).
    on_start : called with (candidates in the sweep, candidates to compute).
    on_record : called with each new record as it arrives.

    Returns
    -------
    Outcome
        Counts; ``interrupted`` when Ctrl-C stopped it (finished candidates are kept).
    """
    t0 = time.perf_counter()
    out = Path(out)
    planned = plan(spec)
    outcome = Outcome(total=len(planned))
    todo: dict[str, Planned] = {}
    for p in planned:
        if p.key not in todo and read_record(out, p.key) is None:
            todo[p.key] = p
    outcome.reused = len({p.key for p in planned}) - len(todo)
    # Connect (or start the embedded cluster) before writing anything: a scheduler that cannot
    # be reached leaves no half-made output folder.
    client, cluster = _connect(require("distributed", "sweep"), scheduler, workers) if todo else (None, None)
    futures: list = []
    try:
        (out / "candidates").mkdir(parents=True, exist_ok=True)
        write_atomic(out / "sweep.yaml", spec.text)
        if on_start is not None:
            on_start(len(planned), len(todo))
        if client is not None:
            _compute(client, spec, out, todo, outcome, futures, on_record)
    except KeyboardInterrupt:
        outcome.interrupted = True
    finally:
        if client is not None:
            _close(client, cluster, futures)
    outcome.seconds = time.perf_counter() - t0
    return outcome


def _compute(client, spec: SweepSpec, out: Path, todo: dict[str, Planned], outcome: Outcome,
             futures: list, on_record) -> None:
    """Submit every candidate to do, keep each record as it arrives."""
    from distributed import as_completed

    done = as_completed(loop=client.loop)
    tasks: dict[str, Task] = {}
    for p in todo.values():
        task = _task(spec, out, p)
        if isinstance(task, dict):  # the model could not even be expanded
            _keep(out, p, task, outcome, on_record)
            continue
        tasks[p.key] = task
        future = client.submit(run_task, task, key=f"handpinch-candidate-{p.key}", pure=False)
        futures.append(future)
        done.add(future)
    for future in done:
        key = future.key.removeprefix("handpinch-candidate-")
        if future.status != "finished":
            outcome.lost += 1
            outcome.first_lost_error = outcome.first_lost_error or _future_error(future)
            continue
        _keep(out, todo[key], future.result(), outcome, on_record, tasks[key])
        future.release()


def _connect(distributed, scheduler: str | None, workers: int | None):
    silence = logging.ERROR
    if scheduler is not None:
        _check_address(scheduler)
        try:
            client = distributed.Client(scheduler, timeout=CONNECT_TIMEOUT_S, set_as_default=False)
        except (OSError, TimeoutError, ValueError) as exc:
            raise OptionError("--scheduler", f"cannot reach a Dask scheduler at {scheduler}: "
                              f"{' '.join(str(exc).split())}") from None
        return client, None
    n = workers or cores()
    # Ctrl-C in a terminal reaches the whole process group. The workers are started ignoring it
    # (an ignored signal stays ignored in a spawned child), so this process alone handles it
    # and shuts them down, instead of every worker printing its own traceback.
    previous = signal.signal(signal.SIGINT, signal.SIG_IGN) if _main_thread() else None
    dask = require("dask", "sweep")
    try:
        with dask.config.set(_WORKER_ENVIRON):
            cluster = distributed.LocalCluster(n_workers=n, threads_per_worker=1, processes=True,
                                               host="127.0.0.1", scheduler_port=0,
                                               dashboard_address="127.0.0.1:0", silence_logs=silence)
    finally:
        if previous is not None:
            signal.signal(signal.SIGINT, previous)
    return distributed.Client(cluster, set_as_default=False), cluster


def _check_address(address: str) -> None:
    """A scheduler address Dask can connect to (``tcp://HOST:PORT`` or ``HOST:PORT``), or one line."""
    from distributed.comm import parse_address
    from distributed.comm.registry import backends

    try:
        scheme, location = parse_address(address)
    except ValueError as exc:
        raise OptionError("--scheduler", f"{address!r} is not an address: {exc}") from None
    if scheme not in backends or not location:
        raise OptionError("--scheduler", f"{address!r}: expected tcp://HOST:PORT "
                          f"(schemes: {', '.join(sorted(backends))})")


def _main_thread() -> bool:
    return threading.current_thread() is threading.main_thread()


def _close(client, cluster, futures) -> None:
    for step in (lambda: client.cancel(futures), client.close, *(() if cluster is None else (cluster.close,))):
        try:
            step()
        except (KeyboardInterrupt, Exception):  # a second Ctrl-C or a dying worker: still shut down
            pass


def _future_error(future) -> str:
    try:
        exc = future.exception(timeout=1)
    except Exception as e:  # the scheduler lost track of it
        exc = e
    return one_line(exc) if exc is not None else f"candidate {future.key} was lost"


def _task(spec: SweepSpec, out: Path, p: Planned) -> Task | dict[str, Any]:
    """The task of a candidate (its model expanded to text), or a failed record if it cannot be."""
    model = p.candidate.model
    try:
        text, suffix = _model_text(model, p.args)
    except HandpinchError as exc:
        return {"key": p.key, "status": "failed", "error": one_line(exc), "warnings": []}
    stored = out / "models" / f"{p.key}{suffix}"
    if not stored.is_file():  # `handpinch view DIR/models/KEY.urdf` opens the candidate's hand
        write_atomic(stored, text)
    spec_text = spec.hand_spec.read_text(encoding="utf-8") if spec.hand_spec else None
    return Task(p.key, f"{model.stem}{suffix}", text, spec_text, spec.pinches, dict(spec.options))


def _model_text(model: Path, args: dict[str, str]) -> tuple[str, str]:
    """URDF or MJCF text of a candidate: a xacro expanded with its args, an MJCF with its
    includes inlined, a URDF as it is."""
    suffix = model.suffix.lower()
    if suffix == ".xacro":
        from ..build import render_xacro

        return render_xacro(model, args), ".urdf"
    if suffix == ".xml" and b"<include" in model.read_bytes():
        from ..loaders import open_model

        return ET.tostring(open_model(model).root, encoding="unicode"), ".xml"
    return model.read_text(encoding="utf-8"), suffix


def _keep(out: Path, p: Planned, record: dict[str, Any], outcome: Outcome, on_record,
          task: Task | None = None) -> None:
    record = {**record, "index": p.candidate.index, "model": p.candidate.model.name, "args": p.args}
    if task is not None:  # what `handpinch view --sweep DIR --key KEY` rebuilds the hand from
        record.update(model_file=task.name, model_text=task.model_text, spec_text=task.spec_text)
    write_atomic(record_path(out, p.key), json.dumps(record, indent=1, allow_nan=False))
    outcome.computed += 1
    outcome.failed += record["status"] != "ok"
    if on_record is not None:
        on_record(record)


def _arg(value: Any) -> str:
    """A parameter value as a xacro arg: floats in their shortest exact form."""
    return repr(value) if isinstance(value, float) else str(value)

"""Independent blocks of work on the local cores.

``map_blocks`` runs one function over many items in worker processes forked from this one, so
the workers share, without copying, everything the parent built before (the hand, a detector's
index over its partners, a grid's composition plan); only the items and the results cross
between processes. A worker runs one numpy thread, since the workers already fill the cores.

One process per core rather than threads: the detectors spend much of their time in numpy
calls on small tiles, where the interpreter lock, not the arithmetic, would bound threads.
Forking rather than spawning: a spawned worker would have to rebuild or receive the partners'
index (gigabytes on fine grids) and could not run a closure. Where forking is not available
(Windows), or inside a daemonic process, which may not have children, the items run here, one after the other, with the same result.

Ctrl-C stops the workers at once: they ignore SIGINT, and the parent terminates them when its
own KeyboardInterrupt unwinds ``map_blocks``.
"""

from __future__ import annotations

import math
import multiprocessing
import os
import signal
import sys
from collections.abc import Callable, Iterable, Iterator
from functools import partial
from typing import Any, TypeVar

from .errors import OptionError

T = TypeVar("T")
R = TypeVar("R")

# Functions registered for the pools that are open, by token: a forked worker finds its
# function here, so the function itself is never pickled.
_TASKS: dict[int, Callable[[Any], Any]] = {}
_NEXT = [0]


def cores() -> int:
    """Cores this process may run on."""
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def resolve_jobs(jobs: int | None) -> int:
    """Worker processes for ``jobs``: None or 0 means every core; a negative count is refused.

    Raises
    ------
    OptionError
        When ``jobs`` is not a whole number >= 0.
    """
    if jobs is None or jobs == 0:
        return cores()
    if isinstance(jobs, bool) or not isinstance(jobs, int) or jobs < 0:
        raise OptionError("jobs", f"must be a whole number of processes >= 1 (0 for every core), got {jobs!r}")
    return jobs


def can_fork() -> bool:
    """True when worker processes can be forked from this one."""
    if sys.platform == "win32" or "fork" not in multiprocessing.get_all_start_methods():
        return False
    return not multiprocessing.current_process().daemon


def shared_array(shape: tuple[int, ...], dtype: Any = float) -> Any:
    """A zeroed numpy array in memory shared with the workers ``map_blocks`` forks after it is made.

    What a worker writes into it, this process sees, so a worker can fill its part of a large
    array in place rather than send it back. Where the items run here (one job, or no fork),
    it is an ordinary array in effect. The memory is freed with the array's last reference.
    """
    import mmap

    import numpy as np

    count = math.prod(shape)
    buffer = mmap.mmap(-1, max(1, count * np.dtype(dtype).itemsize))  # anonymous and shared
    return np.frombuffer(buffer, dtype=dtype, count=count).reshape(shape)


def _init() -> None:
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    _one_numpy_thread()


def _one_numpy_thread() -> None:
    """One BLAS / OpenMP thread in this worker: the workers already fill the cores."""
    from threadpoolctl import threadpool_limits

    threadpool_limits(1)


def _call(token: int, item: Any) -> Any:
    return _TASKS[token](item)


def map_blocks(task: Callable[[T], R], items: Iterable[T], *, jobs: int = 1) -> Iterator[R]:
    """``task(item)`` for every item, in ``jobs`` worker processes; results in completion order.

    Parameters
    ----------
    task : any callable, closures included (it is inherited by the forked workers, not sent).
        Its result must be picklable (numpy arrays are).
    items : the work items; they are sent to the workers, so keep them small.
    jobs : worker processes (``resolve_jobs``); 1 runs every item here, in order.

    Yields
    ------
    Each item's result as it completes. Callers that need the order put it in the result.
    """
    items = list(items)
    if jobs <= 1 or len(items) <= 1 or not can_fork():
        for item in items:
            yield task(item)
        return
    token = _NEXT[0]
    _NEXT[0] += 1
    _TASKS[token] = task
    pool = multiprocessing.get_context("fork").Pool(min(jobs, len(items)), initializer=_init)
    try:
        yield from pool.imap_unordered(partial(_call, token), items)
        pool.close()
    except BaseException:
        pool.terminate()
        raise
    finally:
        pool.join()
        del _TASKS[token]

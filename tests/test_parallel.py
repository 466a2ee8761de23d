"""Blocks of work on several processes: the same answers as one process, errors surfaced."""

from __future__ import annotations

import numpy as np
import pytest

from handpinch.errors import OptionError
from handpinch.parallel import can_fork, cores, map_blocks, resolve_jobs


def test_results_equal_those_of_one_process_and_closures_are_not_pickled():
    table = np.arange(1000.0)  # inherited by the workers, never sent

    def task(i):
        return i, table[i * 10:(i + 1) * 10].sum()

    serial = dict(map_blocks(task, range(50), jobs=1))
    parallel = dict(map_blocks(task, range(50), jobs=2))
    assert serial == parallel
    assert len(serial) == 50


@pytest.mark.skipif(not can_fork(), reason="processes cannot be forked here")
def test_work_runs_in_other_processes():
    import os

    pids = {pid for pid in map_blocks(lambda _: os.getpid(), range(8), jobs=2)}
    assert os.getpid() not in pids


def test_an_error_in_a_worker_reaches_the_caller():
    def task(i):
        if i == 3:
            raise ValueError("block 3 failed")
        return i

    with pytest.raises(ValueError, match="block 3 failed"):
        list(map_blocks(task, range(6), jobs=2))


def test_jobs_are_checked():
    assert resolve_jobs(None) == resolve_jobs(0) == cores() >= 1
    assert resolve_jobs(3) == 3
    for bad in (-1, 1.5, True, "2"):
        with pytest.raises(OptionError, match="jobs"):
            resolve_jobs(bad)  # type: ignore[arg-type]


def test_workers_write_into_a_shared_array_in_place():
    from handpinch.parallel import shared_array

    out = shared_array((4, 5))
    assert out.shape == (4, 5) and not out.any()

    def task(i):
        out[i] = i + 1  # written in the worker, seen here
        return i

    assert sorted(map_blocks(task, range(4), jobs=2)) == [0, 1, 2, 3]
    np.testing.assert_array_equal(out, np.arange(1, 5)[:, None] * np.ones(5))


def test_partners_are_indexed_in_workers_only_where_large_enough_and_memory_allows():
    from handpinch import paper_measure as pm

    n = pm.PARALLEL_INDEX_MIN
    sizes = {"a": n, "b": n, "c": 10}
    need = 2 * pm.PART_BYTES_PER_CONFIG * n + pm.JOINED_BYTES_PER_CONFIG * (2 * n + 10)
    assert pm.build_jobs(2, sizes, int(need / pm.INDEX_SHARE) + 1) == 2
    assert pm.build_jobs(2, sizes, int(need / pm.INDEX_SHARE) - 100) == 1
    assert pm.build_jobs(1, sizes, 10**15) == 1
    assert pm.build_jobs(4, {"a": 4 * n}, 10**15) == 1  # one partner: nothing to share out
    assert pm.build_jobs(2, {"a": 10, "b": 10}, 10**15) == 1  # too small to gain

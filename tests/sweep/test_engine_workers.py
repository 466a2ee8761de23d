"""The embedded cluster's workers: one numpy thread each, glibc's own malloc thresholds."""

from __future__ import annotations

import os

import distributed

from handpinch.sweep.engine import _close, _connect


def _environ() -> dict[str, str | None]:
    names = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "MALLOC_TRIM_THRESHOLD_")
    return {name: os.environ.get(name) for name in names}


def test_workers_run_one_blas_thread_and_keep_the_malloc_default(monkeypatch):
    # A user's Dask config that drops Dask's thread defaults does not reach the workers.
    monkeypatch.delenv("OMP_NUM_THREADS", raising=False)
    monkeypatch.delenv("OPENBLAS_NUM_THREADS", raising=False)
    monkeypatch.delenv("MKL_NUM_THREADS", raising=False)
    monkeypatch.delenv("MALLOC_TRIM_THRESHOLD_", raising=False)
    import dask

    with dask.config.set({"distributed.nanny.pre-spawn-environ": {}}):
        client, cluster = _connect(distributed, None, 1)
    try:
        (seen,) = client.run(_environ).values()
    finally:
        _close(client, cluster, [])
    assert seen == {"OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1", "MKL_NUM_THREADS": "1",
                    "MALLOC_TRIM_THRESHOLD_": None}

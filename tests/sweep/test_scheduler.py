"""--scheduler: a sweep on `dask scheduler` + two `dask worker` processes on 127.0.0.1 gives the
table of the embedded cluster."""

from __future__ import annotations

import shutil
import socket
import subprocess
import sys
import time
from pathlib import Path

import pytest

from handpinch.cli import main

from .conftest import env, table

START_TIMEOUT_S = 60


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


def _dask() -> list[str]:
    exe = Path(sys.executable).with_name("dask")
    if exe.is_file():
        return [str(exe)]
    found = shutil.which("dask")
    if found is None:
        pytest.skip("the dask command is not installed")
    return [found]


def _wait_for_workers(address: str, n: int) -> bool:
    from distributed import Client

    deadline = time.monotonic() + START_TIMEOUT_S
    while time.monotonic() < deadline:
        try:
            with Client(address, timeout=5, set_as_default=False) as client:
                client.wait_for_workers(n, timeout=max(1.0, deadline - time.monotonic()))
                return True
        except (OSError, TimeoutError):
            time.sleep(0.5)
    return False


def test_an_existing_cluster_gives_the_same_table(six_file, six_reference, tmp_path):
    dask = _dask()
    port = _free_port()
    address = f"tcp://127.0.0.1:{port}"
    procs = []
    try:
        procs.append(subprocess.Popen([*dask, "scheduler", "--host", "127.0.0.1", "--port", str(port),
                                       "--no-dashboard"], env=env(), cwd=tmp_path,
                                      stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        for _ in range(2):
            procs.append(subprocess.Popen([*dask, "worker", address, "--nthreads", "1", "--nworkers", "1",
                                           "--host", "127.0.0.1", "--no-dashboard", "--no-nanny"],
                                          env=env(), cwd=tmp_path,
                                          stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL))
        if not _wait_for_workers(address, 2):
            pytest.skip(f"dask scheduler and two workers did not start within {START_TIMEOUT_S} s")
        out = tmp_path / "cluster"
        assert main(["sweep", str(six_file), "--out", str(out), "--scheduler", address, "--quiet"]) == 0
        df = table(out)
        assert df.equals(table(six_reference))
        import pandas as pd

        workers = set(pd.read_parquet(out / "results.parquet")["worker"])
        assert len(workers) >= 1  # who computed what is recorded (both, when the load allows)
    finally:
        for p in reversed(procs):
            p.terminate()
        for p in procs:
            try:
                p.wait(timeout=10)
            except subprocess.TimeoutExpired:
                p.kill()
                p.wait()

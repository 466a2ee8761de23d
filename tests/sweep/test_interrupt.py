"""Ctrl-C stops a sweep cleanly; running it again finishes it with the uninterrupted table."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import time

from .conftest import env, table


def test_sigint_keeps_finished_candidates_and_a_rerun_completes_the_table(six_file, six_reference, tmp_path):
    out = tmp_path / "interrupted"
    cmd = [sys.executable, "-m", "handpinch.cli", "sweep", str(six_file), "--out", str(out),
           "--workers", "1", "--quiet"]
    # Its own process group, signalled as a whole: what Ctrl-C in a terminal does.
    proc = subprocess.Popen(cmd, env=env(), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            start_new_session=True)
    try:
        deadline = time.monotonic() + 120
        while not list((out / "candidates").glob("*.json")) and time.monotonic() < deadline:
            if proc.poll() is not None:
                break
            time.sleep(0.05)
        os.killpg(proc.pid, signal.SIGINT)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
    kept = {p.name: p.stat().st_mtime_ns for p in (out / "candidates").glob("*.json")}
    assert kept, stderr
    assert "Traceback" not in stderr, stderr  # neither this process nor a worker prints one
    if len(kept) < 6:  # stopped in the middle, as intended
        assert proc.returncode == 130, stderr
        assert "to resume, run: handpinch sweep" in stderr and "Traceback" not in stderr
    assert not list((out / "candidates").glob(".*"))  # no half-written record
    rerun = subprocess.run(cmd, env=env(), capture_output=True, text=True, timeout=180)
    assert rerun.returncode == 0, rerun.stderr
    assert f"{len(kept)} reused, {6 - len(kept)} computed" in rerun.stdout
    for name, stamp in kept.items():  # nothing finished was computed again
        assert (out / "candidates" / name).stat().st_mtime_ns == stamp
    assert table(out).equals(table(six_reference))

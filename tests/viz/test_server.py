"""The loopback server: 127.0.0.1 only, and it never outlives its process."""

from __future__ import annotations

import os
import signal
import subprocess
import sys
import textwrap
import time
import urllib.request

import pytest

from handpinch.errors import HandpinchError
from handpinch.viz import HandViewer, LocalServer


def _listening(pid: int) -> list[tuple[str, int]]:
    """(local address, port) of the TCP sockets process ``pid`` listens on."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            link = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if link.startswith("socket:["):
            inodes.add(link[8:-1])
    out = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table, encoding="ascii") as fh:
            for line in fh.readlines()[1:]:
                cols = line.split()
                if cols[3] == "0A" and cols[9] in inodes:  # 0A: LISTEN
                    addr, port = cols[1].split(":")
                    out.append((addr, int(port, 16)))
    return out


def _port_listening(port: int) -> bool:
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table, encoding="ascii") as fh:
            for line in fh.readlines()[1:]:
                cols = line.split()
                if cols[3] == "0A" and int(cols[1].split(":")[1], 16) == port:
                    return True
    return False


def _gone(pid: int, timeout: float = 5.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            with open(f"/proc/{pid}/stat", encoding="ascii") as fh:
                if fh.read().split(")")[1].split()[0] == "Z":
                    return True
        except FileNotFoundError:
            return True
        time.sleep(0.05)
    return False


def test_live_server_listens_on_loopback_only_and_stops_on_close(hand, capfd):
    viewer = HandViewer(hand, max_points=500)
    viewer.add_reachable()
    url = viewer.serve(0)
    assert "You can open the visualizer" not in capfd.readouterr().out  # the caller prints the URL
    pid = viewer.server.pid
    try:
        sockets = _listening(pid)
        assert len(sockets) == 2  # HTTP/WebSocket and ZMQ
        assert all(addr == "0100007F" for addr, _ in sockets), sockets  # 127.0.0.1, nothing else
        assert url.startswith("http://127.0.0.1:")
        assert urllib.request.urlopen(url, timeout=10).status == 200
        viewer.add_layer(viewer.layers[0])  # later commands still reach the server
    finally:
        viewer.close()
    assert _gone(pid)
    assert not any(_port_listening(port) for _, port in sockets)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_server_does_not_outlive_its_process(sig, tmp_path):
    script = textwrap.dedent("""
        import time
        from handpinch.viz import LocalServer
        server = LocalServer()
        print(server.pid, server.web_url, flush=True)
        time.sleep(60)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        pid_text, url = proc.stdout.readline().split()
        child = int(pid_text)
        port = int(url.rsplit(":", 1)[1].split("/")[0])
        assert _port_listening(port)
        proc.send_signal(sig)
        proc.wait(timeout=10)
        # SIGTERM runs the handler; SIGKILL runs nothing, and the child notices it was orphaned.
        assert _gone(child, timeout=5.0)
        assert not _port_listening(port)
    finally:
        proc.kill()
        proc.wait()


def test_bad_port_is_bad_input():
    with pytest.raises(HandpinchError, match="port"):
        LocalServer(70000)

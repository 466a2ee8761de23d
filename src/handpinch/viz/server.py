"""A meshcat server that listens on the loopback interface only, and its lifetime.

meshcat 0.3.2's ``meshcat-server`` serves HTTP and WebSocket on all interfaces (it calls
``Application.listen(port)`` without an address), so anyone on the network could watch or
drive the scene. This module runs the same bridge with every socket bound to 127.0.0.1, in a
child process (``python -m handpinch.viz.server``), and makes sure the child goes away:
:class:`LocalServer` stops it on ``close()``, at interpreter exit and on SIGTERM/SIGHUP, and the
child itself exits when its parent disappears (even after SIGKILL, which runs no handler).
"""

from __future__ import annotations

import argparse
import atexit
import contextlib
import io
import os
import signal
import subprocess
import sys
import threading
import weakref
from typing import IO, cast

LOOPBACK = "127.0.0.1"
# Seconds between the child's checks that its parent is still alive.
_WATCH_PERIOD_S = 0.5
_START_TIMEOUT_S = 20.0

_live: weakref.WeakSet[LocalServer] = weakref.WeakSet()
_handlers_installed = False


class LocalServer:
    """A loopback-only meshcat server in a child process.

    Parameters
    ----------
    port : HTTP/WebSocket port; 0 picks a free one.

    Attributes
    ----------
    web_url : the page to open (``http://127.0.0.1:PORT/static/``).
    zmq_url : where ``meshcat.Visualizer(zmq_url=...)`` sends commands.
    pid : the child's process id.
    """

    def __init__(self, port: int = 0) -> None:
        if not 0 <= int(port) < 65536:
            from ..errors import OptionError

            raise OptionError("port", f"must be in 0..65535, got {port}")
        cmd = [sys.executable, "-u", "-m", "handpinch.viz.server", "--port", str(int(port)),
               "--parent", str(os.getpid())]
        # A new session, so that interrupting a notebook cell (SIGINT to the kernel's process
        # group) does not take the viewer down; the watchdog and the handlers below cover exit.
        self._proc = subprocess.Popen(cmd, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                      stdin=subprocess.DEVNULL, start_new_session=True)
        # Both are pipes (PIPE above), never None.
        self._out, self._err = cast(IO[bytes], self._proc.stdout), cast(IO[bytes], self._proc.stderr)
        self.pid = self._proc.pid
        _live.add(self)
        _install_handlers()
        try:
            self.zmq_url, self.web_url = self._read_urls()
        except BaseException:
            self.close()
            raise
        # Drain the child's stderr so that its log lines can never fill the pipe and block it.
        threading.Thread(target=self._err.read, daemon=True).start()

    def _read_urls(self) -> tuple[str, str]:
        urls: dict[str, str] = {}
        timer = threading.Timer(_START_TIMEOUT_S, self._proc.kill)
        timer.start()
        try:
            for raw in self._out:
                line = raw.decode("utf-8", "replace").strip()
                key, _, value = line.partition("=")
                if key in ("zmq_url", "web_url"):
                    urls[key] = value
                if len(urls) == 2:
                    return urls["zmq_url"], urls["web_url"]
        finally:
            timer.cancel()
        err = self._err.read().decode("utf-8", "replace").strip().splitlines()
        from ..errors import HandpinchError

        raise HandpinchError(f"the viewer server did not start: {err[-1] if err else 'no output'}")

    def connect(self):
        """A meshcat window (``meshcat.visualizer.ViewerWindow``) that sends commands here.

        meshcat prints its own "You can open the visualizer by visiting the following URL:"
        and the URL to stdout when a window connects; that output is captured and dropped, so
        the URL is printed once, by whoever serves the scene.
        """
        import meshcat.visualizer

        with contextlib.redirect_stdout(io.StringIO()):
            return meshcat.visualizer.ViewerWindow(self.zmq_url, start_server=False, server_args=[])

    @property
    def running(self) -> bool:
        """Whether the child process is still alive."""
        return self._proc.poll() is None

    def close(self) -> None:
        """Stop the child process and wait for it (idempotent)."""
        if self._proc.poll() is None:
            self._proc.terminate()
            try:
                self._proc.wait(timeout=5)
            except subprocess.TimeoutExpired:
                self._proc.kill()
                self._proc.wait()
        for stream in (self._proc.stdout,):
            if stream is not None:
                stream.close()
        _live.discard(self)

    def __enter__(self) -> LocalServer:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return f"LocalServer(pid={self.pid}, web_url={getattr(self, 'web_url', None)!r})"


def close_all() -> None:
    """Stop every server this process started."""
    for server in list(_live):
        server.close()


def _install_handlers() -> None:
    """Stop servers at exit and on SIGTERM/SIGHUP, then let the signal do what it did before."""
    global _handlers_installed
    if _handlers_installed:
        return
    _handlers_installed = True
    atexit.register(close_all)
    if threading.current_thread() is not threading.main_thread():
        return
    for signum in (signal.SIGTERM, signal.SIGHUP):
        previous = signal.getsignal(signum)

        def handler(sig, frame, previous=previous):
            close_all()
            if callable(previous):
                previous(sig, frame)
            elif previous == signal.SIG_IGN:
                return
            else:  # SIG_DFL: die of the same signal, as the process would have
                signal.signal(sig, signal.SIG_DFL)
                os.kill(os.getpid(), sig)

        signal.signal(signum, handler)


# --------------------------------------------------------------------------- the child process


def _serve(port: int, parent: int | None) -> None:
    # The child runs only once the parent has imported meshcat (handpinch._optional.require).
    import tornado.ioloop
    import tornado.web
    import zmq
    from meshcat.servers import zmqserver

    class LoopbackApplication(tornado.web.Application):
        servers: list = []

        def listen(self, port, address=LOOPBACK, **kwargs):  # the bridge passes no address
            server = super().listen(port, address=address, **kwargs)
            self.servers.append(server)
            return server

    class LoopbackBridge(zmqserver.ZMQWebSocketBridge):
        def make_app(self):
            return LoopbackApplication([
                (r"/static/(.*)", zmqserver.StaticFileHandlerNoCache,
                 {"path": zmqserver.VIEWER_ROOT, "default_filename": zmqserver.VIEWER_HTML}),
                (r"/", zmqserver.WebSocketHandler, {"bridge": self}),
            ])

        def send_scene(self, websocket):
            # meshcat replays an animation where the tree walk meets it, at the root, before
            # the objects it moves exist; a tab opened later would get a dead animation.
            from handpinch.viz.recorder import scene_commands

            for packed in scene_commands(self.tree):
                websocket.write_message(packed, binary=True)

        def setup_zmq(self, url):
            socket, stream, _ = super().setup_zmq(url)
            # Bound to an OS-chosen port ("*"); report the one it got.
            return socket, stream, socket.getsockopt_string(zmq.LAST_ENDPOINT)

    bridge = LoopbackBridge(zmq_url=f"tcp://{LOOPBACK}:*", host=LOOPBACK, port=port)
    if port == 0:
        sockets = LoopbackApplication.servers[-1]._sockets.values()
        bridge.fileserver_port = next(iter(sockets)).getsockname()[1]
        bridge.web_url = f"http://{LOOPBACK}:{bridge.fileserver_port}/static/"
    print(f"zmq_url={bridge.zmq_url}", flush=True)
    print(f"web_url={bridge.web_url}", flush=True)
    loop = tornado.ioloop.IOLoop.current()
    signal.signal(signal.SIGTERM, lambda *_: loop.add_callback_from_signal(loop.stop))
    if parent:
        def watch() -> None:
            if os.getppid() != parent:  # reparented: the parent is gone
                loop.stop()

        tornado.ioloop.PeriodicCallback(watch, _WATCH_PERIOD_S * 1000).start()
    try:
        loop.start()
    except KeyboardInterrupt:
        pass


def main(argv: list[str] | None = None) -> None:
    """Run the loopback server (the child side of :class:`LocalServer`)."""
    p = argparse.ArgumentParser(prog="python -m handpinch.viz.server")
    p.add_argument("--port", type=int, default=0)
    p.add_argument("--parent", type=int, default=None, help="exit when this process is gone")
    args = p.parse_args(argv)
    _serve(args.port, args.parent)


if __name__ == "__main__":
    main()

"""Output shared by every scene: a static page, a notebook cell, a live server on loopback.

A scene class provides ``recorder`` (a :class:`handpinch.viz.recorder.SceneRecorder`) and
``static_html()``; :class:`PageOutput` adds writing it, embedding it and serving it.
"""

from __future__ import annotations

import html
import warnings
from pathlib import Path
from typing import TYPE_CHECKING, Any

from .._optional import require
from ..errors import OptionError
from .recorder import SceneRecorder
from .server import LocalServer

if TYPE_CHECKING:
    import umsgpack
else:
    umsgpack = require("umsgpack", "viz")


class PageOutput:
    """Writing, embedding and serving a recorded scene (mixed into the viewers)."""

    recorder: SceneRecorder
    server: LocalServer | None = None

    def static_html(self) -> str:  # pragma: no cover - provided by the scene class
        raise NotImplementedError

    def save_html(self, path: str | Path) -> Path:
        """Write :meth:`static_html` to ``path`` (folders are created)."""
        path = Path(path)
        try:
            path.parent.mkdir(parents=True, exist_ok=True)
            path.write_text(self.static_html(), encoding="utf-8")
        except OSError as exc:
            raise OptionError("path", f"{path}: cannot write the page: {exc.strerror or exc}") from None
        return path

    def notebook_html(self, height: int = 480):
        """An ``IPython.display.HTML`` cell embedding the static page (works offline, no server)."""
        from IPython.display import HTML

        doc = html.escape(self.static_html(), quote=True)
        with warnings.catch_warnings():
            # IPython suggests IFrame, which needs a URL; srcdoc keeps the notebook self-contained.
            warnings.simplefilter("ignore", UserWarning)
            return HTML(f'<iframe srcdoc="{doc}" style="width:100%;height:{int(height)}px;border:none"></iframe>')

    def serve(self, port: int = 0) -> str:
        """Serve the scene live on 127.0.0.1 and return the URL; later changes are shown live.

        The server process stops with :meth:`close`, at exit, or on SIGTERM/SIGHUP.
        """
        if self.server is None:
            self.server = LocalServer(port)
            window = self.server.connect()  # quiet: the caller prints the URL, once
            for packed in self.recorder.commands():  # replay what was built so far
                data = umsgpack.unpackb(packed)
                window.zmq_socket.send_multipart([data["type"].encode(), data.get("path", "").encode(), packed])
                window.zmq_socket.recv()
            self.recorder.forward = window
        return self.server.web_url

    def close(self) -> None:
        """Stop the live server, if any (the recorded scene stays)."""
        if self.server is not None:
            # The forwarded window is the one serve() connected: a meshcat ViewerWindow.
            window: Any = self.recorder.forward
            self.recorder.forward = None
            if window is not None:
                window.zmq_socket.close(linger=0)
            self.server.close()
            self.server = None

    def __enter__(self):
        return self

    def __exit__(self, *exc) -> None:
        self.close()


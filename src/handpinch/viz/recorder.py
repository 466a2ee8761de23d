"""A meshcat window that records the scene in-process, and the static HTML page built from it.

meshcat's own ``Visualizer`` talks to a window object through ``send(command)``. The recorder
below is such a window: it keeps the scene tree exactly as meshcat's server does (one object,
its properties and its transform per path; a later ``set_object`` replaces the earlier one), so
a scene can be built without any server or socket and written as one self-contained HTML file.
Optionally it forwards every command to a live window too, so the same scene can be watched in
a browser while it is being built.
"""

from __future__ import annotations

import base64
import html
import os
from collections.abc import Iterator
from pathlib import Path
from typing import TYPE_CHECKING, Any, Protocol

from .._optional import require

if TYPE_CHECKING:
    import meshcat
    import umsgpack
    from meshcat.servers.tree import SceneTree, find_node, walk
else:  # the [viz] extra: one line naming it when a package is missing
    meshcat = require("meshcat", "viz")
    umsgpack = require("umsgpack", "viz")
    _tree = require("meshcat.servers.tree", "viz")
    SceneTree, find_node, walk = _tree.SceneTree, _tree.find_node, _tree.walk

_VIEWER_JS = Path(os.path.dirname(str(meshcat.__file__))) / "viewer" / "dist" / "main.min.js"


class LiveWindow(Protocol):
    """What the recorder needs of a live meshcat window (``meshcat.visualizer.ViewerWindow``)."""

    def send(self, command: Any) -> None:
        """Deliver one meshcat command (``SetObject``, ``SetTransform``, ...) to the live scene."""
        ...


class SceneRecorder:
    """A meshcat window that records every command into a scene tree.

    Use it as ``meshcat.Visualizer(window=SceneRecorder())``.

    Parameters
    ----------
    forward : a live window to pass every command on to as well, or None.
    """

    def __init__(self, forward: LiveWindow | None = None) -> None:
        self.tree = SceneTree()
        self.forward = forward
        self.web_url: str | None = None

    def send(self, command: Any) -> None:
        """Record one meshcat command (``SetObject``, ``SetTransform``, ...) and forward it."""
        data = command.lower()
        packed = umsgpack.packb(data)
        self._record(data["type"], data.get("path", ""), packed)
        if self.forward is not None:
            self.forward.send(command)

    def _record(self, kind: str, path: str, packed: bytes) -> None:
        # Mirrors meshcat.servers.zmqserver.ZMQWebSocketBridge.handle_zmq, so a recorded page
        # shows what a live server would have replayed to a new browser tab.
        parts = [p for p in path.split("/") if p]
        if kind == "delete":
            if parts:
                parent = find_node(self.tree, parts[:-1])
                parent.pop(parts[-1], None)
            else:
                self.tree = SceneTree()
            return
        node = find_node(self.tree, parts)
        if kind == "set_object":
            node.object = packed
            node.properties = []
        elif kind == "set_transform":
            node.transform = packed
        elif kind == "set_property":
            node.properties.append(packed)
        elif kind == "set_animation":
            node.animation = packed

    def commands(self) -> Iterator[bytes]:
        """The packed commands that rebuild the scene, in replay order."""
        for node in walk(self.tree):
            if node.object is not None:
                yield node.object
            yield from node.properties
            if node.transform is not None:
                yield node.transform
            if node.animation is not None:
                yield node.animation

    def paths(self) -> list[str]:
        """Every path that holds an object, e.g. ``/handpinch/reachable/thumb``."""
        out: list[str] = []

        def visit(node, prefix: str) -> None:
            for name, child in node.items():
                path = f"{prefix}/{name}"
                if child.object is not None:
                    out.append(path)
                visit(child, path)

        visit(self.tree, "")
        return out

    def get_scene(self) -> str:
        """The recorded scene as a static HTML page (what meshcat's ``static_html`` asks for)."""
        return static_html(self)


# The commands are decoded and applied synchronously, in order: meshcat's own page fetches each
# one from a data URL, and those fetches may resolve out of order, and a set_object landing after
# its set_transform resets the object's placement.
_PAGE = """<!DOCTYPE html>
<html>
<head><meta charset="utf-8"><title>{title}</title>
<style>
body {{ margin: 0; }}
#meshcat-pane {{ width: 100vw; height: 100vh; overflow: hidden; }}
#handpinch-legend {{ position: absolute; left: 8px; top: 8px; max-width: 40vw; max-height: 95vh;
  overflow: auto; font: 12px/1.35 sans-serif; color: #222; background: rgba(255,255,255,0.85);
  padding: 6px 9px; border-radius: 4px; }}
#handpinch-legend .sw {{ display: inline-block; width: 10px; height: 10px; margin-right: 5px;
  border: 1px solid #555; vertical-align: -1px; }}
</style></head>
<body>
<div id="meshcat-pane"></div>
{legend}
<script>
{viewer_js}
</script>
<script>
var viewer = new MeshCat.Viewer(document.getElementById("meshcat-pane"));
(function () {{
  var commands = [
{commands}
  ];
  for (var i = 0; i < commands.length; i++) {{
    var bin = atob(commands[i]);
    var bytes = new Uint8Array(bin.length);
    for (var k = 0; k < bin.length; k++) bytes[k] = bin.charCodeAt(k);
    viewer.handle_command_bytearray(bytes);
  }}
}})();
</script>
<script type="application/json" id="handpinch-scene-paths">{paths}</script>
</body>
</html>
"""


def static_html(recorder: SceneRecorder, legend_html: str = "", title: str = "handpinch") -> str:
    """A self-contained HTML page (viewer code and scene inline, no network) of a recorded scene.

    Parameters
    ----------
    recorder : the recorded scene.
    legend_html : an HTML fragment shown over the scene's top-left corner (colours, caps).
    title : page title.

    Notes
    -----
    The page also lists the scene's object paths as JSON (``#handpinch-scene-paths``), so a
    reader or a test can see what is in it without decoding the commands.
    """
    import json

    commands = ",\n".join(f'"{base64.b64encode(c).decode("ascii")}"' for c in recorder.commands())
    legend = f'<div id="handpinch-legend">{legend_html}</div>' if legend_html else ""
    # "<" as a JSON escape, so that no path (digit names come from specs) can end or open a tag.
    paths = json.dumps(recorder.paths()).replace("<", "\\u003c")
    return _PAGE.format(
        title=html.escape(title),
        legend=legend,
        viewer_js=_VIEWER_JS.read_text(encoding="utf-8"),
        commands=commands,
        paths=paths,
    )


def decode_commands(page: str) -> list[dict[str, Any]]:
    """The meshcat commands embedded in a page written by :func:`static_html` (for checks)."""
    start = page.index("var commands = [") + len("var commands = [")
    stop = page.index("];", start)
    out = []
    for item in page[start:stop].split(","):
        item = item.strip().strip('"')
        if item:
            out.append(umsgpack.unpackb(base64.b64decode(item)))
    return out

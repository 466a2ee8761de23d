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
from collections.abc import Iterator, Mapping, Sequence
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
        """The packed commands that rebuild the scene, in replay order.

        Animations come last: meshcat binds an animation to the objects that exist when it
        arrives, and an animation is recorded at the root, which the tree walk visits first.
        """
        yield from scene_commands(self.tree)

    @property
    def has_animation(self) -> bool:
        """Whether an animation was recorded (a posture browser)."""
        return any(node.animation is not None for node in walk(self.tree))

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


def scene_commands(tree) -> Iterator[bytes]:
    """The packed commands of a meshcat scene tree: objects, properties, transforms, then animations."""
    animations = []
    for node in walk(tree):
        if node.object is not None:
            yield node.object
        yield from node.properties
        if node.transform is not None:
            yield node.transform
        if node.animation is not None:
            animations.append(node.animation)
    yield from animations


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
#handpinch-legend label {{ cursor: pointer; }}
#handpinch-legend .grp {{ margin-top: 4px; font-weight: bold; }}
#handpinch-legend .sub {{ margin-left: 14px; }}
#handpinch-caption {{ position: absolute; left: 8px; bottom: 8px; max-width: 70vw;
  font: 12px/1.35 sans-serif; color: #222; background: rgba(255,255,255,0.9); padding: 6px 9px;
  border-radius: 4px; }}
#handpinch-caption .t {{ font-weight: bold; }}
#handpinch-caption input[type=range] {{ width: 40vw; vertical-align: middle; }}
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
<script>
// Legend checkboxes: each toggles the scene paths it lists (data-paths, JSON).
document.querySelectorAll("#handpinch-legend input[data-paths]").forEach(function (box) {{
  box.addEventListener("change", function () {{
    JSON.parse(box.dataset.paths).forEach(function (path) {{
      viewer.set_property(path.split("/").filter(Boolean), "visible", box.checked);
    }});
  }});
}});
</script>
{player}
<script type="application/json" id="handpinch-scene-paths">{paths}</script>
</body>
</html>
"""


# The posture browser's caption: frame k is the animation at time k / fps. The page opens at
# #frame=K (or the default frame) and follows the hash, the buttons, the slider and the arrow
# keys; each frame activates the actions and seeks them, because meshcat's animator only moves
# actions that are playing.
_PLAYER = """<style>#handpinch-legend {{ max-height: calc(100vh - 150px); }}</style>
<div id="handpinch-caption"><div>
<button id="hp-prev" title="previous (left arrow)">&#9664;</button>
<button id="hp-play" title="play / pause (space)">&#9654;</button>
<button id="hp-next" title="next (right arrow)">&#9654;&#9654;</button>
<input id="hp-slider" type="range" min="0" max="{last}" step="1" value="0"></div>
<div class="t" id="hp-title"></div><div id="hp-lines"></div></div>
<script type="application/json" id="handpinch-frames">{frames}</script>
<script>
(function () {{
  var data = JSON.parse(document.getElementById("handpinch-frames").textContent);
  var anim = viewer.animator, n = data.frames.length, current = -1, timer = null;
  var slider = document.getElementById("hp-slider");
  function show(k) {{
    k = Math.max(0, Math.min(n - 1, k | 0));
    anim.pause();
    anim.actions.forEach(function (a) {{ a.play(); a.paused = true; }});
    anim.seek(k / data.fps);
    anim.display_progress(k / data.fps);
    current = k;
    slider.value = k;
    document.getElementById("hp-title").textContent = data.frames[k].title;
    var lines = document.getElementById("hp-lines");
    lines.textContent = "";
    data.frames[k].lines.forEach(function (t) {{
      var d = document.createElement("div"); d.textContent = t; lines.appendChild(d);
    }});
    document.body.dataset.frame = k;
  }}
  function fromHash() {{
    var m = /frame=(\\d+)/.exec(window.location.hash);
    return m ? parseInt(m[1], 10) : data.start;
  }}
  function toggle() {{
    if (timer) {{ clearInterval(timer); timer = null; return; }}
    timer = setInterval(function () {{ show((current + 1) % n); }}, 1000 / data.fps);
  }}
  document.getElementById("hp-prev").onclick = function () {{ show(current - 1); }};
  document.getElementById("hp-next").onclick = function () {{ show(current + 1); }};
  document.getElementById("hp-play").onclick = toggle;
  slider.oninput = function () {{ show(parseInt(slider.value, 10)); }};
  window.addEventListener("hashchange", function () {{ show(fromHash()); }});
  document.addEventListener("keydown", function (e) {{
    if (e.target.tagName === "INPUT" && e.target.type !== "range") return;
    if (e.key === "ArrowLeft") show(current - 1);
    else if (e.key === "ArrowRight") show(current + 1);
    else if (e.key === " ") {{ toggle(); e.preventDefault(); }}
  }});
  show(fromHash());
}})();
</script>"""


def player_html(frames: Sequence[Mapping[str, Any]], fps: float, start: int = 0) -> str:
    """The caption, buttons and slider of a posture browser (see :data:`_PLAYER`).

    Parameters
    ----------
    frames : per frame ``{"title": str, "lines": [str, ...]}``, shown as text (never markup).
    fps : the animation's frames per second.
    start : the frame shown when the URL gives none (``#frame=K``).
    """
    import json

    data = {"fps": float(fps), "start": int(start), "frames": list(frames)}
    return _PLAYER.format(last=max(0, len(frames) - 1), frames=json.dumps(data).replace("<", "\\u003c"))


def static_html(recorder: SceneRecorder, legend_html: str = "", title: str = "handpinch",
                player: str = "") -> str:
    """A self-contained HTML page (viewer code and scene inline, no network) of a recorded scene.

    Parameters
    ----------
    recorder : the recorded scene.
    legend_html : an HTML fragment shown over the scene's top-left corner (colours, caps).
    title : page title.
    player : the posture browser's caption (:func:`player_html`), or "".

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
        player=player,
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

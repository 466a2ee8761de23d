"""Look at a hand in the browser: its geometry, fingertip clouds, detections and pinch postures.

Scenes are built in-process (:class:`HandViewer`) and written as self-contained HTML
(:meth:`HandViewer.save_html`), embedded in notebooks (:meth:`HandViewer.notebook_html`) or
served live on 127.0.0.1 only (:meth:`HandViewer.serve`). See ``docs/viewer.md``.
"""

from .layers import DEFAULT_MAX_POINTS, PointLayer, detection_layers, reachable_layers, subsample
from .pairs import PinchExample, pinch_example
from .recorder import SceneRecorder, static_html
from .server import LocalServer
from .viewer import HandViewer, hand_viewer

__all__ = [
    "DEFAULT_MAX_POINTS",
    "HandViewer",
    "LocalServer",
    "PinchExample",
    "PointLayer",
    "SceneRecorder",
    "detection_layers",
    "hand_viewer",
    "pinch_example",
    "reachable_layers",
    "static_html",
    "subsample",
]

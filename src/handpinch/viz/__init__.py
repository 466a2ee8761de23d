"""Look at a hand in the browser: its geometry, fingertip clouds, detections and pinch postures.

Scenes are built in-process (:class:`HandViewer`) and written as self-contained HTML
(:meth:`HandViewer.save_html`), embedded in notebooks (:meth:`HandViewer.notebook_html`) or
served live on 127.0.0.1 only (:meth:`HandViewer.serve`). :meth:`HandViewer.add_postures` adds
the posture browser (an animation through detected pairs); :func:`compare_viewer` puts several
hands side by side. See ``docs/viewer.md``.
"""

from .compare import CompareViewer, compare_viewer
from .layers import DEFAULT_MAX_POINTS, PointLayer, detection_layers, reachable_layers, subsample
from .pairs import PinchExample, pinch_example
from .postures import Posture, farthest_points, posture_set
from .recorder import SceneRecorder, static_html
from .server import LocalServer
from .viewer import HandViewer, hand_viewer

__all__ = [
    "DEFAULT_MAX_POINTS",
    "CompareViewer",
    "HandViewer",
    "LocalServer",
    "PinchExample",
    "PointLayer",
    "Posture",
    "SceneRecorder",
    "compare_viewer",
    "detection_layers",
    "farthest_points",
    "hand_viewer",
    "pinch_example",
    "posture_set",
    "reachable_layers",
    "static_html",
    "subsample",
]

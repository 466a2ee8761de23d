"""The hand viewer: the hand's visual geometry, fingertip clouds, detections and example postures.

A :class:`HandViewer` builds its scene into an in-process recorder (no server, no socket), so
the same scene can be written as a static HTML page, embedded in a notebook, or served live on
the loopback interface with :meth:`HandViewer.serve`. Everything lives under ``/handpinch``:

``/handpinch/hand``                              the hand (Pinocchio's MeshcatVisualizer)
``/handpinch/reachable/<digit>``                 reachable fingertips (Fig. 6)
``/handpinch/detections/<pinch>/<digit>/<set>``  detected fingertips (Figs. 10-13)
``/handpinch/postures/<example>``                example pinch postures (Fig. 14)

meshcat's control panel gives each path a checkbox. The model's world frame is drawn in the
hand frame (fingers up, palm toward the camera) by one transform on ``/handpinch``, which also
moves the hand's centre to the origin: meshcat's camera always looks at the origin.
"""

from __future__ import annotations

import warnings
from collections.abc import Iterable, Mapping
from dataclasses import replace
from typing import TYPE_CHECKING, Any

import numpy as np
import pinocchio as pin

from .._optional import require
from ..errors import HandpinchError, OptionError
from ..hand import Hand
from ..results import Evaluation
from . import layers as L
from .browser import add_browser, frame_captions
from .legend import hex_colour, legend_html
from .page import PageOutput
from .pairs import PinchExample, pinch_example
from .postures import Posture, posture_set
from .recorder import SceneRecorder, player_html, static_html
from .visuals import visual_corners
from .visuals import visual_model as _visual_model

if TYPE_CHECKING:
    import meshcat
    import meshcat.geometry as mg
    from pinocchio.visualize import MeshcatVisualizer
else:  # the [viz] extra: one line naming it when a package is missing
    meshcat = require("meshcat", "viz")
    mg = require("meshcat.geometry", "viz")
    # Pinocchio's meshcat bridge imports meshcat itself, so it is looked up once meshcat is there.
    MeshcatVisualizer = require("pinocchio.visualize", "viz").MeshcatVisualizer

# Direction the camera looks from, in the hand frame: palm side (+x_o), toward the thumb (+y_o)
# and a little from the fingertips' side (+z_o).
_VIEW_DIRECTION = np.array([0.75, 1.0, 0.3])
_HAND_COLOUR = (0.78, 0.78, 0.80, 1.0)


class _FlatPointsMaterial(mg.PointsMaterial):
    """One colour for the whole cloud: no per-point colour array, half the bytes of a point."""

    def lower(self, object_data):
        return {"uuid": self.uuid, "type": "PointsMaterial", "color": self.color, "size": self.size,
                "vertexColors": False}


class HandViewer(PageOutput):
    """A meshcat scene of one hand.

    Parameters
    ----------
    hand : the hand (``handpinch.load_hand``).
    max_points : cap on the points drawn per cloud (larger clouds are subsampled at random;
        the cap is written in the legend).
    point_size : point size in hand lengths.
    xacro_args : arguments to expand a ``.xacro`` source for its visual geometry.
    show_hand : draw the hand's visual geometry.
    vis, root : draw into this meshcat visualizer under this path instead of a scene of the
        viewer's own (:func:`handpinch.viz.compare.compare_viewer` puts several hands in one).
    offset : where the hand's centre is drawn, in the scene's (hand-frame) axes.
    camera : place the camera to fit this hand (False when a comparison places it).

    Examples
    --------
    >>> viewer = HandViewer(load_hand("case4"))
    >>> viewer.add_reachable()
    >>> viewer.save_html("case4.html")
    """

    def __init__(
        self,
        hand: Hand,
        *,
        max_points: int = L.DEFAULT_MAX_POINTS,
        point_size: float = 0.009,
        xacro_args: Mapping[str, str] | None = None,
        show_hand: bool = True,
        vis: Any = None,
        root: str = L.ROOT,
        offset: np.ndarray | None = None,
        camera: bool = True,
    ) -> None:
        if int(max_points) <= 0:
            raise OptionError("max_points", f"must be positive, got {max_points}")
        self.hand = hand
        self.max_points = int(max_points)
        self.point_size = float(point_size) * hand.hand_length
        self.root = root
        self.offset = np.zeros(3) if offset is None else np.asarray(offset, dtype=float)
        self.camera = camera
        self.recorder = vis.window if vis is not None else SceneRecorder()
        self.vis = vis if vis is not None else meshcat.Visualizer(window=self.recorder)
        self.layers: list[L.PointLayer] = []
        self.examples: list[PinchExample] = []
        self.evaluations: list[Evaluation] = []
        self.postures: list[Posture] = []
        #: Posture-browser frames per second when played (frame k is at k / fps seconds).
        self.fps = 2.0
        #: Posture-browser frame the static page opens at when its URL has no ``#frame=K``.
        self.start_frame = 0
        self.server = None
        self._tips = L.TipCache(hand)
        self._notes: list[str] = []
        self._xacro_args = dict(xacro_args or {})
        self._hand_viz = self._load_hand(f"{root}/hand") if show_hand else None
        # meshcat's grid lies in the world XY plane, which means nothing once the scene is drawn
        # in the hand frame; a light background keeps dark and bright clouds readable.
        self.vis["/Grid"].set_property("visible", False)
        self.vis["/Axes"].set_property("visible", False)
        self.vis["/Background"].set_property("top_color", [0.98, 0.98, 0.98])
        self.vis["/Background"].set_property("bottom_color", [0.80, 0.82, 0.86])
        self.pose(hand.q0)
        self._frame()

    # ------------------------------------------------------------------ scene content

    def pose(self, q: np.ndarray) -> None:
        """Put the hand (``/handpinch/hand``) in configuration ``q`` (a full Pinocchio q)."""
        q = np.asarray(q, dtype=float)
        if q.shape != (self.hand.model.nq,):
            raise OptionError("q", f"must have {self.hand.model.nq} values, got shape {q.shape}")
        if self._hand_viz is not None:
            self._hand_viz.display(q)

    def add_layer(self, layer: L.PointLayer) -> None:
        """Draw one point cloud at its path (replacing whatever was there)."""
        if layer.shown == 0:
            return
        if layer.path.startswith(L.ROOT + "/") and self.root != L.ROOT:
            layer = replace(layer, path=self.root + layer.path[len(L.ROOT):])
        geometry = mg.PointsGeometry(np.ascontiguousarray(layer.points_world.T, dtype=np.float32))
        # Detected sets are sparse next to the reachable clouds: draw their points larger.
        size = self.point_size * (1.0 if layer.total > 500 else 2.0)
        material = _FlatPointsMaterial(size=size, color=hex_colour(layer.colour))
        node = self.vis[layer.path]
        node.set_object(mg.Points(geometry, material))
        node.set_property("visible", bool(layer.visible))
        self.layers = [x for x in self.layers if x.path != layer.path] + [layer]

    def add_reachable(self, grids=None, *, resolution: str = "res1", visible: bool = True) -> list[L.PointLayer]:
        """Reachable fingertip clouds of every digit (Fig. 6) at ``resolution`` or on ``grids``."""
        out = L.reachable_layers(self.hand, grids, resolution=resolution, max_points=self.max_points,
                                 cache=self._tips, visible=visible)
        for layer in out:
            self.add_layer(layer)
        self._frame()
        return out

    def add_detections(self, evaluation: Evaluation, *, visible: Mapping[str, bool] | None = None) -> list[L.PointLayer]:
        """Detected fingertips of every pinch type in ``evaluation`` (see ``layers.detection_layers``).

        ``visible`` maps pinch type -> shown when the page opens (default: the first one only).
        """
        self._check_results(evaluation)
        self.evaluations = [e for e in self.evaluations if e is not evaluation] + [evaluation]
        out = L.detection_layers(self.hand, evaluation, max_points=self.max_points, cache=self._tips,
                                 visible=visible)
        for layer in out:
            self.add_layer(layer)
        return out

    def add_example(
        self,
        example: PinchExample | tuple,
        evaluation: Evaluation | None = None,
        *,
        copy: bool = True,
        visible: bool = True,
    ) -> PinchExample:
        """Show both digits of a detected pair posed together (Fig. 14).

        Parameters
        ----------
        example : a :class:`PinchExample`, or ``(pinch, finger, span_hl)`` to look one up in
            ``evaluation`` with :func:`handpinch.viz.pairs.pinch_example`.
        copy : draw a second hand at ``/handpinch/postures/<name>`` (one checkbox per example);
            False poses the main hand instead.
        visible : shown when the page opens.
        """
        if not isinstance(example, PinchExample):
            if evaluation is None:
                raise OptionError("evaluation", "give the evaluation to look an example up in")
            example = pinch_example(self.hand, evaluation, *example)
        base = f"{self.root}/postures/{example.name}"
        if copy and self._hand_viz is not None:
            viz = self._load_hand(f"{base}/hand")
            if viz is not None:
                viz.display(example.q)
        elif self._hand_viz is not None:
            self.pose(example.q)
        radius = 0.035 * self.hand.hand_length
        for digit, tip in ((example.reference, example.reference_tip_hand), (example.partner, example.partner_tip_hand)):
            node = self.vis[f"{base}/tips/{digit}"]
            node.set_object(mg.Sphere(radius), mg.MeshLambertMaterial(color=hex_colour(L.digit_colour(digit, self.hand.digits))))
            node.set_transform(_translation(L.to_world(self.hand, tip[None])[0]))
        self.vis[base].set_property("visible", bool(visible))
        self.examples = [e for e in self.examples if e.name != example.name] + [example]
        return example

    def add_postures(
        self,
        evaluation: Evaluation,
        pinch: str,
        partner: str | None = None,
        span_hl: float | None = None,
        n: int = 50,
        *,
        fps: float = 2.0,
    ) -> list[Posture]:
        """The posture browser: an animation stepping through up to ``n`` detected pairs.

        Pairs are spread over the detected set (:func:`handpinch.viz.postures.posture_set`);
        frame ``k`` poses the hand at pair ``k`` and shows its contacting phalanges and contact
        points (:mod:`handpinch.viz.browser`). The static page opens at ``#frame=K`` (default 0)
        with a caption describing the frame.
        """
        self._check_results(evaluation)
        postures = posture_set(self.hand, evaluation, pinch, partner, span_hl, n)
        add_browser(self, postures, fps=fps)
        self.postures, self.fps = postures, float(fps)
        return postures

    def captions(self) -> list[dict]:
        """Per posture-browser frame, its title and lines of joint values (what the caption shows)."""
        return frame_captions(self.postures, self.hand.hand_length)

    def hide(self, path: str, hidden: bool = True) -> None:
        """Hide (or show) a path, e.g. ``/handpinch/hand``, as its checkbox would."""
        self.vis[path].set_property("visible", not hidden)

    def note(self, text: str) -> None:
        """Add a line of text to the legend."""
        self._notes.append(text)

    # ------------------------------------------------------------------ output

    def paths(self) -> list[str]:
        """Scene paths that hold an object."""
        return self.recorder.paths()

    def legend_html(self) -> str:
        """The legend shown over the page: colours, counts and the subsampling cap (escaped)."""
        return legend_html(self.hand, self.layers, self.examples, self._notes, self.max_points,
                           evaluations=self.evaluations, root=self.root, postures=self.postures)

    def static_html(self) -> str:
        """The scene as one self-contained HTML page (no network needed to open it)."""
        player = player_html(self.captions(), self.fps, self.start_frame) if self.postures else ""
        return static_html(self.recorder, self.legend_html(), title=f"handpinch: {self.hand.name}",
                           player=player)

    # ------------------------------------------------------------------ internals

    def _load_hand(self, root: str):
        visual = _visual_model(self.hand, self._xacro_args)
        if visual is None:
            return None
        viz = MeshcatVisualizer(self.hand.model, None, visual)
        viz.initViewer(viewer=self.vis)
        with warnings.catch_warnings():
            warnings.simplefilter("ignore", UserWarning)  # unsupported shapes are skipped
            viz.loadViewerModel(rootNodeName=root)
        viz.display(self.hand.q0)
        return viz

    def _check_results(self, evaluation: Evaluation) -> None:
        if evaluation.hand != self.hand.name:
            self.note(f"results are for '{evaluation.hand}', shown on '{self.hand.name}'")

    def extent(self) -> tuple[np.ndarray, float]:
        """Centre and radius of what is drawn (hand and clouds), in the hand frame."""
        points = [self._hand_points()] + [L.subsample(_to_hand(self.hand, x.points_world), 2000)
                                          for x in self.layers]
        allp = np.concatenate(points)
        lo, hi = allp.min(axis=0), allp.max(axis=0)
        return (lo + hi) / 2, max(float(np.linalg.norm(hi - lo)) / 2, 0.3 * self.hand.hand_length)

    def _frame(self) -> None:
        """Draw the hand frame upright at ``offset`` and put the camera at a fitting distance."""
        centre, radius = self.extent()
        shift = np.eye(4)
        shift[:3, 3] = self.offset - centre
        # Drawn in the right-handed frame: a mirrored (left) hand's reflection would draw its mirror.
        self.vis[self.root].set_transform(shift @ np.linalg.inv(self.hand.upright_from_hand))
        if self.camera:
            place_camera(self.vis, radius, mirrored=self.hand.mirrored)

    def _hand_points(self) -> np.ndarray:
        data = self.hand.model.createData()
        pin.framesForwardKinematics(self.hand.model, data, self.hand.q0)
        world = np.array([f.translation for f in data.oMf])
        if self._hand_viz is not None:  # the drawn meshes reach beyond the link frames
            world = np.concatenate([world, visual_corners(self.hand.model, self._hand_viz.visual_model, self.hand.q0)])
        return _to_hand(self.hand, world)


def place_camera(vis, radius: float, *, mirrored: bool = False) -> None:
    """Put meshcat's camera on the view direction at a distance that fits ``radius``."""
    d = _VIEW_DIRECTION / np.linalg.norm(_VIEW_DIRECTION) * 1.45 * radius
    if mirrored:  # a left hand drawn upright has its thumb on -y_o
        d = d * np.array([1.0, -1.0, 1.0])
    # The camera node is Y-up: world (x, y, z) is (x, z, -y) there.
    vis["/Cameras/default/rotated/<object>"].set_property("position", [float(d[0]), float(d[2]), float(-d[1])])


def _to_hand(hand: Hand, points_world: np.ndarray) -> np.ndarray:
    t = np.linalg.inv(hand.upright_from_hand)  # the frame the scene is drawn in (see _frame)
    return points_world @ t[:3, :3].T + t[:3, 3]


def _translation(p: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = p
    return m


def hand_viewer(
    hand: Hand,
    evaluation: Evaluation | None = None,
    *,
    reachable: bool = True,
    examples: Iterable[tuple] | str | None = "auto",
    max_points: int = L.DEFAULT_MAX_POINTS,
    visible: Mapping[str, bool] | None = None,
    **kwargs,
) -> HandViewer:
    """A viewer with the usual content: reachable clouds, detections and example postures.

    Parameters
    ----------
    evaluation : results to draw, or None for the reachable clouds only.
    reachable : draw the reachable clouds (hidden at first when there are detections).
    examples : ``(pinch, finger, span_hl)`` tuples, ``"auto"`` for one hidden posture per
        pinch type (the first finger with detections, its most frequent span), or None.
    visible : pinch type -> its detections shown when the page opens (default: the first).
    kwargs : passed to :class:`HandViewer`.
    """
    viewer = HandViewer(hand, max_points=max_points, **kwargs)
    fill(viewer, evaluation, reachable=reachable, examples=examples, visible=visible)
    return viewer


def fill(
    viewer: HandViewer,
    evaluation: Evaluation | None,
    *,
    reachable: bool = True,
    examples: Iterable[tuple] | str | None = "auto",
    visible: Mapping[str, bool] | None = None,
) -> None:
    """Add the content :func:`hand_viewer` draws to an existing viewer."""
    grids = None
    if evaluation is not None:  # draw reachability on the grids that were evaluated
        grids = {d: r.grid for p in ("alignment", "lateral", "no_thumb")
                 if p in evaluation.pinches for d, r in evaluation.pinches[p].digits.items()}
    if reachable:
        viewer.add_reachable(grids, visible=evaluation is None)
    if evaluation is None:
        return
    viewer.add_detections(evaluation, visible=visible)
    if examples == "auto":
        examples = [(p,) for p, r in evaluation.pinches.items() if not r.not_applicable and r.digits]
    for spec in examples or ():
        try:
            viewer.add_example(tuple(spec), evaluation, visible=False)
        except HandpinchError as exc:
            viewer.note(f"no example for {' '.join(map(str, spec))}: {exc}")

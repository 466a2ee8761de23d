"""The posture browser: a meshcat animation whose frames are detected pinch postures.

Frame ``k`` poses the hand at posture ``k`` (the transform of every visual of the hand is a
track of the animation), and shows that frame's overlay (``<root>/browser/frame_<k>``): the two
contacting phalanges as translucent bars in their digits' colours, the contact points as
spheres and the span between them as a thin bar. Overlays are switched by a ``visible`` track,
and every track is stepped (discrete interpolation), so a frame never shows a hand half way
between two postures. meshcat's own control panel plays and scrubs the animation (seconds =
frame / fps); the static page adds a caption with the frame's description, buttons and a slider
(:func:`handpinch.viz.recorder.static_html`).
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import TYPE_CHECKING, Any

import numpy as np

from .._optional import require
from . import layers as L
from .postures import Posture

if TYPE_CHECKING:
    import meshcat.animation as manim
    import meshcat.geometry as mg
else:
    manim = require("meshcat.animation", "viz")
    mg = require("meshcat.geometry", "viz")

_HIGHLIGHT = 0xFFC400  # contacting phalanges (translucent amber)
_CONTACT = 0xD6007A    # contact points (magenta)
# three.js's InterpolateDiscrete: each key holds until the next one.
_DISCRETE = 2300


class SteppedAnimation(manim.Animation):
    """A meshcat animation whose tracks step from key to key instead of interpolating."""

    def lower(self):
        out = super().lower()
        for entry in out:
            for track in entry["clip"]["tracks"]:
                track["interpolation"] = _DISCRETE
        return out


def frame_path(root: str, k: int) -> str:
    """Scene path of frame ``k``'s overlay."""
    return f"{root}/browser/frame_{k:03d}"


def frame_captions(postures: Sequence[Posture], hand_length: float) -> list[dict[str, Any]]:
    """Per frame the text the page shows: a title and one line per digit's joint values."""
    out = []
    for k, p in enumerate(postures):
        gap = float(np.linalg.norm(p.contact[1] - p.contact[0])) / hand_length
        lines = p.joint_lines() + [f"contact points {gap:.3f} HL apart"]
        out.append({"title": f"frame {k} (0-{len(postures) - 1}): {p.title()}", "lines": lines})
    return out


def add_browser(viewer, postures: Sequence[Posture], *, fps: float = 2.0, play: bool = False) -> SteppedAnimation:
    """Draw the overlays of ``postures`` on ``viewer`` and set the animation stepping through them.

    Parameters
    ----------
    viewer : a :class:`handpinch.viz.HandViewer`; its hand is posed per frame.
    fps : frames per second when played (frame ``k`` is at time ``k / fps``).
    play : start playing when the page opens (the static page shows the asked frame instead).
    """
    hand, vis = viewer.hand, viewer.vis
    scale = hand.hand_length
    anim = SteppedAnimation(default_framerate=fps)
    paths = [frame_path(viewer.root, k) for k in range(len(postures))]
    vis[f"{viewer.root}/browser"].delete()  # a browser built again replaces the earlier one
    for k, p in enumerate(postures):
        _draw_overlay(vis, paths[k], hand, p, scale)
        vis[paths[k]].set_property("visible", k == 0)
    hand_viz = viewer._hand_viz
    for k, p in enumerate(postures):
        frame = anim.at_frame(vis, k)
        for j, path in enumerate(paths):
            frame[path].set_property("visible", "boolean", j == k)
        if hand_viz is not None:  # the hand's visuals, placed as display(q) would place them
            live = hand_viz.viewer
            try:
                hand_viz.viewer = _Unscaled(frame)
                hand_viz.display(p.q)
            finally:
                hand_viz.viewer = live
    if postures:
        viewer.pose(postures[0].q)  # what the scene shows before the animation is applied
    vis.set_animation(anim, play=play, repetitions=1)
    return anim


class _Unscaled:
    """A frame of the animation that takes a scaled transform (meshes with a ``scale``).

    An animation track holds a position and a quaternion; the scale stays what the hand's own
    ``set_transform`` gave the object, so it is divided out of the rotation here.
    """

    def __init__(self, frame) -> None:
        self.frame = frame

    def __getitem__(self, path: str) -> _Unscaled:
        return _Unscaled(self.frame[path])

    def set_transform(self, matrix: np.ndarray) -> None:
        m = np.array(matrix, dtype=float)
        m[:3, :3] /= np.linalg.norm(m[:3, :3], axis=0)
        self.frame.set_transform(m)


def _draw_overlay(vis, path: str, hand, p: Posture, scale: float) -> None:
    # One highlight colour for both phalanges: hand models often colour digits themselves.
    for name, seg in (("reference_phalanx", p.reference_phalanx), ("partner_phalanx", p.partner_phalanx)):
        a, b = L.to_world(hand, seg)
        _bar(vis[f"{path}/{name}"], a, b, 0.04 * scale,
             mg.MeshLambertMaterial(color=_HIGHLIGHT, opacity=0.5, transparent=True))
    contact = L.to_world(hand, p.contact)
    for name, point in (("contact_reference", contact[0]), ("contact_partner", contact[1])):
        node = vis[f"{path}/{name}"]
        node.set_object(mg.Sphere(0.038 * scale), mg.MeshLambertMaterial(color=_CONTACT))
        node.set_transform(_translation(point))
    if np.linalg.norm(contact[1] - contact[0]) > 1e-9 * scale:
        _bar(vis[f"{path}/span"], contact[0], contact[1], 0.006 * scale, mg.MeshLambertMaterial(color=0x202020))


def _bar(node, a: np.ndarray, b: np.ndarray, radius: float, material) -> None:
    """A cylinder from ``a`` to ``b`` (meshcat's cylinders run along their local y axis)."""
    d = b - a
    length = float(np.linalg.norm(d))
    if length <= 0:
        return
    node.set_object(mg.Cylinder(length, radius), material)
    y = d / length
    helper = np.array([1.0, 0.0, 0.0]) if abs(y[0]) < 0.9 else np.array([0.0, 0.0, 1.0])
    x = np.cross(y, helper)
    x /= np.linalg.norm(x)
    z = np.cross(x, y)
    m = np.eye(4)
    m[:3, 0], m[:3, 1], m[:3, 2], m[:3, 3] = x, y, z, (a + b) / 2
    node.set_transform(m)


def _translation(p: np.ndarray) -> np.ndarray:
    m = np.eye(4)
    m[:3, 3] = p
    return m

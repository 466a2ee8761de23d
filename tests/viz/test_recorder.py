"""The recorded scene as a self-contained page that a browser draws."""

from __future__ import annotations

import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pytest
from viz_coarse import CHROMIUM

from handpinch.viz import HandViewer
from handpinch.viz.layers import DIGIT_COLOURS
from handpinch.viz.recorder import SceneRecorder, decode_commands, static_html


def _screenshot(page: Path, png: Path) -> np.ndarray:
    from matplotlib.image import imread

    with tempfile.TemporaryDirectory() as profile:
        subprocess.run(
            [CHROMIUM, "--headless", "--no-sandbox", "--use-angle=swiftshader", "--enable-unsafe-swiftshader",
             "--disable-quic", "--no-first-run", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", f"--user-data-dir={profile}",
             "--window-size=900,700", "--virtual-time-budget=10000", f"--screenshot={png}",
             page.resolve().as_uri()],
            check=True, capture_output=True, timeout=120,
        )
    return imread(str(png))[..., :3]


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install chromium)")
def test_static_page_renders_in_headless_chromium(hand, tmp_path):
    viewer = HandViewer(hand, max_points=5000)
    viewer.add_reachable()
    img = _screenshot(viewer.save_html(tmp_path / "scene.html"), tmp_path / "scene.png")
    assert img.std() > 0.05  # not a blank page
    # Every digit's cloud colour is on screen, so the clouds were drawn and can be told apart.
    for digit, colour in DIGIT_COLOURS.items():
        near = np.abs(img - np.array(colour)).max(axis=-1) < 0.06
        assert near.sum() > 50, f"{digit} cloud not visible"


def test_recorder_keeps_the_last_object_per_path_and_drops_deleted_ones():
    import meshcat
    import meshcat.geometry as mg

    recorder = SceneRecorder()
    vis = meshcat.Visualizer(window=recorder)
    vis["/a/box"].set_object(mg.Box([1.0, 1.0, 1.0]))
    vis["/a/box"].set_object(mg.Sphere(0.5))  # replaces the box, as meshcat's server does
    vis["/b"].set_object(mg.Sphere(0.1))
    vis["/b"].delete()
    assert recorder.paths() == ["/a/box"]
    objects = [c for c in decode_commands(static_html(recorder)) if c["type"] == "set_object"]
    assert [c["object"]["geometries"][0]["type"] for c in objects] == ["SphereGeometry"]

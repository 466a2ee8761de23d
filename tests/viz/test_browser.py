"""The posture browser's page: one animation frame per posture, the hand posed by it, a caption."""

from __future__ import annotations

import html
import json
import re
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest
from viz_coarse import CHROMIUM, EPS, STEP_DEG

from handpinch.viz import HandViewer, hand_viewer
from handpinch.viz.recorder import SceneRecorder, decode_commands, static_html

N = 6


@pytest.fixture(scope="module")
def browser(hand, evaluation):
    viewer = hand_viewer(hand, evaluation, max_points=300, examples=None, visible={})
    viewer.add_postures(evaluation, "tip", n=N)
    return viewer


def _json_block(page: str, element_id: str):
    return json.loads(page.split(f'id="{element_id}">')[1].split("</script>")[0])


def test_one_frame_per_posture_with_the_hand_posed_as_pinocchio_places_it(browser, hand):
    page = browser.static_html()
    commands = decode_commands(page)
    assert commands[-1]["type"] == "set_animation"  # after every object it moves
    clips = {a["path"]: a["clip"] for a in commands[-1]["animations"]}
    overlays = [f"/handpinch/browser/frame_{k:03d}" for k in range(N)]
    for k, path in enumerate(overlays):
        (track,) = clips[path]["tracks"]
        assert track["name"] == ".visible" and track["interpolation"] == 2300  # stepped
        assert [key["value"] for key in track["keys"]] == [j == k for j in range(N)]
        assert any(p.startswith(path + "/contact_") for p in browser.paths())
    # The palm's track at frame k is where Pinocchio puts the palm's visual for posture k.
    viz = browser._hand_viz
    name = next(p for p in clips if p.startswith("/handpinch/hand/visuals/index_distal"))
    geom = viz.visual_model.getGeometryId(name.rsplit("/", 1)[1])
    position = next(t for t in clips[name]["tracks"] if t["name"] == ".position")
    for k, posture in enumerate(browser.postures):
        data, gdata = hand.model.createData(), pin.GeometryData(viz.visual_model)
        pin.forwardKinematics(hand.model, data, posture.q)
        pin.updateGeometryPlacements(hand.model, data, viz.visual_model, gdata)
        np.testing.assert_allclose(position["keys"][k]["value"], gdata.oMg[geom].translation, atol=1e-9)
    assert len({tuple(key["value"]) for key in position["keys"]}) > 1  # the finger moves
    frames = _json_block(page, "handpinch-frames")
    assert len(frames["frames"]) == N and frames["start"] == 0
    first = browser.postures[0]
    assert f"#{first.reference_index}" in frames["frames"][0]["title"]
    assert any(f"{np.degrees(v):.0f}°" in " ".join(frames["frames"][0]["lines"])
               for v in first.reference_joints.values())


def test_a_second_browser_replaces_the_first_and_notebooks_get_the_caption(hand, evaluation):
    viewer = HandViewer(hand, max_points=100, show_hand=False)
    viewer.add_postures(evaluation, "tip", n=5)
    viewer.add_postures(evaluation, "alignment", n=2)
    overlays = {p.split("/")[3] for p in viewer.paths() if p.startswith("/handpinch/browser/")}
    assert overlays == {"frame_000", "frame_001"}
    pytest.importorskip("IPython")
    cell = viewer.notebook_html().data
    assert "srcdoc=" in cell and "handpinch-frames" in cell and "alignment pinch" in cell


def test_legend_is_toggles_with_ratios_not_scene_paths(browser, evaluation):
    legend = browser.legend_html()
    tip = evaluation.pinches["tip"].digits["index"]
    # Each ratio names its measure, grid and tolerance, so a paper ratio is never read as converged.
    assert f"paper <b>{100 * tip.ratio:.2f} %</b> ({tip.detected:,} of {tip.evaluated:,})" in legend
    assert f"paper measure: grid step {STEP_DEG:g}°, eps {EPS['tip']:g} HL" in legend
    thumb = evaluation.pinches["alignment"].digits["thumb"]
    with_ring = int(np.count_nonzero(thumb.by_partner["ring"]))
    assert f"with ring <b>{100 * with_ring / thumb.evaluated:.2f} %" in legend
    assert "converged" not in legend and "±" not in legend
    toggled = [json.loads(html.unescape(a)) for a in re.findall(r'data-paths="([^"]*)"', legend)]
    assert ["/handpinch/hand"] in toggled and ["/handpinch/browser"] in toggled
    assert any(all(p.startswith("/handpinch/detections/tip/index/span_") for p in t) and len(t) > 1 for t in toggled)
    visible_text = re.sub(r'data-paths="[^"]*"', "", legend)
    assert "/handpinch/detections" not in visible_text and "span_0" not in visible_text


def test_animations_replay_after_objects_even_when_recorded_first():
    import meshcat
    import meshcat.animation
    import meshcat.geometry as mg

    recorder = SceneRecorder()
    vis = meshcat.Visualizer(window=recorder)
    vis["/a"].set_object(mg.Sphere(0.1))
    anim = meshcat.animation.Animation()
    with anim.at_frame(vis, 0) as frame:
        frame["/a"].set_transform(np.eye(4))
    vis.set_animation(anim, play=False)
    vis["/z/late"].set_object(mg.Box([1.0, 1.0, 1.0]))  # the tree walk visits the root first
    kinds = [c["type"] for c in decode_commands(static_html(recorder))]
    assert kinds[-1] == "set_animation" and kinds.count("set_object") == 2
    assert recorder.has_animation


def _chromium(url: str, png: Path, netlog: Path) -> np.ndarray:
    from matplotlib.image import imread

    with tempfile.TemporaryDirectory() as profile:
        subprocess.run(
            [CHROMIUM, "--headless", "--no-sandbox", "--disable-gpu", "--use-angle=swiftshader",
             "--enable-unsafe-swiftshader", "--disable-quic", "--no-first-run", "--disable-background-networking",
             "--disable-component-update", "--disable-sync", f"--user-data-dir={profile}",
             "--host-resolver-rules=MAP * ~NOTFOUND", f"--log-net-log={netlog}",
             "--window-size=800,600", "--virtual-time-budget=8000", f"--screenshot={png}", url],
            check=True, capture_output=True, timeout=120,
        )
    return imread(str(png))[..., :3]


def _page_requests(netlog: Path) -> list[str]:
    """http(s) URLs the page asked for (the browser's own background requests have no origin)."""
    log = json.loads(netlog.read_text(encoding="utf-8"))
    start = log["constants"]["logEventTypes"]["URL_REQUEST_START_JOB"]
    params = [e.get("params", {}) for e in log["events"] if e["type"] == start]
    return [p["url"] for p in params if str(p.get("url", "")).startswith(("http://", "https://"))
            and p.get("initiator") != "not an origin"]


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install chromium)")
def test_frames_render_differently_in_headless_chromium_without_network(browser, tmp_path):
    page = browser.save_html(tmp_path / "postures.html").resolve()
    shots = []
    for k in (0, N - 1):
        netlog = tmp_path / f"net{k}.json"
        shots.append(_chromium(f"{page.as_uri()}#frame={k}", tmp_path / f"frame{k}.png", netlog))
        assert _page_requests(netlog) == []  # self-contained: nothing fetched
    for img in shots:
        assert img.std() > 0.05  # not blank
        r, g, b = img[..., 0], img[..., 1], img[..., 2]
        assert ((r > 0.45) & (g < 0.15) & (b > 0.25)).sum() > 20  # the magenta contact spheres are drawn
    scene = (slice(0, 440), slice(330, 800))  # right of the legend, above the caption
    assert np.abs(shots[0][scene] - shots[1][scene]).max(axis=-1).__gt__(0.1).sum() > 500


@pytest.mark.skipif(CHROMIUM is None, reason="chromium is not installed (apt-get install chromium)")
def test_the_network_check_sees_a_page_that_fetches(hand, tmp_path):
    viewer = HandViewer(hand, show_hand=False)
    viewer.note("x")
    page = viewer.static_html().replace("</body>", '<img src="http://example.invalid/x.png"></body>')
    path = tmp_path / "fetching.html"
    path.write_text(page, encoding="utf-8")
    netlog = tmp_path / "net.json"
    _chromium(path.resolve().as_uri(), tmp_path / "f.png", netlog)
    assert _page_requests(netlog) == ["http://example.invalid/x.png"]

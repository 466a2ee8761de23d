"""The hand viewer: what a page holds, and names shown as text."""

from __future__ import annotations

import html
import json

import numpy as np

from handpinch.viz import HandViewer, hand_viewer
from handpinch.viz.layers import PointLayer
from handpinch.viz.pairs import PinchExample
from handpinch.viz.recorder import decode_commands


def test_static_page_holds_the_hand_clouds_and_postures(hand, evaluation, tmp_path):
    viewer = hand_viewer(hand, evaluation, max_points=300)
    page = viewer.save_html(tmp_path / "scene.html").read_text(encoding="utf-8")
    assert "http://" not in page.split("<script>")[0] and "src=\"http" not in page  # nothing to fetch
    paths = json.loads(page.split('id="handpinch-scene-paths">')[1].split("</script>")[0])
    visuals = {p.rsplit("/", 1)[1] for p in paths if p.startswith("/handpinch/hand/visuals/")}
    assert {"palm_0", "index_distal_0", "thumb_distal_0"} <= visuals
    assert {f"/handpinch/reachable/{d}" for d in hand.digits} <= set(paths)
    assert any(p.startswith("/handpinch/detections/tip/index/span_") for p in paths)
    assert any(p.startswith("/handpinch/postures/alignment_") and "/hand/visuals/" in p for p in paths)
    clouds = {c["path"]: c for c in decode_commands(page)
              if c["type"] == "set_object" and c["object"]["object"]["type"] == "Points"}
    thumb = clouds["/handpinch/reachable/thumb"]
    array = thumb["object"]["geometries"][0]["data"]["attributes"]["position"]["array"]
    n_points = len(array.data) // 12  # msgpack typed-array extension: float32 x 3 per point
    assert n_points == 300  # capped
    assert "at most 300 points" in page and "300 drawn" in page


def test_names_in_the_page_are_escaped(hand):
    evil = '<script>alert("x")</script>'
    viewer = HandViewer(hand, max_points=100, show_hand=False)
    points = np.zeros((3, 3))
    viewer.add_layer(PointLayer(f"/handpinch/detections/tip/{evil}/span_0.2", points, (1.0, 0.0, 0.0),
                                f"tip {evil}", 3))
    viewer.add_layer(PointLayer(f"/handpinch/reachable/{evil}", points, (0.0, 1.0, 0.0), evil, 3))
    viewer.examples.append(PinchExample("tip", evil, evil, 0.2, 1, 2, hand.q0, points[0], points[1]))
    viewer.note(f"results are for '{evil}'")
    legend = viewer.legend_html()
    assert "<script" not in legend and html.escape(evil) in legend
    page = viewer.static_html()
    assert "<script>alert" not in page and "alert(" in page  # the names are there, as text
    paths = json.loads(page.split('id="handpinch-scene-paths">')[1].split("</script>")[0])
    assert f"/handpinch/reachable/{evil}" in paths  # the JSON still reads back

"""The viewer: scene content and frames, example postures, static pages, the loopback server."""

from __future__ import annotations

import argparse
import html
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import textwrap
import time
import urllib.request
from dataclasses import replace
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from handpinch import JointGrid, load_hand
from handpinch.cli import main as cli_main
from handpinch.errors import HandpinchError, NotFoundError
from handpinch.kinematics import configuration, sample_digit
from handpinch.results import DigitResult, Evaluation, PinchResult
from handpinch.viz import HandViewer, LocalServer, hand_viewer, pinch_example, subsample
from handpinch.viz.command import MAX_POINTS_ENV, max_points_from
from handpinch.viz.layers import DIGIT_COLOURS, PointLayer, detection_layers, reachable_layers
from handpinch.viz.pairs import PinchExample
from handpinch.viz.recorder import decode_commands
from reference.alignment import detect_alignment_reference
from reference.lateral import detect_lateral_reference
from reference.tip import detect_tip_reference

CHROMIUM = shutil.which("chromium") or shutil.which("chromium-browser")
# Coarse grids and loose tolerances, so that the brute-force twins run in a second and still
# detect something to look at.
STEP_DEG = 30.0
EPS = {"alignment": 2e-3, "tip": 0.02, "lateral": 0.02}
TIP_SPANS = np.array([0.2, 0.4, 0.6])
LATERAL_SPANS = np.array([0.1, 0.2])
LATERAL_SAMPLES = 5


@pytest.fixture(scope="module")
def hand():
    return load_hand("case4")


@pytest.fixture(scope="module")
def evaluation(hand):
    """Alignment, tip and lateral results on coarse grids, computed by the reference loops."""
    grids = {n: JointGrid.for_digit(d, step_deg=STEP_DEG) for n, d in hand.digits.items()}
    s = {n: sample_digit(hand, n, g) for n, g in grids.items()}
    fingers = list(hand.fingers)
    pinches = {}
    al = detect_alignment_reference(s["thumb"].distal, s["thumb"].tip,
                                    {f: (s[f].distal, s[f].tip) for f in fingers}, eps=EPS["alignment"])
    digits = {"thumb": DigitResult("thumb", grids["thumb"], al.reference_mask, grids["thumb"].size,
                                   dict(al.reference_masks))}
    for f in fingers:
        digits[f] = DigitResult(f, grids[f], al.partner_masks[f], grids[f].size, {"thumb": al.partner_masks[f]})
    pinches["alignment"] = PinchResult("alignment", {"eps": EPS["alignment"], "overlap": "open"}, digits)

    tip = detect_tip_reference(s["thumb"].distal, s["thumb"].tip, {f: (s[f].distal, s[f].tip) for f in fingers},
                               spans=TIP_SPANS, eps=EPS["tip"])
    thumb_by_span = np.logical_or.reduce([tip.thumb[f] for f in fingers])
    digits = {"thumb": DigitResult("thumb", grids["thumb"], thumb_by_span.any(axis=0), grids["thumb"].size,
                                   {f: tip.thumb[f].any(axis=0) for f in fingers}, by_span=thumb_by_span)}
    for f in fingers:
        digits[f] = DigitResult(f, grids[f], tip.finger[f].any(axis=0), grids[f].size,
                                {"thumb": tip.finger[f].any(axis=0)}, by_span=tip.finger[f])
    pinches["tip"] = PinchResult("tip", {"eps_hl": EPS["tip"]}, digits, spans=TIP_SPANS)

    lat = detect_lateral_reference(s["thumb"].distal, s["thumb"].tip, s["index"].phalanx_points(),
                                   spans=LATERAL_SPANS, eps=EPS["lateral"], samples=LATERAL_SAMPLES)
    th, ix = lat.thumb, lat.index
    digits = {
        "thumb": DigitResult("thumb", grids["thumb"], th.any(axis=(0, 1)), grids["thumb"].size,
                             by_span=th.any(axis=1), by_segment=th.any(axis=0)),
        "index": DigitResult("index", grids["index"], ix.any(axis=(0, 1)), grids["index"].size,
                             by_span=ix.any(axis=1), by_segment=ix.any(axis=0)),
    }
    pinches["lateral"] = PinchResult("lateral", {"eps_hl": EPS["lateral"], "samples": LATERAL_SAMPLES},
                                     digits, spans=LATERAL_SPANS)
    info = {"digits": {n: {"joints": list(g.joints), "samples": g.size} for n, g in grids.items()}}
    return Evaluation(hand.name, info, {"resolution": None, "step_deg": STEP_DEG}, pinches)


# --------------------------------------------------------------------------- point layers


def test_subsample_caps_without_repeats_and_is_reproducible():
    pts = np.arange(3000.0).reshape(1000, 3)
    a, b = subsample(pts, 100), subsample(pts, 100)
    assert a.shape == (100, 3) and np.array_equal(a, b)
    assert len(np.unique(a[:, 0])) == 100
    assert subsample(pts, 5000) is pts
    with pytest.raises(ValueError):
        subsample(pts, 0)


def test_reachable_clouds_are_fingertips_in_the_world_frame(hand):
    # A hand frame that is not the world frame: the clouds must still sit on Pinocchio's tips.
    rot = pin.utils.rpyToMatrix(0.3, -0.5, 1.1)
    placement = np.eye(4)
    placement[:3, :3], placement[:3, 3] = rot, [0.2, -0.1, 0.4]
    moved = replace(hand, world_from_hand=placement)
    grid = JointGrid.for_digit(moved.digit("index"), step_deg=STEP_DEG)
    (layer,) = [x for x in reachable_layers(moved, {"index": grid}, max_points=10**6) if x.path.endswith("/index")]
    assert layer.path == "/handpinch/reachable/index" and layer.total == grid.size == layer.shown
    data = moved.model.createData()
    for i in (0, grid.size // 3, grid.size - 1):
        q = configuration(moved, "index", grid.angles(i))
        pin.framesForwardKinematics(moved.model, data, q)
        np.testing.assert_allclose(layer.points_world[i], data.oMf[moved.frame_id("index_tip")].translation,
                                   atol=1e-9)
    capped = reachable_layers(moved, {"index": grid}, max_points=50)
    assert all(x.shown <= 50 for x in capped) and any(x.total > x.shown for x in capped)


def test_detection_layers_one_path_per_pinch_digit_and_span(hand, evaluation):
    layers = {x.path: x for x in detection_layers(hand, evaluation, visible={"tip": True})}
    tip = evaluation.pinches["tip"]
    for f in hand.fingers:
        for s, span in enumerate(TIP_SPANS):
            count = int(tip.digits[f].by_span[s].sum())
            path = f"/handpinch/detections/tip/{f}/span_{span:g}"
            assert (layers[path].total if count else 0) == count
            if count:
                assert layers[path].visible
    al = evaluation.pinches["alignment"]
    for f in hand.fingers:
        assert layers[f"/handpinch/detections/alignment/{f}/all"].total == al.digits[f].detected
        assert layers[f"/handpinch/detections/alignment/{f}/all"].colour == DIGIT_COLOURS[f]
        with_f = layers.get(f"/handpinch/detections/alignment/thumb/with_{f}")
        assert (with_f.total if with_f else 0) == int(al.digits["thumb"].by_partner[f].sum())
        assert not layers[f"/handpinch/detections/alignment/{f}/all"].visible
    assert any(p.startswith("/handpinch/detections/lateral/index/span_") for p in layers)
    # Distinct colours: per finger for alignment, per span for tip.
    assert len({DIGIT_COLOURS[f] for f in hand.digits}) == len(hand.digits)
    span_colours = {x.colour for p, x in layers.items() if p.startswith("/handpinch/detections/tip/index/")}
    assert len(span_colours) == len([p for p in layers if p.startswith("/handpinch/detections/tip/index/")])


def test_results_of_another_hand_are_refused(evaluation):
    other = load_hand("case1")  # 3-DoF fingers: the grids do not fit
    with pytest.raises(HandpinchError, match="another hand"):
        detection_layers(other, evaluation)


# --------------------------------------------------------------------------- example postures


def _posed_tips(hand, example):
    data = hand.model.createData()
    pin.framesForwardKinematics(hand.model, data, example.q)
    inv = np.linalg.inv(hand.world_from_hand)
    out = {}
    for digit in (example.reference, example.partner):
        p = data.oMf[hand.frame_id(hand.digit(digit).tip)].translation
        out[digit] = inv[:3, :3] @ p + inv[:3, 3]
    return out


def test_alignment_example_is_an_aligned_pair(hand, evaluation):
    ex = pinch_example(hand, evaluation, "alignment", "middle")
    r = evaluation.pinches["alignment"]
    ts = sample_digit(hand, "thumb", r.digits["thumb"].grid)
    ms = sample_digit(hand, "middle", r.digits["middle"].grid)
    t, j = ex.reference_index, ex.partner_index
    single = detect_alignment_reference(ts.distal[[t]], ts.tip[[t]], {"middle": (ms.distal[[j]], ms.tip[[j]])},
                                        eps=EPS["alignment"])
    assert single.reference_mask[0] and single.partner_masks["middle"][0]
    tips = _posed_tips(hand, ex)  # q poses both digits
    np.testing.assert_allclose(tips["thumb"], ex.reference_tip_hand, atol=1e-9)
    np.testing.assert_allclose(tips["middle"], ex.partner_tip_hand, atol=1e-9)


def test_tip_example_is_a_pair_at_the_span(hand, evaluation):
    r = evaluation.pinches["tip"]
    finger = next(f for f in hand.fingers if r.digits[f].by_span[1].any())
    ex = pinch_example(hand, evaluation, "tip", finger, float(TIP_SPANS[1]))
    assert ex.span_hl == pytest.approx(TIP_SPANS[1]) and ex.name == f"tip_{finger}_span_{TIP_SPANS[1]:g}"
    tips = _posed_tips(hand, ex)
    assert abs(np.linalg.norm(tips["thumb"] - tips[finger]) - TIP_SPANS[1]) < EPS["tip"]
    ts = sample_digit(hand, "thumb", r.digits["thumb"].grid)
    fs = sample_digit(hand, finger, r.digits[finger].grid)
    t, j = ex.reference_index, ex.partner_index
    single = detect_tip_reference(ts.distal[[t]], ts.tip[[t]], {finger: (fs.distal[[j]], fs.tip[[j]])},
                                  spans=TIP_SPANS[1:2], eps=EPS["tip"])
    assert single.thumb[finger][0, 0] and single.finger[finger][0, 0]


def test_lateral_example_is_a_pair_at_the_span(hand, evaluation):
    r = evaluation.pinches["lateral"]
    s = int(np.argmax(r.digits["index"].by_span.sum(axis=1)))
    ex = pinch_example(hand, evaluation, "lateral", "index")  # default span: the most detections
    assert ex.span_hl == pytest.approx(LATERAL_SPANS[s])
    ts = sample_digit(hand, "thumb", r.digits["thumb"].grid)
    ix = sample_digit(hand, "index", r.digits["index"].grid)
    t, j = ex.reference_index, ex.partner_index
    single = detect_lateral_reference(ts.distal[[t]], ts.tip[[t]], ix.phalanx_points()[[j]],
                                      spans=LATERAL_SPANS[s:s + 1], eps=EPS["lateral"], samples=LATERAL_SAMPLES)
    assert single.thumb.any() and single.index.any()


def test_example_errors_name_the_valid_choices(hand, evaluation):
    with pytest.raises(NotFoundError, match="index, little, middle, ring"):
        pinch_example(hand, evaluation, "tip", "pinky")
    with pytest.raises(NotFoundError, match="0.2, 0.4, 0.6"):
        pinch_example(hand, evaluation, "tip", "index", 0.33)
    with pytest.raises(NotFoundError, match="no_thumb"):
        pinch_example(hand, evaluation, "no_thumb")


# --------------------------------------------------------------------------- static pages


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
    assert "at most 300 points" in page and "300 of " in page


def test_view_command_writes_a_page_and_rejects_bad_input(hand, evaluation, tmp_path, capsys):
    results = tmp_path / "results.npz"
    evaluation.save(results)
    out = tmp_path / "sub" / "case4.html"
    assert cli_main(["view", "case4", "--results", str(results), "--static", str(out)]) == 0
    assert out.stat().st_size > 500_000 and "/handpinch/postures/" in out.read_text(encoding="utf-8")
    assert "at most 20,000 per cloud" in capsys.readouterr().err
    assert cli_main(["view", "case4", "--results", str(tmp_path / "missing.npz"), "--static", str(out)]) == 2
    assert "missing.npz" in capsys.readouterr().err
    assert cli_main(["view", "case1", "--results", str(results), "--static", str(out)]) == 2
    err = capsys.readouterr().err  # from Evaluation.check_hand where it exists, else the viewer
    assert "another hand" in err or "case4" in err
    assert cli_main(["view", "case4", "--static", str(tmp_path)]) == 2
    assert cli_main(["view", "case4", "--max-points", "0", "--static", str(out)]) == 2
    assert "--max-points" in capsys.readouterr().err


def test_view_command_asks_the_results_to_check_the_hand(evaluation, tmp_path, monkeypatch):
    results = tmp_path / "results.npz"
    evaluation.save(results)
    checked = []

    def check_hand(self, hand):
        checked.append(hand.name)
        raise HandpinchError(f"results are for {self.hand}, not {hand.name}")

    monkeypatch.setattr(Evaluation, "check_hand", check_hand, raising=False)
    assert cli_main(["view", "case4", "--results", str(results), "--static", str(tmp_path / "x.html")]) == 2
    assert checked == ["case4"] and not (tmp_path / "x.html").exists()


def test_point_cap_from_the_flag_then_the_environment_then_the_default(monkeypatch):
    monkeypatch.delenv(MAX_POINTS_ENV, raising=False)
    assert max_points_from(argparse.Namespace(max_points=None)) == 20_000
    assert max_points_from(argparse.Namespace()) == 20_000
    monkeypatch.setenv(MAX_POINTS_ENV, "1234")
    assert max_points_from(argparse.Namespace(max_points=None)) == 1234
    assert max_points_from(argparse.Namespace(max_points=77)) == 77  # the flag wins
    assert max_points_from(argparse.Namespace(max_points=1)) == 1
    for bad in (0, -5):
        with pytest.raises(HandpinchError, match="--max-points"):
            max_points_from(argparse.Namespace(max_points=bad))
    for bad in ("0", "-3", "many", "1.5"):
        monkeypatch.setenv(MAX_POINTS_ENV, bad)
        with pytest.raises(HandpinchError, match=MAX_POINTS_ENV):
            max_points_from(argparse.Namespace(max_points=None))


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


# --------------------------------------------------------------------------- live server


def _listening(pid: int) -> list[tuple[str, int]]:
    """(local address, port) of the TCP sockets process ``pid`` listens on."""
    inodes = set()
    for fd in os.listdir(f"/proc/{pid}/fd"):
        try:
            link = os.readlink(f"/proc/{pid}/fd/{fd}")
        except OSError:
            continue
        if link.startswith("socket:["):
            inodes.add(link[8:-1])
    out = []
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table, encoding="ascii") as fh:
            for line in fh.readlines()[1:]:
                cols = line.split()
                if cols[3] == "0A" and cols[9] in inodes:  # 0A: LISTEN
                    addr, port = cols[1].split(":")
                    out.append((addr, int(port, 16)))
    return out


def _port_listening(port: int) -> bool:
    for table in ("/proc/net/tcp", "/proc/net/tcp6"):
        with open(table, encoding="ascii") as fh:
            for line in fh.readlines()[1:]:
                cols = line.split()
                if cols[3] == "0A" and int(cols[1].split(":")[1], 16) == port:
                    return True
    return False


def _gone(pid: int, timeout: float = 5.0) -> bool:
    end = time.monotonic() + timeout
    while time.monotonic() < end:
        try:
            with open(f"/proc/{pid}/stat", encoding="ascii") as fh:
                if fh.read().split(")")[1].split()[0] == "Z":
                    return True
        except FileNotFoundError:
            return True
        time.sleep(0.05)
    return False


def test_live_server_listens_on_loopback_only_and_stops_on_close(hand, capfd):
    viewer = HandViewer(hand, max_points=500)
    viewer.add_reachable()
    url = viewer.serve(0)
    assert "You can open the visualizer" not in capfd.readouterr().out  # the caller prints the URL
    pid = viewer.server.pid
    try:
        sockets = _listening(pid)
        assert len(sockets) == 2  # HTTP/WebSocket and ZMQ
        assert all(addr == "0100007F" for addr, _ in sockets), sockets  # 127.0.0.1, nothing else
        assert url.startswith("http://127.0.0.1:")
        assert urllib.request.urlopen(url, timeout=10).status == 200
        viewer.add_layer(viewer.layers[0])  # later commands still reach the server
    finally:
        viewer.close()
    assert _gone(pid)
    assert not any(_port_listening(port) for _, port in sockets)


@pytest.mark.parametrize("sig", [signal.SIGTERM, signal.SIGKILL])
def test_server_does_not_outlive_its_process(sig, tmp_path):
    script = textwrap.dedent("""
        import time
        from handpinch.viz import LocalServer
        server = LocalServer()
        print(server.pid, server.web_url, flush=True)
        time.sleep(60)
    """)
    proc = subprocess.Popen([sys.executable, "-c", script], stdout=subprocess.PIPE, text=True)
    try:
        pid_text, url = proc.stdout.readline().split()
        child = int(pid_text)
        port = int(url.rsplit(":", 1)[1].split("/")[0])
        assert _port_listening(port)
        proc.send_signal(sig)
        proc.wait(timeout=10)
        # SIGTERM runs the handler; SIGKILL runs nothing, and the child notices it was orphaned.
        assert _gone(child, timeout=5.0)
        assert not _port_listening(port)
    finally:
        proc.kill()
        proc.wait()


def test_bad_port_is_bad_input():
    with pytest.raises(HandpinchError, match="port"):
        LocalServer(70000)

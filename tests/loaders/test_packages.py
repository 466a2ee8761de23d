"""ROS description packages load with no ROS: ``$(find PKG)``, ``package://`` and the search."""

from __future__ import annotations

import importlib.util
import os
import shutil
import subprocess
import sys
import threading
import warnings
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import pytest
import xacro
from xacro import substitution_args

from handpinch.build import render_xacro
from handpinch.errors import ModelError
from handpinch.load import load_hand
from handpinch.loaders import open_model, resolve_mesh
from handpinch.loaders.packages import PackageIndex, find_package

HERE = Path(__file__).resolve().parent
WS = HERE.parent / "models" / "ros_ws"
PKG = WS / "src" / "tiny_hand_description"
XACRO = PKG / "urdf" / "tiny_hand.urdf.xacro"
TIP = PKG / "meshes" / "tip.stl"
SRC = HERE.parents[1] / "src"
MESH_URI = "package://tiny_hand_description/meshes/tip.stl"
XACRO_NS = 'xmlns:xacro="http://www.ros.org/wiki/xacro"'


@pytest.fixture(autouse=True)
def _no_ros_environment(monkeypatch):
    """A developer's sourced ROS workspace must not decide these tests."""
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)


def _wrapper(folder: Path, package: str = "tiny_hand_description") -> Path:
    """A xacro outside any package that pulls the hand in through ``$(find)``."""
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "wrapped.urdf.xacro"
    path.write_text(f'<robot name="wrapped" {XACRO_NS}>\n'
                    f'  <xacro:include filename="$(find {package})/urdf/tiny_hand.urdf.xacro"/>\n'
                    "</robot>\n")
    return path


def _stl_vertices(path: Path) -> np.ndarray:
    rows = [line.split()[1:] for line in path.read_text().splitlines() if line.strip().startswith("vertex")]
    return np.array(rows, dtype=float)


def _handpinch(*args: str, cwd: Path, env: dict | None = None) -> subprocess.CompletedProcess:
    clean = {k: v for k, v in os.environ.items() if k not in ("ROS_PACKAGE_PATH", "AMENT_PREFIX_PATH")}
    run_env = {**clean, **(env or {}), "PYTHONPATH": str(SRC)}
    code = "import sys; from handpinch.cli import main; sys.exit(main(sys.argv[1:]))"
    return subprocess.run([sys.executable, "-c", code, *args], cwd=cwd, env=run_env,
                          capture_output=True, text=True, timeout=300)


def _assert_tiny_hand(hand) -> None:
    assert list(hand.digits) == ["thumb", "index", "middle"]
    assert hand.digit("index").joints == ("index_j1", "index_j2", "index_j3")
    assert hand.digit("index").tip == "index_tip"


# --------------------------------------------------------------------------- loading


def test_no_ros_is_installed():
    present = [m for m in ("ament_index_python", "rospkg") if importlib.util.find_spec(m)]
    if present:
        pytest.skip(f"ROS Python modules installed: {present}")
    assert importlib.util.find_spec("ament_index_python") is None


def test_loads_with_package_dir_and_the_mesh_gives_the_thumb_tip():
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # a missing mesh would warn and fall back
        hand = load_hand(XACRO, package_dirs=[str(WS)])
    _assert_tiny_hand(hand)
    # The thumb has no tip link: its tip is the far end of tip.stl along the last phalanx
    # (local z of the distal link), so it only lands there if the package:// mesh resolved.
    frame = hand.model.frames[hand.model.getFrameId("thumb_tip")]
    assert hand.model.names[frame.parentJoint] == "thumb_j3"
    apex = _stl_vertices(TIP)[:, 2].max()
    np.testing.assert_allclose(frame.placement.translation, [0, 0, apex], atol=1e-9)


def test_mesh_resolves_to_the_package_file():
    mf = open_model(XACRO, (str(WS),))
    assert resolve_mesh(mf, MESH_URI, mf.folder) == TIP.resolve()
    assert resolve_mesh(mf, "package://tiny_hand_description/meshes/none.stl", mf.folder) is None
    assert mf.packages.found["tiny_hand_description"] == PKG


def test_xacro_arg_default_and_override():
    default = next(a.get("default") for a in ET.parse(XACRO).getroot()
                   if a.tag.endswith("arg") and a.get("name") == "finger_length")
    for value in (None, "0.055"):
        args = {"finger_length": value} if value else None
        hand = load_hand(XACRO, package_dirs=[str(WS)], xacro_args=args)
        placement = hand.model.jointPlacements[hand.model.getJointId("index_j3")]
        assert placement.translation[2] == pytest.approx(float(value or default))


def test_model_inside_its_package_needs_no_flag():
    _assert_tiny_hand(load_hand(XACRO))


def test_cli_info_with_package_dir():
    out = _handpinch("info", str(XACRO), "--package-dir", str(WS), cwd=HERE)
    assert out.returncode == 0, out.stderr
    assert "thumb" in out.stdout and "index_tip" in out.stdout


def test_ros_package_path(tmp_path, monkeypatch):
    wrapper = _wrapper(tmp_path / "elsewhere")
    with pytest.raises(ModelError, match="package 'tiny_hand_description' not found"):
        load_hand(wrapper)
    monkeypatch.setenv("ROS_PACKAGE_PATH", os.pathsep.join([str(tmp_path / "none"), str(WS / "src")]))
    _assert_tiny_hand(load_hand(wrapper))
    mf = open_model(wrapper)
    assert resolve_mesh(mf, MESH_URI, mf.folder) == TIP.resolve()


def test_ament_prefix_path(tmp_path, monkeypatch):
    share = tmp_path / "install" / "share"
    shutil.copytree(PKG, share / "tiny_hand_description")
    monkeypatch.setenv("AMENT_PREFIX_PATH", os.pathsep.join([str(tmp_path / "opt"), str(share.parent)]))
    wrapper = _wrapper(tmp_path / "elsewhere")
    _assert_tiny_hand(load_hand(wrapper))
    mf = open_model(wrapper)
    copied = (share / "tiny_hand_description" / "meshes" / "tip.stl").resolve()
    assert resolve_mesh(mf, MESH_URI, mf.folder) == copied


def test_package_dir_comes_before_the_environment(tmp_path, monkeypatch):
    share = tmp_path / "install" / "share"
    shutil.copytree(PKG, share / "tiny_hand_description")
    monkeypatch.setenv("AMENT_PREFIX_PATH", str(share.parent))
    assert find_package("tiny_hand_description", [WS]) == PKG
    assert find_package("tiny_hand_description") == share / "tiny_hand_description"


def test_missing_package_is_one_line_naming_it_and_the_folders(tmp_path):
    wrapper = _wrapper(tmp_path / "model", package="no_such_description")
    with pytest.raises(ModelError) as err:
        load_hand(wrapper, package_dirs=[str(WS)])
    assert err.value.path == str(wrapper)
    out = _handpinch("info", str(wrapper), "--package-dir", str(WS), cwd=tmp_path)
    assert out.returncode == 2 and "Traceback" not in out.stderr
    lines = out.stderr.strip().splitlines()
    assert len(lines) == 1
    assert "package 'no_such_description' not found; searched:" in lines[0]
    assert str(WS) in lines[0] and str(wrapper.parent) in lines[0]


def test_missing_package_message_is_shortened(tmp_path):
    dirs = [tmp_path / f"d{i}" for i in range(9)]
    with pytest.raises(ModelError) as err:
        find_package("absent", dirs)
    message = str(err.value)
    assert "\n" not in message and f"and {len(dirs) - 5} more" in message  # the first 5 shown
    assert str(dirs[0]) in message and "(no such folder)" in message and str(dirs[8]) not in message


# --------------------------------------------------------------------------- search rules


def _package(folder: Path, name: str | None) -> Path:
    folder.mkdir(parents=True)
    if name is not None:
        (folder / "package.xml").write_text(f'<?xml version="1.0"?>\n<package format="3"><name>{name}</name>'
                                            "</package>\n")
    return folder


def test_package_xml_name_wins_over_folder_name(tmp_path):
    renamed = _package(tmp_path / "a" / "checkout", "real_name")
    other = _package(tmp_path / "b" / "real_name", "something_else")  # named so, but is another package
    plain = _package(tmp_path / "c" / "plain_folder", None)
    index = PackageIndex([tmp_path])
    assert index.lookup("real_name") == renamed
    assert index.lookup("something_else") == other
    assert index.lookup("plain_folder") == plain
    assert index.lookup("checkout") == renamed  # no manifest says so: the folder name decides


def test_depth_is_bounded(tmp_path):
    deep = _package(tmp_path / "a" / "b" / "c" / "at_four", "at_four")
    _package(tmp_path / "a" / "b" / "c" / "d" / "at_five", "at_five")
    assert PackageIndex([tmp_path]).lookup("at_four") == deep
    assert PackageIndex([tmp_path]).lookup("at_five") is None
    assert PackageIndex([tmp_path], max_depth=5).lookup("at_five") is not None
    assert PackageIndex([tmp_path], max_depth=3).lookup("at_four") is None


def test_entries_are_bounded_and_the_message_says_so(tmp_path):
    for i in range(40):
        (tmp_path / f"file{i:02d}.txt").write_text("")
    _package(tmp_path / "zz" / "late", "late")
    assert PackageIndex([tmp_path]).lookup("late") is not None
    small = PackageIndex([tmp_path], max_entries=30)
    with pytest.raises(ModelError, match=r"stopped after 30 entries"):
        small.find("late")


def test_hidden_ignored_and_nested_folders_are_skipped(tmp_path):
    _package(tmp_path / ".git" / "hidden_pkg", "hidden_pkg")
    _package(tmp_path / "ignored" / "ignored_pkg", "ignored_pkg")
    (tmp_path / "ignored" / "COLCON_IGNORE").write_text("")
    outer = _package(tmp_path / "outer", "outer")
    _package(outer / "inner", "inner")  # packages do not nest
    index = PackageIndex([tmp_path])
    assert index.lookup("hidden_pkg") is None and index.lookup("ignored_pkg") is None
    assert index.lookup("outer") == outer and index.lookup("inner") is None


def test_symlink_loop_terminates(tmp_path):
    (tmp_path / "a").mkdir()
    (tmp_path / "a" / "loop").symlink_to(tmp_path, target_is_directory=True)
    assert PackageIndex([tmp_path], max_depth=50).lookup("absent") is None


def test_unsafe_package_xml_does_not_name_a_package(tmp_path):
    folder = tmp_path / "pkg_folder"
    folder.mkdir()
    (folder / "package.xml").write_text('<?xml version="1.0"?>\n<!DOCTYPE p [<!ENTITY n "evil">]>\n'
                                        "<package><name>&n;</name></package>\n")
    index = PackageIndex([tmp_path])
    assert index.lookup("evil") is None
    assert index.lookup("pkg_folder") == folder  # still found by its folder name


def test_enclosing_package_needs_a_package_xml(tmp_path):
    model = tmp_path / "home" / "user" / "pkg" / "urdf" / "hand.urdf"
    model.parent.mkdir(parents=True)
    assert PackageIndex(model=model).lookup("home") is None  # a folder name above is not enough
    assert PackageIndex(model=model).lookup("pkg") is None
    (model.parents[1] / "package.xml").write_text("<package><name>other_name</name></package>")
    assert PackageIndex(model=model).lookup("pkg") == model.parents[1]
    assert PackageIndex(model=model).lookup("other_name") == model.parents[1]


# --------------------------------------------------------------------------- includes


def _xacro(folder: Path, body: str) -> Path:
    folder.mkdir(parents=True, exist_ok=True)
    path = folder / "hand.urdf.xacro"
    path.write_text(f'<?xml version="1.0"?>\n<robot name="r" {XACRO_NS}>\n{body}\n  <link name="base"/>\n</robot>\n')
    return path


@pytest.mark.parametrize("include", [
    "../../../../../../../../../../etc/passwd",
    "$(find tiny_hand_description)/../../../../../../../../../etc/passwd",
    "/etc/hostname",
])
def test_include_outside_allowed_folders_is_refused(tmp_path, include):
    path = _xacro(tmp_path / "model", f'  <xacro:include filename="{include}"/>')
    with pytest.raises(ModelError, match="outside the model folder") as err:
        render_xacro(path, package_dirs=[WS])
    assert "\n" not in str(err.value)


def test_include_through_symlink_out_of_the_folder_is_refused(tmp_path):
    outside = _xacro(tmp_path / "outside", "")
    model = tmp_path / "model"
    model.mkdir()
    (model / "part.xacro").symlink_to(outside)
    path = _xacro(model, '  <xacro:include filename="part.xacro"/>')
    with pytest.raises(ModelError, match="outside the model folder"):
        render_xacro(path)


def test_yaml_outside_allowed_folders_is_refused(tmp_path):
    (tmp_path / "secret.yaml").write_text("key: 1\n")
    body = ('  <xacro:property name="p" value="${xacro.load_yaml(\'../secret.yaml\')}"/>\n'
            '  <link name="l${p.key}"/>')
    render_xacro(_xacro(tmp_path, body.replace("../", "")))  # inside the folder: read
    with pytest.raises(ModelError, match="outside the model folder"):
        render_xacro(_xacro(tmp_path / "model", body))


def test_included_file_with_entities_is_refused(tmp_path):
    model = tmp_path / "model"
    model.mkdir()
    (model / "part.xacro").write_text('<?xml version="1.0"?>\n<!DOCTYPE r [<!ENTITY a "aaaa">]>\n'
                                      f"<robot {XACRO_NS}>&a;</robot>\n")
    path = _xacro(model, '  <xacro:include filename="part.xacro"/>')
    with pytest.raises(ModelError, match="DOCTYPE/ENTITY") as err:
        render_xacro(path)
    assert err.value.path.endswith("part.xacro")


def test_xacro_is_restored_after_success_and_failure(tmp_path):
    originals = (substitution_args._eval_find, xacro.abs_filename_spec, xacro.parse)
    render_xacro(XACRO, package_dirs=[WS])
    with pytest.raises(ModelError):
        render_xacro(_wrapper(tmp_path, package="absent_description"))
    assert (substitution_args._eval_find, xacro.abs_filename_spec, xacro.parse) == originals


def test_concurrent_expansions_do_not_mix(tmp_path):
    other = _xacro(tmp_path / "model", "")
    expected = {XACRO: render_xacro(XACRO, package_dirs=[WS]), other: render_xacro(other)}
    results: list[bool] = []

    def work(path: Path) -> None:
        for _ in range(3):
            results.append(render_xacro(path, package_dirs=[WS]) == expected[path])

    threads = [threading.Thread(target=work, args=(p,)) for p in (XACRO, other, XACRO, other)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert len(results) == 12 and all(results)

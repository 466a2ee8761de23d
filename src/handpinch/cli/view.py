"""``handpinch view``: the viewer from the command line.

``handpinch view HAND [--results FILE.npz] [--static FILE.html] [--port N]`` loads the hand,
draws its reachable fingertip clouds and, with ``--results``, the detections of every pinch
type and one example posture per type (hidden until its checkbox is ticked). ``--static``
writes a self-contained page and exits; otherwise the scene is served on 127.0.0.1 until
Ctrl-C, and the server process is stopped on the way out.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from pathlib import Path

from .._optional import require
from ..errors import OptionError
from ..results_io import load_results
from .common import check_output_file, load_from_args, xacro_args

#: Environment variable giving the per-cloud cap when ``--max-points`` is not given.
MAX_POINTS_ENV = "HANDPINCH_VIEW_MAX_POINTS"
#: The per-cloud cap when neither the flag nor the environment gives one (viz.DEFAULT_MAX_POINTS;
#: repeated here so that reading options needs no viewer installed).
DEFAULT_MAX_POINTS = 20_000


def max_points_from(args: argparse.Namespace) -> int:
    """The per-cloud cap: ``--max-points`` if given, else ``$HANDPINCH_VIEW_MAX_POINTS``, else 20,000.

    Raises
    ------
    OptionError
        The value is not a whole number, or is less than 1; the option is the flag or the
        environment variable the value came from.
    """
    value = getattr(args, "max_points", None)
    where = "--max-points"
    if value is None:
        value, where = os.environ.get(MAX_POINTS_ENV), MAX_POINTS_ENV
    if value is None or (isinstance(value, str) and not value.strip()):
        return DEFAULT_MAX_POINTS
    try:
        cap = int(value)
    except (TypeError, ValueError):
        raise OptionError(where, f"expected a whole number of at least 1, got {value!r}") from None
    if cap < 1:
        raise OptionError(where, f"the point cap must be at least 1, got {cap}")
    return cap


def _check_options(args: argparse.Namespace) -> tuple[Path | None, Path | None, int]:
    static = check_output_file("--static", args.static)
    results = Path(args.results) if args.results else None
    if results is not None and not results.is_file():
        raise OptionError("--results", f"{results}: no such file (write one with 'handpinch evaluate --out DIR')")
    if not 0 <= args.port < 65536:
        raise OptionError("--port", f"must be in 0..65535, got {args.port}")
    return static, results, max_points_from(args)


def run(args: argparse.Namespace) -> int:
    """Build the scene from the parsed arguments, then write it (``--static``) or serve it."""
    static, results_path, cap = _check_options(args)
    require("meshcat", "viz")
    from ..viz import hand_viewer

    results = load_results(results_path) if results_path is not None else None
    hand = load_from_args(args)
    if results is not None:
        # Results that know how to check their hand say so; the viewer also compares the joint
        # names of every digit it draws (layers.TipCache).
        check_hand = getattr(results, "check_hand", None)
        if callable(check_hand):
            check_hand(hand)
    viewer = hand_viewer(hand, results, max_points=cap, xacro_args=xacro_args(args.xacro_arg or []))
    shown = sum(x.shown for x in viewer.layers)
    print(f"{hand.name}: {len(viewer.layers)} point clouds, {shown:,} points "
          f"(at most {cap:,} per cloud), {len(viewer.examples)} example postures", file=sys.stderr)
    if static is not None:
        viewer.save_html(static)
        print(f"wrote {static} ({static.stat().st_size / 2**20:.1f} MB)", file=sys.stderr)
        return 0
    with viewer:
        url = viewer.serve(args.port)
        print(f"viewer at {url}  (listening on 127.0.0.1 only; Ctrl-C to stop)", flush=True)
        while viewer.server is not None and viewer.server.running:
            time.sleep(0.5)
    print("handpinch: error: the viewer server stopped unexpectedly", file=sys.stderr)
    return 1

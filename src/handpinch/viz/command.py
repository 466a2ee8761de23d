"""``handpinch view``: the viewer from the command line.

``handpinch view HAND [--results FILE.npz] [--static FILE.html] [--port N]`` loads the hand,
draws its reachable fingertip clouds and, with ``--results``, the detections of every pinch
type and one example posture per type (hidden until its checkbox is ticked). ``--static``
writes a self-contained page and exits; otherwise the scene is served on 127.0.0.1 until
Ctrl-C, and the server process is stopped on the way out.
"""

from __future__ import annotations

import os
import sys
import time
from pathlib import Path

from ..errors import HandpinchError
from .layers import DEFAULT_MAX_POINTS

#: Environment variable giving the per-cloud cap when ``--max-points`` is not given.
MAX_POINTS_ENV = "HANDPINCH_VIEW_MAX_POINTS"


def max_points_from(args) -> int:
    """The per-cloud cap: ``--max-points`` if given, else ``$HANDPINCH_VIEW_MAX_POINTS``, else 20,000.

    Raises
    ------
    HandpinchError
        The value is not a whole number, or is less than 1.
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
        raise HandpinchError(f"{where} {value!r}: expected a whole number of at least 1") from None
    if cap < 1:
        raise HandpinchError(f"{where} {cap}: the point cap must be at least 1")
    return cap


def run_view_command(args) -> int:
    """Build the scene from the parsed arguments, then write it (``--static``) or serve it."""
    from ..cli import _xacro_args, load_from_args
    from ..results import Evaluation
    from .viewer import hand_viewer

    static = Path(args.static) if args.static else None
    if static is not None and static.is_dir():
        raise HandpinchError(f"--static {static}: is a folder; give a file name such as scene.html")
    results = None
    if args.results:
        path = Path(args.results)
        if not path.is_file():
            raise HandpinchError(f"--results {path}: no such file (write one with 'handpinch evaluate --out DIR')")
        results = Evaluation.load(path)
    hand = load_from_args(args)
    if results is not None:
        # Results that know how to check their hand say so; the viewer also compares the joint
        # names of every digit it draws (layers.TipCache).
        check_hand = getattr(results, "check_hand", None)
        if callable(check_hand):
            check_hand(hand)
    cap = max_points_from(args)
    viewer = hand_viewer(hand, results, max_points=cap, xacro_args=_xacro_args(args.xacro_arg or []))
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

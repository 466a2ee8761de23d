"""The ``handpinch`` command: build, info, evaluate, reproduce, view.

Exit codes: 0 ok, 2 bad input (the message names the file, link or joint at fault), 1 a bug.
"""

from __future__ import annotations

import argparse
import json
import sys
import warnings
from collections.abc import Sequence

from .errors import HandpinchError
from .grid import RESOLUTIONS, JointGrid


def _add_hand_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("hand", help="case1..case4 (the paper's hands) or a path to a .urdf, .xacro or MJCF .xml")
    p.add_argument("--spec", metavar="FILE", help="hand spec (YAML) overriding digit detection")
    p.add_argument("--root", metavar="LINK", help="cut the hand out of a larger robot at this link")
    p.add_argument("--package-dir", metavar="DIR", action="append", default=[],
                   help="folder where package:// mesh paths resolve (repeatable)")
    p.add_argument("--xacro-arg", metavar="NAME:=VALUE", action="append", default=[],
                   help="argument for a .xacro model (repeatable)")


def _add_grid_arguments(p: argparse.ArgumentParser) -> None:
    p.add_argument("--res", choices=RESOLUTIONS, default="res1", help="paper resolution preset (default res1)")
    p.add_argument("--step", type=float, metavar="DEG", help="grid step in degrees (overrides --res)")


def parser() -> argparse.ArgumentParser:
    """The argument parser (exposed for the docs and tests)."""
    top = argparse.ArgumentParser(
        prog="handpinch",
        description="Screen which pinch grasps a robotic hand can form, from its kinematics alone.",
    )
    sub = top.add_subparsers(dest="command", required=True)

    p = sub.add_parser("build", help="generate urdf/case1..4.urdf from the xacro macros")
    p.add_argument("--out", metavar="DIR", help="output folder (default: the shipped urdf/)")

    p = sub.add_parser("info", help="digits, joints, ranges and grid sizes of a hand")
    _add_hand_arguments(p)
    _add_grid_arguments(p)
    p.add_argument("--json", action="store_true", help="print JSON instead of text")
    p.add_argument("--write-spec", metavar="FILE", help="write the detected hand spec (YAML) to FILE")

    p = sub.add_parser("evaluate", help="detect pinch configurations of a hand")
    _add_hand_arguments(p)
    _add_grid_arguments(p)
    p.add_argument("--eps", type=float, default=1e-5,
                   help="the paper's tolerance for every pinch (default 1e-5): |1 - v_t.v_f| for alignment, "
                        "hand lengths for the lateral and tip distances")
    p.add_argument("--angle-tol", type=float, metavar="DEG",
                   help="alignment tolerance as an angle between distal phalanges (sets eps = 1 - cos DEG)")
    p.add_argument("--distance-tol", type=float, metavar="HL",
                   help="lateral and tip distance tolerance in hand lengths (default: --eps)")
    p.add_argument("--pinch", default="alignment,no_thumb,lateral,tip",
                   help="comma-separated: alignment,no_thumb,lateral,tip (default all)")
    p.add_argument("--json", metavar="FILE", help="write results as JSON ('-' for stdout)")
    p.add_argument("--out", metavar="DIR", help="write results.json and results.npz (masks) to DIR")
    p.add_argument("--quiet", action="store_true", help="no progress bars")

    p = sub.add_parser("reproduce", help="the paper's tables and figures, ours beside theirs")
    p.add_argument("--out", metavar="DIR", default="report", help="report folder (default report/)")
    p.add_argument("--quick", action="store_true", help="alignment at Res 1 instead of Res 3 (about half a minute)")
    p.add_argument("--quiet", action="store_true", help="no progress bars")

    p = sub.add_parser("view", help="look at a hand and its pinch detections in the browser")
    _add_hand_arguments(p)
    p.add_argument("--results", metavar="FILE", help="results.npz written by 'handpinch evaluate --out'")
    p.add_argument("--static", metavar="FILE.html", help="write a self-contained HTML scene and exit")
    p.add_argument("--port", type=int, default=0, help="port of the local viewer server (default: any free)")
    p.add_argument("--max-points", type=int, default=None, metavar="N",
                   help="largest number of points drawn per cloud (default 20000 or $HANDPINCH_VIEW_MAX_POINTS)")
    return top


def _xacro_args(items: Sequence[str]) -> dict[str, str]:
    out = {}
    for item in items:
        if ":=" not in item:
            raise HandpinchError(f"--xacro-arg '{item}': expected NAME:=VALUE")
        name, value = item.split(":=", 1)
        out[name] = value
    return out


def load_from_args(args: argparse.Namespace):
    """Load the hand named on the command line."""
    from .load import load_hand

    kwargs = {}
    if args.root:
        kwargs["root"] = args.root
    if args.xacro_arg:
        kwargs["xacro_args"] = _xacro_args(args.xacro_arg)
    return load_hand(args.hand, spec=args.spec, package_dirs=tuple(args.package_dir), **kwargs)


def _grids(hand, args) -> dict[str, JointGrid]:
    return {
        name: JointGrid.for_digit(d, args.res, step_deg=args.step) for name, d in hand.digits.items()
    }


def info_dict(hand, grids: dict[str, JointGrid], resolution: str, step: float | None) -> dict:
    """What ``handpinch info --json`` prints."""
    return {
        "hand": {
            "name": hand.name,
            "source": str(hand.source) if hand.source else None,
            "hand_length": hand.hand_length,
            "world_from_hand": hand.world_from_hand.tolist(),
            "handedness": hand.handedness,
            "mirrored": hand.mirrored,
        },
        "grid": {"resolution": None if step else resolution, "step_deg": step},
        "digits": {
            name: {
                "joints": [{**j, "unit": u} for j, u in
                           zip(grids[name].describe(), d.units or ("rad",) * d.dof, strict=True)],
                "distal": d.distal,
                "tip": d.tip,
                "points": list(d.points),
                "samples": grids[name].size,
            }
            for name, d in hand.digits.items()
        },
    }


def _vec(v) -> str:
    return "(" + ", ".join(f"{x:+.3f}" for x in v) + ")"


def _cmd_build(args) -> int:
    from .build import build_cases

    for path in build_cases(args.out):
        print(path)
    return 0


def _cmd_info(args) -> int:
    hand = load_from_args(args)
    grids = _grids(hand, args)
    if args.write_spec:
        from .spec import write_spec

        write_spec(hand, args.write_spec)
        print(f"wrote {args.write_spec}", file=sys.stderr)
    info = info_dict(hand, grids, args.res, args.step)
    if args.json:
        json.dump(info, sys.stdout, indent=2)
        print()
        return 0
    grid_name = f"step {args.step} deg" if args.step else args.res
    print(f"hand {hand.name}  (HL = {hand.hand_length:g} model units, grid {grid_name})")
    if hand.source:
        print(f"  source {hand.source}")
    axes = hand.world_from_hand[:3, :3]
    print(f"  hand frame in the model's world: x_o {_vec(axes[:, 0])}  y_o {_vec(axes[:, 1])}  "
          f"z_o {_vec(axes[:, 2])}  origin {_vec(hand.world_from_hand[:3, 3])}")
    print(f"  handedness: {hand.handedness}{' (evaluated mirrored)' if hand.mirrored else ''}")
    for name, digit in info["digits"].items():
        print(f"  {name:<7} {digit['samples']:>12,} configurations   tip {digit['tip']}, distal {digit['distal']}")
        for j in digit["joints"]:
            print(f"          {j['joint']:<28} [{j['lower']:+.4f}, {j['upper']:+.4f}] {j['unit']:<3}  {j['samples']:>3} samples")
    return 0


def _cmd_evaluate(args) -> int:
    from .evaluate import run_evaluate_command

    return run_evaluate_command(args)


def _cmd_reproduce(args) -> int:
    from .report.writer import run_reproduce_command

    return run_reproduce_command(args)


def _cmd_view(args) -> int:
    from .viz.command import run_view_command

    return run_view_command(args)


COMMANDS = {
    "build": _cmd_build,
    "info": _cmd_info,
    "evaluate": _cmd_evaluate,
    "reproduce": _cmd_reproduce,
    "view": _cmd_view,
}


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``handpinch`` console script."""
    args = parser().parse_args(argv)
    # Warnings about the user's model read as one line each, not as source excerpts.
    warnings.formatwarning = lambda message, category, *rest, **kw: f"handpinch: warning: {message}\n"
    try:
        return COMMANDS[args.command](args)
    except HandpinchError as exc:
        print(f"handpinch: error: {exc}", file=sys.stderr)
        return 2
    except OSError as exc:  # an output path that cannot be written, a file that cannot be read
        print(f"handpinch: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("handpinch: interrupted", file=sys.stderr)
        return 130
    except BrokenPipeError:
        return 0


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())

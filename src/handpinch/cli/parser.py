"""The argument parser of the ``handpinch`` command."""

from __future__ import annotations

import argparse
import math

from .. import paper
from ..grid import RESOLUTIONS
from ..results import PINCHES
from ..settings import GRID_SAMPLES
from .sweep import add_parser as _add_sweep
from .view import VIEW_SAMPLES

#: The measure of ``handpinch evaluate`` when ``--measure`` is not given (the Python API's is
#: ``paper.MEASURE``; ``handpinch reproduce`` always uses the paper's).
CLI_MEASURE = "converged"


def _add_hand_arguments(p: argparse.ArgumentParser, nargs: str | None = None) -> None:
    p.add_argument("hand", nargs=nargs,
                   help="case1..case4 (the paper's hands) or a path to a .urdf, .xacro or MJCF .xml")
    p.add_argument("--spec", metavar="FILE", help="hand spec (YAML) overriding digit detection")
    p.add_argument("--root", metavar="LINK", help="cut the hand out of a larger robot at this link")
    p.add_argument("--package-dir", metavar="DIR", action="append", default=[],
                   help="folder holding ROS packages, for $(find PKG) and package://PKG/ meshes; searched "
                        "with its subfolders, before ROS_PACKAGE_PATH and AMENT_PREFIX_PATH (repeatable)")
    p.add_argument("--xacro-arg", metavar="NAME:=VALUE", action="append", default=[],
                   help="argument for a .xacro model (repeatable)")


def _add_grid_arguments(p: argparse._ActionsContainer) -> None:  # a parser or an argument group
    p.add_argument("--res", choices=RESOLUTIONS, default="res1",
                   help="grid preset: res1..res3 as in the paper, res4 and res5 1.5x and 2x the res3 samples "
                        "(default res1)")
    p.add_argument("--step", type=float, metavar="DEG", help="grid step in degrees (overrides --res)")


def _add_evaluate(sub) -> None:
    p = sub.add_parser("evaluate", help="detect pinch configurations of a hand")
    _add_hand_arguments(p)
    _add_grid_arguments(p)
    _add_tolerance_arguments(p)
    p.add_argument("--distance-tol", type=float, metavar="HL",
                   help="--measure paper: lateral and tip distance tolerance in hand lengths (default: --eps)")
    _add_measure_arguments(p)
    p.add_argument("--pinch", default=",".join(PINCHES),
                   help=f"comma-separated: {','.join(PINCHES)} (default all)")
    p.add_argument("--json", metavar="FILE", help="write results as JSON ('-' for stdout)")
    p.add_argument("--out", metavar="DIR", help="write results.json and results.npz (masks) to DIR")
    _add_jobs_argument(p)
    p.add_argument("--quiet", action="store_true", help="no progress bars")


def _add_jobs_argument(p: argparse._ActionsContainer) -> None:
    p.add_argument("--jobs", type=int, default=0, metavar="N",
                   help="processes to evaluate with (default 0: every core); the results do not depend on it")


def _add_tolerance_arguments(p: argparse._ActionsContainer) -> None:
    p.add_argument("--eps", type=float, default=paper.ALIGNMENT_EPS,
                   help=f"--measure paper: the paper's tolerance for every pinch (default {paper.ALIGNMENT_EPS:g}): "
                        "|1 - v_t.v_f| for alignment, hand lengths for the lateral and tip distances")
    p.add_argument("--angle-tol", type=float, metavar="DEG",
                   help="--measure paper: alignment tolerance as an angle between distal phalanges (sets "
                        "eps = 1 - cos DEG); --measure converged: the solver's parallel tolerance "
                        f"(default {math.degrees(paper.CONVERGED_ANGLE_TOL):.3g} deg = "
                        f"{paper.CONVERGED_ANGLE_TOL:g} rad)")


def sample_count(text: str) -> int | str:
    """``--samples``'s value: a whole number of Sobol samples, or ``grid`` (the digit's own grid)."""
    if text == GRID_SAMPLES:
        return text
    try:
        return int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be a whole number or '{GRID_SAMPLES}', got {text!r}") from None


def _add_measure_arguments(p: argparse._ActionsContainer,
                           absent: str = f"{paper.CONVERGED_DEFAULT_SAMPLES} per digit") -> None:
    p.add_argument("--measure", choices=sorted(paper.MEASURES), default=CLI_MEASURE,
                   help=f"converged: the fraction of each digit's continuous joint box from which a pinch "
                        f"forms with some partner configuration, as a proven lower bound (the ratio), an "
                        f"upper bound and a standard error; paper: the paper's grid counts (default {CLI_MEASURE})")
    p.add_argument("--samples", type=sample_count, nargs="?", const=paper.CONVERGED_SAMPLES, metavar="N|grid",
                   help=f"--measure converged: N scrambled-Sobol samples of each digit's joint box "
                        f"(given without N: {paper.CONVERGED_SAMPLES}; give it after HAND), or '{GRID_SAMPLES}': "
                        f"each digit's own grid (--res/--step) is its sample set; absent, {absent}")
    p.add_argument("--seed", type=int, metavar="N",
                   help=f"--measure converged: seed of the Sobol scrambles (default {paper.CONVERGED_SEED})")
    p.add_argument("--contact-tol", type=float, metavar="HL",
                   help=f"--measure converged: the solver's contact tolerance on distances, hand lengths "
                        f"(default {paper.CONVERGED_CONTACT_TOL_HL:g})")


def _add_view(sub) -> None:
    p = sub.add_parser("view", help="look at hands, their pinch detections and postures in the browser")
    _add_hand_arguments(p, nargs="*")  # two or more hands are drawn side by side; none with --sweep
    p.add_argument("--results", metavar="FILE", action="append", default=[],
                   help="results.npz written by 'handpinch evaluate --out'; once per HAND, in the same order")
    p.add_argument("--static", metavar="FILE.html", help="write a self-contained HTML scene and exit")
    p.add_argument("--port", type=int, default=0, help="port of the local viewer server (default: any free)")
    p.add_argument("--max-points", type=int, default=None, metavar="N",
                   help="largest number of points drawn per cloud (default 20000 or $HANDPINCH_VIEW_MAX_POINTS)")
    p.add_argument("--postures", type=int, metavar="N",
                   help="posture browser: an animation through up to N detected pairs spread over the detected set")
    p.add_argument("--pinch", choices=PINCHES, help="pinch type of the posture browser (default: the first in the results)")
    p.add_argument("--partner", metavar="DIGIT", help="posture browser: only pairs with this digit (default: every partner)")
    p.add_argument("--span", type=float, metavar="HL", help="posture browser: only this span in hand lengths (default: every span)")
    p.add_argument("--frame", type=int, default=0, metavar="K",
                   help="frame the page opens at when its URL gives no #frame=K (default 0)")
    # A candidate of a finished sweep instead of HAND.
    p.add_argument("--sweep", metavar="DIR", help="a sweep's output folder: with --key, show that candidate; "
                                                 "without, list the best candidates and their keys")
    p.add_argument("--key", metavar="KEY", action="append",
                   help="a candidate's key in --sweep DIR (a unique prefix will do); repeat it to put "
                        "candidates side by side")
    _add_view_evaluation(p)


def _add_view_evaluation(p: argparse.ArgumentParser) -> None:
    """``view``'s options for the hands it evaluates itself (given without ``--results``)."""
    g = p.add_argument_group("hands given without --results are evaluated first (as by 'handpinch evaluate')")
    _add_grid_arguments(g)
    _add_tolerance_arguments(g)
    _add_measure_arguments(g, absent=f"{VIEW_SAMPLES} per digit, a view-sized sample set")
    _add_jobs_argument(g)
    g.add_argument("--quiet", action="store_true", help="no progress bars")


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

    _add_evaluate(sub)

    p = sub.add_parser("reproduce", help="the paper's tables and figures, ours beside theirs")
    p.add_argument("--out", metavar="DIR", default="report", help="report folder (default report/)")
    p.add_argument("--quick", action="store_true", help="alignment at Res 1 instead of Res 3 (about half a minute)")
    p.add_argument("--full", action="store_true",
                   help="the converged section's resolution figure goes on to Res 4 (about 80 s more CPU time)")
    _add_jobs_argument(p)
    p.add_argument("--quiet", action="store_true", help="no progress bars")

    _add_view(sub)
    _add_sweep(sub)
    return top

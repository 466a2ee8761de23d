"""What the commands share: the hand named on the command line, progress bars, option checks.

Output paths are checked here before any work starts, so a typo in ``--out`` costs nothing.
``evaluate_options`` is the one place where the grid, tolerance and measure options of the
command line become ``evaluate``'s flat options (``settings.OPTIONS``).
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from .. import paper
from ..errors import OptionError
from ..grid import JointGrid
from ..hand import Hand
from ..settings import GRID_SAMPLES, MeasureSettings, Settings

#: A progress factory: ``(description, total) -> (advance(n_done), close())`` (as in evaluate).
ProgressFactory = Callable[[str, int], tuple[Callable[[int], None], Callable[[], None]]]


def xacro_args(items: Sequence[str]) -> dict[str, str]:
    """``NAME:=VALUE`` items of ``--xacro-arg`` as a dict.

    Raises
    ------
    OptionError
        An item has no ``:=`` or no name.
    """
    out = {}
    for item in items:
        name, sep, value = item.partition(":=")
        if not sep or not name.strip():
            raise OptionError("--xacro-arg", f"'{item}': expected NAME:=VALUE")
        out[name.strip()] = value
    return out


def load_from_args(args: argparse.Namespace) -> Hand:
    """Load the hand named on the command line (``HAND``, ``--spec``, ``--root``, ...)."""
    from ..load import load_hand

    for folder in args.package_dir:
        # A mistyped folder would only show later as a package or mesh that is not found.
        if not Path(folder).is_dir():
            raise OptionError("--package-dir", f"{folder}: no such folder")
    kwargs: dict = {}
    if args.root:
        kwargs["root"] = args.root
    if args.xacro_arg:
        kwargs["xacro_args"] = xacro_args(args.xacro_arg)
    return load_hand(args.hand, spec=args.spec, package_dirs=tuple(args.package_dir), **kwargs)


def check_step(step: float | None) -> float | None:
    """``--step``: None, or a positive finite number of degrees."""
    if step is not None and not (math.isfinite(step) and step > 0):
        raise OptionError("--step", f"must be a positive number of degrees, got {step}")
    return step


def jobs_from(args: argparse.Namespace) -> int:
    """``--jobs``: processes to use (0, the default, for every core)."""
    from ..parallel import resolve_jobs

    jobs = getattr(args, "jobs", 0)
    if jobs is not None and jobs < 0:
        raise OptionError("--jobs", f"must be 0 (every core) or a number of processes, got {jobs}")
    return resolve_jobs(jobs)


def grids_from(hand: Hand, args: argparse.Namespace) -> dict[str, JointGrid]:
    """One grid per digit from ``--res`` / ``--step``."""
    step = check_step(args.step)
    return {name: JointGrid.for_digit(d, args.res, step_deg=step) for name, d in hand.digits.items()}


@dataclass(frozen=True)
class Tolerances:
    """The paper measure's tolerances read from the command line.

    Attributes
    ----------
    eps : alignment tolerance on ``|1 - v_t . v_f|`` (dimensionless).
    distance : lateral and tip distance tolerance in hand lengths.
    """

    eps: float
    distance: float


def tolerances(eps: float, angle_tol: float | None, distance_tol: float | None) -> Tolerances:
    """``--eps``, ``--angle-tol`` and ``--distance-tol`` checked and combined (the paper measure).

    ``--angle-tol`` replaces ``--eps`` for alignment by ``1 - cos(angle)``; the distance
    tolerance defaults to ``--eps``, the paper's single tolerance for every pinch.
    """
    base = positive("--eps", eps)
    alignment = base
    if angle_tol is not None:
        if not (math.isfinite(angle_tol) and 0 < angle_tol < 90):
            raise OptionError("--angle-tol", f"must be between 0 and 90 degrees, got {angle_tol}")
        alignment = 1.0 - math.cos(math.radians(angle_tol))
    distance = base if distance_tol is None else positive("--distance-tol", distance_tol)
    return Tolerances(alignment, distance)


#: The command line's name of each flat option ``evaluate_options`` sets (named in its errors).
_FLAGS = {"resolution": "--res", "step_deg": "--step", "eps": "--eps", "lateral_eps": "--distance-tol",
          "tip_eps": "--distance-tol", "measure": "--measure", "samples": "--samples", "seed": "--seed",
          "angle_tol": "--angle-tol", "contact_tol": "--contact-tol"}
#: Options of the converged measure alone (``args`` attribute -> flag).
_CONVERGED_ONLY = {"samples": "--samples", "seed": "--seed", "contact_tol": "--contact-tol"}


def evaluate_options(args: argparse.Namespace) -> dict[str, Any]:
    """``evaluate``'s flat options from the command line, checked.

    ``--res``/``--step`` set the grid (under the converged measure, the partners' seed grid and,
    with ``--samples grid``, the sample set); ``--eps``/``--distance-tol`` the paper measure's
    tolerances. ``--angle-tol DEG`` is, under ``--measure paper``, alignment's tolerance as an
    angle (``eps = 1 - cos DEG``) and, under ``--measure converged``, the solver's parallel
    tolerance (in radians in the settings). ``--samples``, ``--seed`` and ``--contact-tol``
    belong to the converged measure; a namespace without ``measure`` is the paper's.

    Raises
    ------
    OptionError
        A value that is not valid, or an option of the converged measure under the paper's;
        the message names the option as typed.
    """
    measure = getattr(args, "measure", None) or paper.MEASURE
    converged = measure == "converged"
    angle = getattr(args, "angle_tol", None)
    tol = tolerances(args.eps, None if converged else angle, getattr(args, "distance_tol", None))
    options: dict[str, Any] = {"resolution": args.res, "step_deg": check_step(args.step), "eps": tol.eps,
                               "lateral_eps": tol.distance, "tip_eps": tol.distance, "measure": measure}
    for name, flag in _CONVERGED_ONLY.items():
        value = getattr(args, name, None)
        if value is not None and not converged:
            raise OptionError(flag, f"applies to --measure converged, not --measure {measure}")
        if value is not None:
            options[name] = None if name == "samples" and value == GRID_SAMPLES else value
    if converged and angle is not None:
        largest = math.degrees(MeasureSettings.MAX_ANGLE_TOL)
        if not (math.isfinite(angle) and 0 < angle < largest):
            raise OptionError("--angle-tol", f"must be between 0 and {largest:.4g} degrees under --measure "
                                             f"converged (the solver's parallel tolerance), got {angle}")
        options["angle_tol"] = math.radians(angle)
    try:
        Settings().with_options(**options)
    except OptionError as exc:  # the settings name the flat option; the user typed the flag
        raise OptionError(_FLAGS.get(exc.option, exc.option), exc.message) from None
    return options


def positive(option: str, value: float) -> float:
    """``value`` if it is positive and finite, else an :class:`OptionError` naming ``option``."""
    if not (math.isfinite(value) and value > 0):
        raise OptionError(option, f"must be positive and finite, got {value}")
    return float(value)


def check_output_file(option: str, path: str | None, *, stdout: bool = False) -> Path | None:
    """An output file path that can be written: not a folder, its parent not a file.

    With ``stdout``, ``-`` means standard output and gives None, as no path is given.
    """
    if path is None or (stdout and path == "-"):
        return None
    p = Path(path)
    if p.is_dir():
        raise OptionError(option, f"{p} is a folder; give a file name")
    for parent in p.parents:
        if parent.exists():
            if not parent.is_dir():
                raise OptionError(option, f"{parent} is not a folder")
            break
    return p


def check_output_folder(option: str, path: str | None) -> Path | None:
    """An output folder path: a folder, or nothing yet (it is created), never a file."""
    if path is None:
        return None
    p = Path(path)
    for part in (p, *p.parents):
        if part.exists():
            if not part.is_dir():
                raise OptionError(option, f"{part} exists and is not a folder")
            break
    return p


def tqdm_progress(enabled: bool) -> ProgressFactory | None:
    """A progress factory drawing tqdm bars on stderr, or None when disabled or not a terminal.

    Progress bars are cosmetic: without tqdm the work runs the same, without bars.
    """
    if not enabled or not sys.stderr.isatty():
        return None
    try:
        from tqdm import tqdm
    except ImportError:
        return None

    def factory(what: str, total: int) -> tuple[Callable[[int], None], Callable[[], None]]:
        bar = tqdm(total=total, desc=what, unit="cfg", unit_scale=True, file=sys.stderr, leave=False)

        def advance(done: int) -> None:
            bar.update(done - bar.n)

        return advance, bar.close

    return factory

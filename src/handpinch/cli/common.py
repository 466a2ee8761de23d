"""What the commands share: the hand named on the command line, progress bars, option checks.

Output paths are checked here before any work starts, so a typo in ``--out`` costs nothing.
"""

from __future__ import annotations

import argparse
import math
import sys
from collections.abc import Callable, Sequence
from pathlib import Path

from ..errors import OptionError
from ..grid import JointGrid
from ..hand import Hand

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


def grids_from(hand: Hand, args: argparse.Namespace) -> dict[str, JointGrid]:
    """One grid per digit from ``--res`` / ``--step``."""
    step = check_step(args.step)
    return {name: JointGrid.for_digit(d, args.res, step_deg=step) for name, d in hand.digits.items()}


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

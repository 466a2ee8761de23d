"""The ``handpinch`` command: build, info, evaluate, reproduce, view, sweep.

Exit codes: 0 ok, 2 bad input (one line naming the file, link, joint or option at fault), 1 a bug.
This is the one place where a :class:`~handpinch.errors.HandpinchError` or an ``OSError``
becomes that line; the commands below raise and never print tracebacks of their own.
"""

from __future__ import annotations

import sys
import warnings
from collections.abc import Callable, Sequence

from ..errors import HandpinchError
from . import build, evaluate, info, reproduce, sweep, view
from .parser import parser

__all__ = ["main", "parser"]

COMMANDS: dict[str, Callable[..., int]] = {
    "build": build.run,
    "info": info.run,
    "evaluate": evaluate.run,
    "reproduce": reproduce.run,
    "view": view.run,
    "sweep": sweep.run,
}


def _one_line(message: str) -> str:
    return f"handpinch: warning: {message}\n"


def main(argv: Sequence[str] | None = None) -> int:
    """Entry point of the ``handpinch`` console script; returns the exit code."""
    args = parser().parse_args(argv)
    # Warnings about the user's model read as one line each, not as source excerpts.
    warnings.formatwarning = lambda message, category, *rest, **kw: _one_line(str(message))
    try:
        return COMMANDS[args.command](args)
    except HandpinchError as exc:
        print(f"handpinch: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # output piped into `head`: not an error of ours
        return 0
    except OSError as exc:  # an output path that cannot be written, a file that cannot be read
        print(f"handpinch: error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print("handpinch: interrupted", file=sys.stderr)
        return 130

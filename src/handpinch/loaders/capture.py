"""Keeping the C++ parsers' console output off the terminal, and reading it.

urdfdom, assimp and Pinocchio's own parsers write diagnostics straight to file descriptor 2
(``Error:   Joint [j0] has no known type [bogus]`` / ``at line 566 in .../joint.cpp``) and then
raise an exception that only says the model is invalid. Redirecting ``sys.stderr`` does not
reach C++ code, so :func:`capture_stderr` swaps descriptor 2 itself for a temporary file while
a parser runs, and :func:`first_message` picks the line a user needs out of what was written.

The swap is process-wide: output other threads write to descriptor 2 meanwhile lands in the
capture too. handpinch parses models on one thread, so this only matters to embedding code.
"""

from __future__ import annotations

import os
import re
import sys
import tempfile
from collections.abc import Iterator
from contextlib import contextmanager
from dataclasses import dataclass

__all__ = ["Captured", "capture_stderr", "first_message"]

# Captured text beyond this is dropped: only the first messages are ever shown.
_MAX_READ = 1 << 20
# console_bridge (urdfdom's logger) prefixes; "Error:" wins over "Warning:" when both occur.
_LEVELS = ("Error:", "Warning:")
# The location suffix console_bridge adds, on the same or the next line.
_WHERE = re.compile(r"\s*at line \d+ in \S+\s*$")
_ANSI = re.compile(r"\x1b\[[0-9;]*m")
# Pinocchio's own exceptions: "From file: ...", "in function: ...", "at line: N", "message:",
# then the message itself.
_PRETTY = re.compile(r"(From file|in function|at line):.*|message:\s*")


@dataclass
class Captured:
    """What a :func:`capture_stderr` block wrote to descriptor 2 (filled in when it ends)."""

    text: str = ""


def _flush() -> None:
    for stream in (sys.stdout, sys.stderr):
        try:
            if stream is not None:
                stream.flush()
        except (OSError, ValueError):  # a closed or broken stream has nothing left to flush
            pass


@contextmanager
def capture_stderr() -> Iterator[Captured]:
    """Capture everything written to file descriptor 2 inside the block.

    Yields a :class:`Captured` whose ``text`` holds the output once the block has ended (also
    when it raised). A temporary file rather than a pipe receives the output, so a parser that
    writes megabytes cannot block on a full pipe. Descriptor 2 is restored in every case; if it
    was closed before, it is closed again.
    """
    captured = Captured()
    _flush()
    try:
        saved: int | None = os.dup(2)
    except OSError:  # descriptor 2 closed: capture anyway, close it again afterwards
        saved = None
    try:
        with tempfile.TemporaryFile() as sink:
            os.dup2(sink.fileno(), 2)
            try:
                yield captured
            finally:
                _flush()
                if saved is None:
                    os.close(2)
                else:
                    os.dup2(saved, 2)
                sink.seek(0)
                captured.text = sink.read(_MAX_READ).decode("utf-8", errors="replace")
    finally:
        if saved is not None:
            os.close(saved)


def first_message(text: str, *, level: str | None = None) -> str:
    """The first diagnostic in C++ parser output, on one line, without its source location.

    ``Error:   Joint [j0] has no known type [bogus]`` followed by ``at line 566 in
    /path/joint.cpp`` gives ``Joint [j0] has no known type [bogus]``. Messages marked
    ``Error:`` are preferred to ``Warning:`` ones; output with neither gives its first
    non-empty line that is not a location (Pinocchio's ``From file:`` / ``in function:`` /
    ``at line:`` / ``message:`` header included). ``level`` (``"Error:"`` or ``"Warning:"``) restricts
    the search to that kind. Returns ``""`` when nothing is left.
    """
    lines = [_ANSI.sub("", line).strip() for line in text.splitlines()]
    lines = [line for line in lines
             if line and not _WHERE.fullmatch(" " + line) and not _PRETTY.fullmatch(line)]
    for prefix in (level,) if level else _LEVELS:
        for line in lines:
            # The prefix may follow other text when output of several writers interleaves.
            at = line.find(prefix)
            if at >= 0:
                message = _WHERE.sub("", line[at + len(prefix):]).strip()
                if message:
                    return message
    if level:
        return ""
    for line in lines:
        message = _WHERE.sub("", line).strip()
        if message:
            return message
    return ""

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

import ctypes
import os
import re
import sys
import tempfile
from collections.abc import Iterator
from contextlib import ExitStack, contextmanager
from dataclasses import dataclass

__all__ = ["Captured", "capture_stderr", "first_message"]

# Captured text beyond this is dropped: only the first messages are ever shown.
_MAX_READ = 1 << 20
# console_bridge (urdfdom's logger) and Pinocchio prefixes; errors win over warnings.
_LEVELS = ("Error:", "Warning:", "Warning -")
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


def _c_flush():
    try:
        return ctypes.CDLL(None).fflush
    except (OSError, AttributeError):  # no C library to call into: Python's own flush must do
        return None


_FFLUSH = _c_flush()


def _flush() -> None:
    """Flush Python's and C's buffered output, so it lands on the descriptor it was meant for."""
    for stream in (sys.stdout, sys.stderr):
        try:
            if stream is not None:
                stream.flush()
        except (OSError, ValueError):  # a closed or broken stream has nothing left to flush
            pass
    if _FFLUSH is not None:
        _FFLUSH(None)  # std::cout shares C's stdout buffer; fflush(NULL) empties every stream


@contextmanager
def capture_stderr(*, stdout: bool = False) -> Iterator[Captured]:
    """Capture everything written to file descriptor 2 (and 1, given ``stdout``) in the block.

    Yields a :class:`Captured` whose ``text`` holds the output once the block has ended (also
    when it raised), descriptor 2's first. Pinocchio's MJCF reader prints some warnings on
    standard output, hence ``stdout``. A temporary file rather than a pipe receives the output,
    so a parser that writes megabytes cannot block on a full pipe. The descriptors are
    restored in every case; one that was closed before is closed again. Should no temporary
    file be available, the block runs uncaptured rather than not at all.
    """
    captured = Captured()
    parts: list[Captured] = []
    try:
        with ExitStack() as stack:
            parts.append(stack.enter_context(_capture_fd(2)))
            if stdout:
                parts.append(stack.enter_context(_capture_fd(1)))
            yield captured
    finally:
        captured.text = "".join(part.text for part in parts)


@contextmanager
def _capture_fd(fd: int) -> Iterator[Captured]:
    captured = Captured()
    _flush()
    try:
        saved: int | None = os.dup(fd)
    except OSError:  # descriptor closed: capture anyway, close it again afterwards
        saved = None
    # With the descriptor closed the temporary file may be opened as that descriptor itself;
    # reading goes through a duplicate, which never is it, so restoring cannot close it.
    try:
        with tempfile.TemporaryFile() as sink:
            reader = os.dup(sink.fileno())
    except OSError:  # no descriptor or temporary file to spare: run the block uncaptured
        if saved is not None:
            os.close(saved)
        yield captured
        return
    try:
        os.dup2(reader, fd)
        try:
            yield captured
        finally:
            _flush()
            if saved is None:
                os.close(fd)
            else:
                os.dup2(saved, fd)
            with os.fdopen(reader, "rb") as stream:
                reader = -1
                stream.seek(0)
                captured.text = stream.read(_MAX_READ).decode("utf-8", errors="replace")
    finally:
        if reader >= 0:
            os.close(reader)
        if saved is not None:
            os.close(saved)


def first_message(text: str, *, level: str | None = None) -> str:
    """The first diagnostic in C++ parser output, on one line, without its source location.

    ``Error:   Joint [j0] has no known type [bogus]`` followed by ``at line 566 in
    /path/joint.cpp`` gives ``Joint [j0] has no known type [bogus]``. Messages marked
    ``Error:`` are preferred to ``Warning:`` ones; output with neither gives its first
    non-empty line that is not a location (nor a line of the ``From file:`` / ``in function:``
    / ``at line:`` / ``message:`` header of Pinocchio's exceptions). ``level`` (one of
    ``"Error:"``, ``"Warning:"``, ``"Warning -"``) restricts the search to that kind. Returns ``""`` when nothing is left.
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

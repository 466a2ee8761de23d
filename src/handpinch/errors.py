"""One error family; each error carries its context as fields, not only in its message.

The CLI turns any :class:`HandpinchError` into a one-line message and exit code 2. Code that
catches one can read what went wrong without parsing text: ``err.path``, ``err.joint``,
``err.key``, ``err.valid`` and so on.
"""

from __future__ import annotations

import os
from collections.abc import Iterable

__all__ = [
    "FrameNotFound",
    "HandpinchError",
    "MemoryBudgetError",
    "ModelError",
    "NotFoundError",
    "OptionError",
    "ResultsError",
    "SpecError",
]


def _place(path: str | os.PathLike | None, message: str) -> str:
    return f"{os.fspath(path)}: {message}" if path not in (None, "") else message


class HandpinchError(Exception):
    """Base class of every error handpinch raises for bad input."""


class ModelError(HandpinchError):
    """A hand model (URDF, xacro, MJCF) is missing, malformed or unusable.

    Parameters
    ----------
    path : the model file (or a description of the model) at fault.
    message : what is wrong, in one line.
    joint, link : the joint or link at fault, where known.
    """

    def __init__(
        self,
        path: str | os.PathLike | None,
        message: str,
        *,
        joint: str | None = None,
        link: str | None = None,
    ):
        self.path = None if path is None else os.fspath(path)
        self.message, self.joint, self.link = message, joint, link
        super().__init__(_place(path, message))


class SpecError(HandpinchError):
    """A hand spec (or a settings file) is malformed or names something the model lacks.

    Parameters
    ----------
    path : the spec file, or the model the spec was applied to.
    key : the spec key at fault (``digits.thumb.tip``), or None for the file as a whole.
    message : what is wrong, in one line.
    """

    def __init__(self, path: str | os.PathLike | None, key: str | None, message: str):
        self.path = None if path is None else os.fspath(path)
        self.key, self.message = key, message
        text = f"{key}: {message}" if key else message
        super().__init__(_place(path, text))


class ResultsError(HandpinchError):
    """A results file (``.npz``, JSON) is malformed, of an unknown version or of another hand."""

    def __init__(self, path: str | os.PathLike | None, message: str):
        self.path = None if path is None else os.fspath(path)
        self.message = message
        super().__init__(_place(path, message))


class OptionError(HandpinchError, ValueError):
    """An option (a CLI flag or a keyword argument) has a value that cannot be used.

    Parameters
    ----------
    option : the option's name as the user wrote it (``--eps``, ``resolution``).
    message : what is wrong and what is accepted.
    """

    def __init__(self, option: str, message: str):
        self.option, self.message = option, message
        super().__init__(f"{option}: {message}")


class NotFoundError(HandpinchError, KeyError):
    """A named item (digit, joint, link, case, pinch) does not exist; lists the valid names."""

    def __init__(self, kind: str, name: str, valid: Iterable[str], where: str = ""):
        self.kind, self.name, self.valid, self.where = kind, name, sorted(valid), where
        place = f" in {where}" if where else ""
        shown = ", ".join(self.valid[:30]) + (" ..." if len(self.valid) > 30 else "")
        super().__init__(f"no {kind} '{name}'{place}; valid: {shown or '(none)'}")

    def __str__(self) -> str:  # KeyError would otherwise quote the message
        return str(self.args[0])


class FrameNotFound(NotFoundError):
    """A frame (link, joint or added frame) a spec or a caller names is not in the model."""

    def __init__(self, name: str, frames: Iterable[str], where: str = ""):
        super().__init__("frame", name, frames, where=where)


class MemoryBudgetError(HandpinchError, MemoryError):
    """A request would allocate more memory than the budget allows."""

"""One error family. The CLI turns any of these into a one-line message and exit code 2."""

from __future__ import annotations

from collections.abc import Iterable


class HandpinchError(Exception):
    """Base class of every error handpinch raises for bad input."""


class ModelError(HandpinchError):
    """A hand model (URDF, xacro, MJCF) is missing, malformed or unusable.

    The message names the file and, where known, the link or joint at fault.
    """


class SpecError(HandpinchError):
    """A hand spec names something the model does not have, or is malformed."""


class NotFoundError(HandpinchError, KeyError):
    """A named item (digit, joint, frame, case) does not exist; the message lists valid names."""

    def __init__(self, kind: str, name: str, valid: Iterable[str], where: str = ""):
        self.kind, self.name, self.valid = kind, name, sorted(valid)
        place = f" in {where}" if where else ""
        shown = ", ".join(self.valid[:30]) + (" ..." if len(self.valid) > 30 else "")
        super().__init__(f"no {kind} '{name}'{place}; valid: {shown or '(none)'}")

    def __str__(self) -> str:  # KeyError would otherwise quote the message
        return str(self.args[0])


class MemoryBudgetError(HandpinchError, MemoryError):
    """A request would allocate more memory than the budget allows."""

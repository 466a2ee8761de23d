"""Optional dependencies: import them where they are needed, or say which extra installs them.

The core install (kinematics and detectors) needs neither the viewer's meshcat nor the report's
matplotlib nor MuJoCo; a feature that needs one calls :func:`require` at its import site, so a
missing package reads as one line naming the package and the extra, not as a traceback.
"""

from __future__ import annotations

import importlib
from types import ModuleType

from .errors import HandpinchError

__all__ = ["MissingDependency", "require"]

#: What each extra is for, to name the feature in the message.
_FEATURES = {
    "viz": "the 3D viewer",
    "report": "the report",
    "mjcf": "MJCF compilation",
    "sweep": "the sweep engine",
    "notebooks": "running the notebooks",
}


class MissingDependency(HandpinchError, ImportError):
    """An optional package is not installed; the message names it and the extra to install.

    Attributes
    ----------
    module : the top-level module that could not be imported.
    extra : the ``handpinch[...]`` extra that installs it.
    """

    def __init__(self, module: str, extra: str):
        self.module, self.extra = module, extra
        feature = _FEATURES.get(extra, "this feature")
        super().__init__(f"{feature} needs {module}: pip install handpinch[{extra}]")


def require(module: str, extra: str) -> ModuleType:
    """Import and return ``module``, or raise :class:`MissingDependency` naming ``extra``.

    Parameters
    ----------
    module : a module name, dotted or not (``meshcat``, ``meshcat.geometry``).
    extra : the extra of ``handpinch`` that installs it (``viz``, ``report``, ``mjcf``).

    Raises
    ------
    MissingDependency
        The module, or a package it imports, is not installed. The message names the package
        that is missing, which is the requested one unless the requested one is broken.
    """
    try:
        return importlib.import_module(module)
    except ModuleNotFoundError as exc:
        missing = (exc.name or module).partition(".")[0]
        raise MissingDependency(missing, extra) from None

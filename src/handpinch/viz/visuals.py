"""The hand's visual geometry, read from its source file for Pinocchio's meshcat bridge."""

from __future__ import annotations

import warnings
from collections.abc import Mapping
from pathlib import Path

import pinocchio as pin

from ..hand import Hand
from ..loaders.capture import capture_stderr, first_message


def visual_model(hand: Hand, xacro_args: Mapping[str, str]) -> pin.GeometryModel | None:
    """The hand's visual GeometryModel from its source file, or None (with a warning)."""
    if hand.source is None:
        return None
    src = Path(hand.source)
    dirs = list(hand.package_dirs) or [str(src.parent)]
    try:
        with capture_stderr(stdout=True) as err:  # urdfdom, assimp, Pinocchio print reasons
            if src.suffix == ".xacro":
                from ..build import render_xacro

                return pin.buildGeomFromUrdfString(hand.model, render_xacro(src, xacro_args),
                                                   pin.GeometryType.VISUAL, package_dirs=dirs)
            if src.suffix in (".xml", ".mjcf"):
                return pin.buildGeomFromMJCF(hand.model, str(src), pin.GeometryType.VISUAL)
            return pin.buildGeomFromUrdf(hand.model, str(src), pin.GeometryType.VISUAL, package_dirs=dirs)
    except Exception as exc:  # Pinocchio raises ValueError/RuntimeError with urdfdom's or assimp's text
        reason = first_message(err.text, level="Error:") or first_message(str(exc)) or type(exc).__name__
        warnings.warn(f"{src}: visual geometry not shown ({reason}); for package:// meshes pass "
                      "package_dirs (--package-dir) naming the folder that holds the package",
                      stacklevel=3)
        return None

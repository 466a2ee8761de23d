"""The parsed, validated model file every loader step works on."""

from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from .packages import PackageIndex

#: File endings load_hand understands.
MODEL_SUFFIXES = (".urdf", ".xacro", ".xml", ".mjcf")


@dataclass
class ModelFile:
    """A parsed, validated model file.

    Attributes
    ----------
    path : the file; kind : ``urdf`` or ``mjcf``; root : its XML tree (includes expanded).
    folder : the model folder meshes must stay in; package_dirs : extra allowed folders.
    packages : the ROS package index ``$(find PKG)`` and ``package://PKG`` resolve through.
    couplings : ``joint -> (follows, multiplier, offset)`` the file expresses outside Pinocchio
        (MJCF joint equality constraints).
    """

    path: Path
    kind: str
    root: ET.Element
    folder: Path
    package_dirs: tuple[Path, ...] = ()
    couplings: dict[str, tuple[str, float, float]] = field(default_factory=dict)
    packages: PackageIndex | None = None

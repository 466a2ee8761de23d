"""Checks of a model file's attributes before a C++ parser reads them.

Pinocchio's MJCF reader turns ``pos="0 0 1,5"`` into ``1``, an empty ``pos`` into whatever was
in memory and ``1e400`` into the largest double, all without a word; a bad keyword or an
unknown default class ends in ``unordered_map::at``. urdfdom drops a visual element whose
origin it cannot read, but handpinch reads link geometry itself. So the numbers and names that
kinematics and link geometry depend on are checked here, and a damaged file is refused with a
message naming the element and attribute, which is what MuJoCo (the authority for MJCF) does.
"""

from __future__ import annotations

import math
import xml.etree.ElementTree as ET

from ..errors import ModelError

__all__ = ["check_mjcf_names", "check_numbers", "LARGEST"]

#: Largest magnitude accepted in a kinematic or geometric number: no hand needs coordinates
#: beyond it in any unit, and squared distances of larger ones overflow downstream.
LARGEST = 1e9

# (tag or None for any tag, attribute) -> allowed counts of numbers.
_URDF_NUMBERS: dict[tuple[str | None, str], tuple[int, ...]] = {
    ("origin", "xyz"): (3,), ("origin", "rpy"): (3,), ("axis", "xyz"): (3,),
    ("box", "size"): (3,), ("cylinder", "radius"): (1,), ("cylinder", "length"): (1,),
    ("sphere", "radius"): (1,), ("mesh", "scale"): (3,),
    ("mimic", "multiplier"): (1,), ("mimic", "offset"): (1,),
}
_MJCF_NUMBERS: dict[tuple[str | None, str], tuple[int, ...]] = {
    (None, "pos"): (3,), (None, "quat"): (4,), (None, "axis"): (3,), (None, "euler"): (3,),
    (None, "axisangle"): (4,), (None, "xyaxes"): (6,), (None, "zaxis"): (3,),
    (None, "fromto"): (6,), ("joint", "range"): (2,), ("joint", "ref"): (1,),
    ("geom", "size"): (1, 2, 3), ("site", "size"): (1, 2, 3), ("mesh", "scale"): (3,),
    ("joint", "polycoef"): (1, 2, 3, 4, 5),
}
# Directions: a zero vector gives Pinocchio a joint that does not move (or NaN placements).
_DIRECTIONS = {("axis", "xyz"), (None, "axis"), (None, "quat"), (None, "zaxis")}
_MJCF_KEYWORDS = {
    "joint": ("free", "ball", "slide", "hinge"),
    "geom": ("plane", "hfield", "sphere", "capsule", "ellipsoid", "cylinder", "box", "mesh", "sdf"),
}


def _label(element: ET.Element) -> str:
    name = element.get("name")
    if name:
        return f"<{element.tag} name='{name}'>"
    # An MJCF equality has no name of its own; the joints it couples say which one it is.
    coupled = [f"{k}='{element.get(k)}'" for k in ("joint1", "joint2") if element.get(k)]
    return f"<{element.tag} {' '.join(coupled)}>" if coupled else f"<{element.tag}>"


def _refuse(where: str, element: ET.Element, message: str,
            owner: ET.Element | None = None) -> ModelError:
    # A URDF <origin> or <axis> has no name: the joint or link holding it is what to look for.
    owner = owner if element.get("name") is None and owner is not None else element
    label = _label(element) if owner is element else f"{_label(element)} of {_label(owner)}"
    joint = owner.get("name") or owner.get("joint1") if owner.tag == "joint" else None
    link = owner.get("name") if owner.tag in ("link", "body") else None
    return ModelError(where, f"{label} {message}", joint=joint, link=link)


def _check_value(where: str, element: ET.Element, attr: str, counts: tuple[int, ...],
                 owner: ET.Element | None, direction: bool) -> None:
    text = element.get(attr, "")
    tokens = text.split()
    for token in tokens:
        try:
            value = float(token)
        except ValueError:
            raise _refuse(where, element, f"{attr}='{text}': '{token}' is not a number", owner) from None
        if not math.isfinite(value) or abs(value) > LARGEST:
            raise _refuse(where, element, f"{attr}='{text}': {token} is not a finite number up to "
                          f"{LARGEST:g} in magnitude", owner)
        if value != 0.0:
            direction = False  # one non-zero component: not a zero vector
    if len(tokens) not in counts:
        wanted = " or ".join(str(c) for c in counts)
        raise _refuse(where, element, f"{attr}='{text}' has {len(tokens)} numbers, expected {wanted}", owner)
    if direction:
        raise _refuse(where, element, f"{attr}='{text}' is a zero vector, which gives no direction", owner)


def check_numbers(root: ET.Element, kind: str, where: str) -> None:
    """Refuse numbers the parsers would misread or the kinematics cannot use.

    An empty MJCF attribute is removed from ``root`` (MuJoCo reads it as absent).

    Parameters
    ----------
    root : the model's XML tree (MJCF includes expanded).
    kind : ``urdf`` or ``mjcf``.
    where : the file, for messages.

    Raises
    ------
    ModelError
        An attribute holds text that is not a number, a non-finite or absurdly large number
        (beyond :data:`LARGEST`), the wrong count of numbers, or a zero axis or quaternion;
        the message names the element (or the joint or link holding it) and attribute.
    """
    table = _URDF_NUMBERS if kind == "urdf" else _MJCF_NUMBERS
    parents = {child: parent for parent in root.iter() for child in parent}

    def owner(element: ET.Element) -> ET.Element | None:
        """The nearest ancestor with a name (the link of a collision origin)."""
        node = parents.get(element)
        while node is not None and node.get("name") is None:
            node = parents.get(node)
        return node

    for element in root.iter():
        for attr in list(element.attrib):
            counts = table.get((element.tag, attr)) or table.get((None, attr))
            if counts is not None and kind == "mjcf" and not element.get(attr, "").strip():
                # MuJoCo reads an empty attribute as an absent one; Pinocchio would read
                # whatever is in memory, so it is removed.
                del element.attrib[attr]
            elif counts is not None:
                direction = (element.tag, attr) in _DIRECTIONS or (None, attr) in _DIRECTIONS
                _check_value(where, element, attr, counts, owner(element), direction)


def check_mjcf_names(root: ET.Element, where: str) -> None:
    """Refuse what Pinocchio's MJCF reader reports without naming anything.

    Unknown joint and geom types, ``class`` / ``childclass`` names no ``<default>`` defines,
    joints or bodies sharing a name, and a ``<worldbody>`` with no ``<body>``.
    """
    defaults = {"main"} | {d.get("class") for d in root.iter("default") if d.get("class")}
    in_default = {e for d in root.iter("default") for e in d.iter() if e is not d}
    seen: dict[tuple[str, str], ET.Element] = {}
    for element in root.iter():
        allowed = _MJCF_KEYWORDS.get(element.tag)
        kind = element.get("type")
        if allowed and kind is not None and kind not in allowed:
            raise _refuse(where, element, f"has an unknown type '{kind}'; MJCF knows {', '.join(allowed)}")
        for attr in ("class", "childclass"):
            name = element.get(attr)
            if name is not None and element.tag != "default" and name not in defaults:
                raise _refuse(where, element, f"names an unknown default class {attr}='{name}'")
        name = element.get("name")
        if element.tag in ("joint", "body") and name and element not in in_default:
            if (element.tag, name) in seen:
                raise _refuse(where, element, f"repeats the name of another <{element.tag}>")
            seen[(element.tag, name)] = element
    world = root.find("worldbody")
    if world is None or next(world.iter("body"), None) is None:
        raise ModelError(where, "has no <body> in its <worldbody>: there is no robot to load")

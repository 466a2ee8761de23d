"""Checks of a URDF before Pinocchio reads it, so errors name the joint or link at fault."""

from __future__ import annotations

from ..couplings import take_cross_branch_mimics
from ..errors import ModelError
from .meshes import resolve_mesh
from .modelfile import ModelFile
from .validate import check_numbers
from .xmlsafe import check_range, number


def check_urdf(mf: ModelFile) -> None:
    """Refuse missing parent/child links, bad limits, mimics of missing joints, unsafe meshes."""
    where = str(mf.path)
    check_numbers(mf.root, "urdf", where)
    joints = {j.get("name") for j in mf.root.iter("joint")}
    links = {link.get("name") for link in mf.root.iter("link")}
    for j in mf.root.iter("joint"):
        name = j.get("name") or "?"
        for tag in ("parent", "child"):
            el = j.find(tag)
            if el is not None and el.get("link") is None:
                raise ModelError(where, f"joint '{name}' has a <{tag}> without a link name", joint=name)
            if el is not None and el.get("link") not in links:
                link = el.get("link")
                raise ModelError(where, f"joint '{name}' names a missing {tag} link '{link}'",
                                 joint=name, link=link)
        limit = j.find("limit")
        if limit is not None and j.get("type") in ("revolute", "prismatic"):
            lo = number(limit.get("lower"), 0.0, where, f"joint '{name}' lower limit", joint=name)
            hi = number(limit.get("upper"), 0.0, where, f"joint '{name}' upper limit", joint=name)
            check_range(where, name, lo, hi)
        mimic = j.find("mimic")
        if mimic is not None and mimic.get("joint") not in joints:
            raise ModelError(where, f"mimic joint '{name}' follows a missing joint '{mimic.get('joint')}'",
                             joint=name)
    # Pinocchio refuses a mimic of a joint on another branch: handpinch applies those itself.
    mf.couplings.update(take_cross_branch_mimics(mf.root))
    for mesh in mf.root.iter("mesh"):
        resolve_mesh(mf, mesh.get("filename", ""), mf.folder)

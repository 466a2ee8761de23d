"""Edits of a built Pinocchio model: couplings as mimic joints, locking outside the hand."""

from __future__ import annotations

import pinocchio as pin

from ..couplings import same_branch
from ..errors import ModelError, NotFoundError, SpecError


def apply_couplings(
    model: pin.Model, couplings: dict[str, tuple[str, float, float]], where: str
) -> pin.Model:
    """Turn ``joint follows other`` relations into Pinocchio mimic joints.

    Pinocchio needs the followed joint to come first in the model; a relation written the
    other way round (MJCF ``joint1`` proximal to ``joint2``) is inverted, which describes the
    same motions with the distal joint following.

    Raises
    ------
    NotFoundError
        A coupling names a joint the model lacks.
    SpecError
        A coupling cannot be expressed (key ``couplings.<joint>``).
    """
    names = [model.names[j] for j in range(1, model.njoints)]
    for joint, (follows, multiplier, offset) in couplings.items():
        key = f"couplings.{joint}"
        for name in (joint, follows):
            if not model.existJointName(name):
                raise NotFoundError("joint", name, names, where=f"{where} ({key})")
        dep, ind = model.getJointId(joint), model.getJointId(follows)
        for jid in (dep, ind):
            if model.joints[jid].nq != 1 or model.joints[jid].nv != 1:
                raise SpecError(where, key, f"'{joint}' follows '{follows}', but "
                                f"'{model.names[jid]}' is not an independent 1-DoF joint")
        if not same_branch(model, dep, ind):
            continue  # cross-branch: applied by the grid composition (handpinch.couplings)
        if ind > dep:
            if abs(multiplier) < 1e-12:
                raise SpecError(where, key, "multiplier 0 cannot be expressed (the joint follows "
                                "a joint further down the model)")
            dep, ind, multiplier, offset = ind, dep, 1.0 / multiplier, -offset / multiplier
        try:
            model = pin.transformJointIntoMimic(model, ind, dep, float(multiplier), float(offset))
        except Exception as exc:  # Pinocchio's own checks, e.g. mismatched joint types
            raise SpecError(where, key, f"cannot couple '{joint}' to '{follows}': {exc}") from None
    return model


def lock_outside(model: pin.Model, root: str | None, where: str) -> pin.Model:
    """Lock multi-DoF joints (free, spherical, planar) and, given ``root``, every joint that
    does not move the root link's subtree, at their neutral values.

    Raises
    ------
    NotFoundError
        ``root`` is not a link of the model.
    ModelError
        The joints cannot be locked (a locked joint still mimicked by a kept one).
    """
    keep_below = None
    if root is not None:
        bodies = [f.name for f in model.frames if f.type == pin.BODY]
        if root not in bodies:
            raise NotFoundError("link", root, bodies, where=f"{where} (root)")
        keep_below = model.frames[model.getFrameId(root, pin.BODY)].parentJoint
    lock = []
    for jid in range(1, model.njoints):
        joint = model.joints[jid]
        multi = joint.nv > 1 or joint.nq > 2
        outside = keep_below is not None and (jid == keep_below or keep_below not in model.supports[jid])
        if multi or outside:
            lock.append(jid)
    if not lock:
        return model
    try:
        return pin.buildReducedModel(model, lock, pin.neutral(model))
    except Exception as exc:  # a locked joint still mimicked by a kept one, for instance
        raise ModelError(where, f"cannot lock the joints outside the hand: {exc}", link=root) from None

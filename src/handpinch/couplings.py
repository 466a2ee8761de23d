"""Couplings: joints whose value is a linear function of another joint's, ``q_f = m * q_d + o``.

A coupling comes from a URDF ``<mimic>``, an MJCF joint equality or a spec's ``couplings:``.
Two kinds are handled differently:

* same-branch: the driver is on the follower's own chain (or the follower on the driver's).
  Pinocchio expresses it as a mimic joint, and the grid composition drives the mimic joint with
  the driver's grid axis.
* cross-branch: driver and follower are on different branches of the tree (one spread motor
  moving two fingers). Pinocchio refuses these, so the tree is built without them and handpinch
  applies them itself: a digit whose chain holds a follower gets the driver as one of its grid
  axes, placed where its first follower sits on the chain, and the follower moves with
  ``m * driver + o``.

Two digits whose grids share a joint (a cross-branch driver, or a joint both chains hang from)
can only pair at equal values of it; ``paired`` runs a detector one shared value at a time.
"""

from __future__ import annotations

import dataclasses
import xml.etree.ElementTree as ET
from collections.abc import Callable, Mapping, Sequence
from typing import Any

import numpy as np
import pinocchio as pin

from .errors import ModelError, SpecError
from .grid import JointGrid

#: ``follower -> (driver, multiplier, offset)``.
Couplings = Mapping[str, tuple[str, float, float]]
#: Rows of a whole grid (a view, no copy).
ALL = slice(None)


def same_branch(model: pin.Model, follower: int, driver: int) -> bool:
    """True when one joint is on the other's chain (Pinocchio can make it a mimic joint)."""
    return driver in model.supports[follower] or follower in model.supports[driver]


def take_cross_branch_mimics(root: ET.Element) -> dict[str, tuple[str, float, float]]:
    """Remove the URDF ``<mimic>`` elements that follow a joint on another branch.

    Ancestry is read from the URDF's parent/child links, before Pinocchio sees the file (it
    refuses such mimics). Returns the removed ones as couplings; same-branch mimics stay.
    """
    joints = {str(j.get("name")): j for j in root.iter("joint")}
    by_child: dict[str, str] = {}
    for name, j in joints.items():
        child = j.find("child")
        if child is not None:
            by_child[str(child.get("link"))] = name

    def ancestors(name: str | None) -> set[str]:
        seen: set[str] = set()
        while name is not None and name not in seen:
            seen.add(name)
            parent = joints[name].find("parent")
            name = by_child.get(str(parent.get("link"))) if parent is not None else None
        return seen

    out = {}
    for name, j in joints.items():
        mimic = j.find("mimic")
        if mimic is None:
            continue
        driver = str(mimic.get("joint"))
        if driver not in joints or driver in ancestors(name) or name in ancestors(driver):
            continue
        out[name] = (driver, float(mimic.get("multiplier", 1.0)), float(mimic.get("offset", 0.0)))
        j.remove(mimic)
    return out


def cross_table(model: pin.Model, couplings: Couplings, where: str) -> dict[str, tuple[str, float, float]]:
    """The cross-branch couplings of a model, each driver resolved to an independent joint.

    A driver that is itself a follower (cross-branch, or a Pinocchio mimic joint) is replaced by
    its own driver, so every follower is one linear function of one independent joint.
    Couplings whose follower is no longer in the model (locked outside the hand) are dropped.
    """
    raw = {}
    for joint, (driver, m, o) in couplings.items():
        if not (model.existJointName(joint) and model.existJointName(driver)):
            if model.existJointName(joint):
                raise ModelError(where, f"coupling of '{joint}': its driver '{driver}' is not in the hand",
                                 joint=joint)
            continue
        if not same_branch(model, model.getJointId(joint), model.getJointId(driver)):
            raw[joint] = (driver, float(m), float(o))
    mimicked = dict(zip(model.mimicking_joints, model.mimicked_joints, strict=True))
    table = {}
    for joint in raw:
        driver, m, o = raw[joint]
        seen = {joint}
        while True:
            if driver in seen:
                raise SpecError(where, None, f"couplings of '{joint}' form a cycle through '{driver}'")
            seen.add(driver)
            did = model.getJointId(driver)
            if driver in raw:
                d2, m2, o2 = raw[driver]
            elif did in mimicked:
                inner = model.joints[did].extract()
                d2, m2, o2 = model.names[mimicked[did]], float(inner.scaling), float(inner.offset)
            else:
                break
            driver, m, o = d2, m * m2, m * o2 + o
        table[joint] = (driver, m, o)
    return table


def set_followers(model: pin.Model, table: Couplings, q: np.ndarray) -> np.ndarray:
    """``q`` with every cross-branch follower set from its driver (in place; returned)."""
    for joint, (driver, m, o) in table.items():
        f, d = model.joints[model.getJointId(joint)], model.joints[model.getJointId(driver)]
        value = float(q[d.idx_q]) if d.nq == 1 else float(np.arctan2(q[d.idx_q + 1], q[d.idx_q]))
        value = m * value + o
        if f.nq == 2:
            q[f.idx_q : f.idx_q + 2] = (np.cos(value), np.sin(value))
        else:
            q[f.idx_q] = value
    return q


def digit_axes(
    model: pin.Model, joints: Sequence[str], supports: Sequence[int], table: Couplings, where: str, digit: str
) -> tuple[tuple[str, ...], list[int], dict[str, tuple[str, float, float]]]:
    """A digit's grid joints with couplings applied, in chain order.

    Each follower on the chain (``supports``: joint ids root to tip) is replaced by its driver,
    whether the spec lists the follower or not; a driver's axis sits where its first follower
    is on the chain, so the grid's axes still run root to tip.

    Returns
    -------
    joints : grid joints root to tip; positions : chain index of each (its first follower's
    for an off-chain driver); driven : ``follower -> (driver, multiplier, offset)`` on the chain.
    """
    chain = list(supports)
    driven = {model.names[j]: table[model.names[j]] for j in chain if model.names[j] in table}
    first: dict[str, int] = {}
    for follower, (driver, _, _) in driven.items():
        first.setdefault(driver, chain.index(model.getJointId(follower)))
    names = [table[j][0] if j in table else j for j in joints] + list(first)
    names = list(dict.fromkeys(names))
    positions = []
    for name in names:
        jid = model.getJointId(name)
        if jid in chain:
            positions.append(chain.index(jid))
        elif name in first:
            positions.append(first[name])
        else:
            raise SpecError(where, None, f"joint '{name}' is not on the chain of digit {digit}")
    order = sorted(range(len(names)), key=lambda k: positions[k])
    return tuple(names[k] for k in order), [positions[k] for k in order], driven


def shared_joints(a: JointGrid, b: JointGrid) -> tuple[str, ...]:
    """Joints both grids span (in ``a``'s axis order): two digits pair only where they agree."""
    return tuple(j for j in a.joints if j in b.joints)


def rows(shape: tuple[int, ...], fixed: Mapping[int, int]) -> np.ndarray:
    """Flat (C-order) indices, increasing, of the configurations with ``axis = sample`` for each
    item of ``fixed``: a sub-grid that is itself C-ordered over the remaining axes."""
    ranges = [np.array([fixed[k]]) if k in fixed else np.arange(n) for k, n in enumerate(shape)]
    return np.ravel_multi_index(np.ix_(*ranges), shape).ravel()


def value_slices(ref: JointGrid, partner: JointGrid, joints: Sequence[str]):
    """Per combination of sample values of the shared ``joints``, the rows of both grids.

    Both grids must sample each shared joint identically (same range and resolution), so that
    equal sample indices mean equal values; anything else is refused.
    """
    ra, pa = [ref.joints.index(j) for j in joints], [partner.joints.index(j) for j in joints]
    for j, a, b in zip(joints, ra, pa, strict=True):
        if not np.array_equal(ref.values[a], partner.values[b]):
            raise SpecError(None, f"ranges.{j}", "this joint moves two paired digits but their grids "
                            "sample it differently; give it one range for both")
    for combo in np.ndindex(*(ref.shape[a] for a in ra)):
        yield rows(ref.shape, dict(zip(ra, combo, strict=True))), rows(partner.shape, dict(zip(pa, combo, strict=True)))


# Result fields indexed by the reference's and by the partners' configurations (last axis).
_FIELDS = {"AlignmentResult": ("reference_masks", "partner_masks"), "TipResult": ("thumb", "finger"),
           "LateralResult": ("thumb", "index")}


def paired(call: Callable[[Any, dict[str, Any]], Any], ref: JointGrid, partners: Mapping[str, JointGrid]) -> Any:
    """Run a pair detector so that digits sharing a joint pair only at equal values of it.

    Parameters
    ----------
    call : ``call(ref_rows, {partner: rows}) -> result`` runs the detector on those rows of
        the reference and of the partners (``ALL``, a view, or an index array).
    ref, partners : the grids of the reference and of each partner.

    Returns
    -------
    The detector's result as if run once, with each partner sharing joints with the reference
    searched one shared value at a time on the matching slices of both grids, its masks
    scattered back. Partners sharing nothing are searched in one call, as before.
    """
    groups: dict[tuple[str, ...], list[str]] = {}
    for name, grid in partners.items():
        groups.setdefault(shared_joints(ref, grid), []).append(name)
    free = groups.pop((), [])
    if not groups:
        return call(ALL, dict.fromkeys(free, ALL))
    found: Any = None
    ref_out: dict[str, np.ndarray] = {}
    part_out: dict[str, np.ndarray] = {}
    if free:
        found = call(ALL, dict.fromkeys(free, ALL))
        fr, fp = _FIELDS[type(found).__name__]
        ref_out.update({n: _field(found, fr, n) for n in free})
        part_out.update({n: _field(found, fp, n) for n in free})
    for joints, names in groups.items():
        cuts = [value_slices(ref, partners[n], joints) for n in names]
        for slices in zip(*cuts, strict=True):
            r = slices[0][0]
            found = call(r, {n: s[1] for n, s in zip(names, slices, strict=True)})
            fr, fp = _FIELDS[type(found).__name__]
            for n, (_, p) in zip(names, slices, strict=True):
                a, b = _field(found, fr, n), _field(found, fp, n)
                ref_out.setdefault(n, np.zeros(a.shape[:-1] + (ref.size,), dtype=a.dtype))[..., r] = a
                part_out.setdefault(n, np.zeros(b.shape[:-1] + (partners[n].size,), dtype=b.dtype))[..., p] = b
    fr, fp = _FIELDS[type(found).__name__]
    order = list(partners)
    if not isinstance(getattr(found, fr), Mapping):  # one partner, arrays rather than dicts
        return dataclasses.replace(found, **{fr: ref_out[order[0]], fp: part_out[order[0]]})
    return dataclasses.replace(found, **{fr: {n: ref_out[n] for n in order},
                                         fp: {n: part_out[n] for n in order}})


def _field(result, name: str, partner: str) -> np.ndarray:
    value = getattr(result, name)
    return value[partner] if isinstance(value, Mapping) else value


def sharing(digits: Mapping[str, Sequence[str]]) -> dict[str, dict[str, tuple[str, ...]]]:
    """Per digit, per grid joint, the other digits whose grids span it too."""
    return {
        name: {j: others for j in joints
               if (others := tuple(o for o, oj in digits.items() if o != name and j in oj))}
        for name, joints in digits.items()
    }

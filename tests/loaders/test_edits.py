"""Couplings become mimic joints as Pinocchio defines them; --root locks the rest of a robot."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from handpinch.errors import ModelError, NotFoundError, SpecError
from handpinch.loaders import apply_couplings, lock_outside
from hands_catalog import MODELS

MINI = MODELS / "mini_hand.urdf"


def _model() -> pin.Model:
    return pin.buildModelFromUrdf(str(MINI))


def test_coupling_written_either_way_gives_the_same_motions():
    """j1 = 0.5 j0 + 0.1, and the same relation written as j0 = 2 j1 - 0.2 (inverted)."""
    forward = apply_couplings(_model(), {"j1": ("j0", 0.5, 0.1)}, "mini")
    backward = apply_couplings(_model(), {"j0": ("j1", 2.0, -0.2)}, "mini")
    for model in (forward, backward):
        assert list(model.mimicking_joints) == [model.getJointId("j1")]
        data = model.createData()
        q = pin.neutral(model)
        q[model.joints[model.getJointId("j0")].idx_q] = 0.8
        pin.forwardKinematics(model, data, q)
        reference = _model()
        rdata, rq = reference.createData(), pin.neutral(reference)
        rq[reference.joints[reference.getJointId("j0")].idx_q] = 0.8
        rq[reference.joints[reference.getJointId("j1")].idx_q] = 0.5 * 0.8 + 0.1
        pin.forwardKinematics(reference, rdata, rq)
        np.testing.assert_allclose(data.oMi[model.getJointId("j1")].translation,
                                   rdata.oMi[reference.getJointId("j1")].translation, atol=1e-12)


def test_coupling_errors_carry_the_key():
    with pytest.raises(NotFoundError, match="no joint 'ghost'") as info:
        apply_couplings(_model(), {"j1": ("ghost", 1.0, 0.0)}, "mini")
    assert info.value.name == "ghost" and "couplings.j1" in info.value.where
    with pytest.raises(SpecError, match="multiplier 0") as err:
        apply_couplings(_model(), {"j0": ("j1", 0.0, 0.0)}, "mini")
    assert err.value.key == "couplings.j0" and err.value.path == "mini"
    ball = _model()
    ball.addJoint(0, pin.JointModelSpherical(), pin.SE3.Identity(), "ball")
    with pytest.raises(SpecError, match="'ball' is not an independent 1-DoF joint") as err:
        apply_couplings(ball, {"ball": ("j0", 1.0, 0.0)}, "mini")
    assert err.value.key == "couplings.ball"


def test_lock_outside_keeps_the_subtree_of_root():
    model = lock_outside(_model(), "l0", "mini")
    assert [model.names[j] for j in range(1, model.njoints)] == ["j1"]
    assert lock_outside(_model(), None, "mini").njoints == _model().njoints


def test_lock_outside_unknown_root():
    with pytest.raises(NotFoundError, match="no link 'wrist'") as info:
        lock_outside(_model(), "wrist", "mini")
    assert (info.value.kind, info.value.name) == ("link", "wrist") and "l0" in info.value.valid


def test_lock_outside_that_pinocchio_refuses_is_a_model_error():
    model = apply_couplings(_model(), {"j1": ("j0", 0.5, 0.1)}, "mini")
    with pytest.raises(ModelError, match="cannot lock the joints outside the hand") as info:
        lock_outside(model, "l0", "mini")  # j0 locked while j1 still mimics it
    assert info.value.path == "mini" and info.value.link == "l0"

"""Hand and Digit: unit conversion, digit and frame lookup, the one frame precedence."""

from __future__ import annotations

import numpy as np
import pinocchio as pin
import pytest

from handpinch.errors import FrameNotFound, NotFoundError, OptionError
from handpinch.hand import FRAME_PRECEDENCE, frame_id, to_frame
from handpinch.paper import CASES


def test_span_conversions(case4):
    hl = case4.hand_length
    assert case4.span_m(0.5) == pytest.approx(0.5 * hl) and isinstance(case4.span_m(0.5), float)
    np.testing.assert_allclose(case4.span_m(np.array([0.1, 0.2])), [0.1 * hl, 0.2 * hl])
    assert case4.span_m(0.3, "m") == 0.3 and case4.span_hl(0.3, "hl") == 0.3
    assert case4.span_hl(case4.span_m(0.7)) == pytest.approx(0.7)


@pytest.mark.parametrize("call", ["span_m", "span_hl"])
def test_unknown_unit_is_an_option_error(case1, call):
    with pytest.raises(OptionError, match="must be 'hl'.*'m'.*got 'cm'") as info:
        getattr(case1, call)(0.1, "cm")
    assert info.value.option == "unit"
    assert isinstance(info.value, ValueError)  # callers catching ValueError still do


def test_digit_lookup_and_fingers(case1):
    assert case1.fingers == ("index", "middle", "ring", "little")
    assert case1.digit("index").dof == len(case1.digit("index").joints) == CASES["case1"].finger_dof
    with pytest.raises(NotFoundError, match="no digit 'pinky'") as info:
        case1.digit("pinky")
    assert (info.value.kind, info.value.name) == ("digit", "pinky")
    assert info.value.valid == sorted(case1.digits) and "case1" in info.value.where


def test_frame_lookup_names_the_frames(case1):
    assert case1.model.frames[case1.frame_id("index_tip")].name == "index_tip"
    with pytest.raises(FrameNotFound, match="no frame 'index_nail'") as info:
        case1.frame_id("index_nail")
    assert isinstance(info.value, NotFoundError) and info.value.kind == "frame"
    assert info.value.name == "index_nail" and "index_tip" in info.value.valid
    assert info.value.where == "case1"


def _same_named_model() -> pin.Model:
    """A joint and a body called ``d1`` at different places, and an operational frame ``op``."""
    model = pin.Model()
    j = model.addJoint(0, pin.JointModelRY(), pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.1])), "d1")
    model.addJointFrame(j, 0)
    model.addBodyFrame("d1", j, pin.SE3(np.eye(3), np.array([0.0, 0.0, 0.02])), 0)
    model.addFrame(pin.Frame("op", j, 0, pin.SE3.Identity(), pin.FrameType.OP_FRAME))
    return model


def test_one_precedence_joint_frame_first():
    model = _same_named_model()
    assert FRAME_PRECEDENCE[0] == pin.FrameType.JOINT
    fid = frame_id(model, "d1")
    assert model.frames[fid].type == pin.FrameType.JOINT
    assert model.frames[frame_id(model, "op")].type == pin.FrameType.OP_FRAME
    with pytest.raises(FrameNotFound) as info:
        frame_id(model, "d2", where="test model")
    assert info.value.where == "test model" and set(info.value.valid) >= {"d1", "op"}


def test_to_frame_and_hand_from_world(case4):
    transform = np.eye(4)
    transform[:3, :3] = pin.rpy.rpyToMatrix(0.1, 0.2, 0.3)
    transform[:3, 3] = (1.0, 2.0, 3.0)
    p = np.array([[0.5, -0.5, 0.25], [0.0, 0.0, 0.0]])
    np.testing.assert_allclose(to_frame(transform, p), (transform @ np.c_[p, np.ones(2)].T).T[:, :3])
    np.testing.assert_allclose(case4.hand_from_world @ case4.world_from_hand, np.eye(4), atol=1e-12)

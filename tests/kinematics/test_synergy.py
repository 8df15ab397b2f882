"""PowerGrasp: closures map inside the joint limits, flexion in proportion to the range."""

import pytest
import torch

from kinematics import HandKinematics, PowerGrasp


@pytest.fixture(scope="module")
def hand():
    return HandKinematics()


def test_limits_are_respected_and_reached(hand):
    grasp = PowerGrasp(hand)
    lower, upper = hand.joint_limits
    closure = torch.rand(50, 4, dtype=torch.float64)
    joints = grasp(closure)
    assert joints.shape == (50, 11)
    assert (joints >= lower - 1e-12).all() and (joints <= upper + 1e-12).all()
    full = grasp(torch.ones(1, 4, dtype=torch.float64))[0]
    for name in hand.joint_names:
        index = hand.joint_names.index(name)
        if name.endswith(("proximal_joint", "distal_joint")):
            assert float(full[index]) == pytest.approx(float(upper[index]))


def test_flexion_proportional_presets_fixed(hand):
    grasp = PowerGrasp(hand, opposition=1.0, adduction=0.1)
    lower, upper = hand.joint_limits
    joints = grasp(torch.tensor([[0.25, 0.5, 0.75, 1.0]], dtype=torch.float64))[0]
    for f, finger in enumerate(grasp.fingers):
        for j in grasp.finger_joints()[finger]:
            fraction = (joints[j] - lower[j]) / (upper[j] - lower[j])
            assert float(fraction) == pytest.approx([0.25, 0.5, 0.75, 1.0][f])
    names = hand.joint_names
    assert float(joints[names.index("l_hand_metacarpus_joint")]) == pytest.approx(1.0)
    assert float(joints[names.index("l_hand_index_adduction_joint")]) == pytest.approx(0.1)


def test_shared_closure_and_step(hand):
    grasp = PowerGrasp(hand)
    assert torch.allclose(grasp(torch.tensor([[0.3]], dtype=torch.float64)),
                          grasp(torch.full((1, 4), 0.3, dtype=torch.float64)))
    step = grasp.closure_step(0.02)
    lower, upper = hand.joint_limits
    moved = grasp(step.reshape(1, 4))[0] - grasp(torch.zeros(1, 4, dtype=torch.float64))[0]
    assert float(moved.abs().max()) == pytest.approx(0.02)


@pytest.mark.parametrize("bad", [-0.1, 1.1, float("nan")])
def test_bad_closure(hand, bad):
    with pytest.raises(ValueError, match="closure"):
        PowerGrasp(hand)(torch.tensor([[bad, 0.5, 0.5, 0.5]], dtype=torch.float64))


def test_preset_outside_limits(hand):
    with pytest.raises(ValueError, match="metacarpus"):
        PowerGrasp(hand, opposition=3.0)

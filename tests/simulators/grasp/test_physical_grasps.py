"""Grasps under the physical 6-DoF pose noise: placement by pose, noisy poses, paired checks."""

import numpy as np
import pytest
import torch

from kinematics.se3 import se3_log
from simulators import GraspObjective
from simulators.grasp.physical import noisy_hand_poses, physical_grasps, physical_noise, sigma_point_hand_poses


@pytest.fixture(scope="module")
def bottle():
    return GraspObjective("bottle", dims=2)


def test_grasp_at_the_parameters_pose_is_the_same_grasp(bottle):
    x = torch.tensor([0.5, 0.5], dtype=torch.float64)
    by_params, by_pose = bottle.grasp(x), bottle.grasp_at(bottle.simulator.hand_pose(x), x)
    assert by_params.quality == by_pose.quality and by_params.num_contacts == by_pose.num_contacts
    np.testing.assert_array_equal(by_params.joint_angles, by_pose.joint_angles)


@pytest.mark.parametrize("spec", ["joints:0.5deg", "palm:2mm,1deg"])
def test_noisy_poses_perturb_the_palm_in_six_dof(bottle, spec):
    simulator = bottle.simulator
    model = physical_noise(simulator, spec)
    x = torch.tensor([0.4, 0.6], dtype=torch.float64)
    poses = torch.as_tensor(noisy_hand_poses(simulator, model, x, 4000, seed=3))
    # The real palm (PyBullet places the base's inertial frame) moves by exactly the model's δT.
    palm = torch.as_tensor(simulator.hand_pose(x)) @ simulator.palm_in_base
    relative = torch.linalg.inv(palm) @ poses @ simulator.palm_in_base
    torch.testing.assert_close(relative, model.perturbations(x, 4000, seed=3), atol=1e-9, rtol=0)
    twists = se3_log(relative)
    expected = model.palm_covariance(x.reshape(1, -1))[0]
    # All six components move (depth and tilt too), by the model's covariance (sampling ~2 %).
    ratio = torch.cov(twists.T).diagonal().sqrt() / expected.diagonal().sqrt()
    assert float((ratio - 1).abs().max()) < 0.08, ratio
    sigma = sigma_point_hand_poses(simulator, model, x)
    assert sigma.shape == (13, 4, 4)
    np.testing.assert_allclose(sigma[0], simulator.hand_pose(x), atol=1e-12)


def test_physical_grasps_are_seeded_and_counted(bottle):
    model = physical_noise(bottle.simulator, "joints:0.5deg")
    x = torch.tensor([0.5, 0.5], dtype=torch.float64)
    first, again = (physical_grasps(bottle, x, model, 4, seed=7) for _ in range(2))
    assert first == again and len(first["values"]) == 4 and first["failed"] == 0
    assert all(isinstance(v, bool) for v in first["force_closure"])

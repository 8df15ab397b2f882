"""Grasps under the robot's own pose noise, in all six degrees of freedom.

A grasp ``x`` puts the palm at ``T_obj_palm(x)``; the arm's joint noise (or a palm noise given
directly) moves it to ``T_obj_palm(x) · δT`` with ``δT = T(q)⁻¹ T(q + δq)`` exact through the
arm's FK at the grasp's configuration ``q(x)`` (or ``δT = exp(ξ^)``), so the hand lands off in
depth and tilt too, even when the search is over (dx, dy) only. The hand's base then goes to
``T_obj_palm(x) · δT · T_base_palm⁻¹`` and the grasp is simulated there (``grasp_at``).
``T_obj_palm`` is the palm where PyBullet really puts it (``PyBulletGraspSimulator.palm_in_base``:
PyBullet places the base's inertial frame, 28 mm from the link frame), so the perturbations turn
about the real palm and the pose without noise is the grasp's own.
"""
from __future__ import annotations

from typing import Any, Dict, Optional, Union

import numpy as np
import torch

from kinematics.arm import ArmKinematics
from kinematics.noise import NoiseModel, PhysicalInputNoise, make_noise
from kinematics.noise_spec import NoiseSpec, parse_noise
from simulators.grasp.objective import score_grasps
from simulators.grasp.pybullet_sim import PyBulletGraspSimulator

__all__ = ["noisy_hand_poses", "physical_grasps", "physical_noise", "sigma_point_hand_poses"]


def physical_noise(simulator: PyBulletGraspSimulator, noise: Union[str, NoiseSpec, NoiseModel],
                   per_point: bool = False, arm: Optional[ArmKinematics] = None, length: float = 0.1
                   ) -> PhysicalInputNoise:
    """The physical noise model of a simulator's grasps (its ``GraspPose``).

    Args:
        simulator: gives the pose map (facet, placement, dims).
        noise: ``"joints:0.5deg"``, ``"palm:2mm,1deg"``, a parsed ``NoiseSpec`` or a noise model.
        per_point: covariance per grasp (IK at each) or the facet centre's for all.
        arm: the arm to use for joint noise (default: ``ArmKinematics()``).
        length: the rotation-to-translation length of ``kinematics.noise.parameter_covariance``.

    Raises:
        ValueError: a malformed noise string (``kinematics.noise_spec.parse_noise``).
    """
    if isinstance(noise, str):
        noise = parse_noise(noise)
    if isinstance(noise, NoiseSpec):
        noise = make_noise(noise, arm)
    correction = torch.linalg.inv(simulator.hand.palm_frame.to(torch.float64)) @ simulator.palm_in_base
    return PhysicalInputNoise(simulator.pose, noise, per_point=per_point, length=length, palm_correction=correction)


def _base_from_palm(simulator: PyBulletGraspSimulator) -> torch.Tensor:
    return torch.linalg.inv(simulator.palm_in_base)


def noisy_hand_poses(simulator: PyBulletGraspSimulator, model: PhysicalInputNoise, x, num_samples: int,
                     seed: int = 0) -> np.ndarray:
    """``num_samples x 4 x 4`` hand base poses around grasp ``x`` (d,): ``T_obj_palm(x) δT T_base_palm⁻¹``."""
    x = torch.as_tensor(x, dtype=torch.float64).reshape(1, -1)
    palm = model.object_palm(x)[0]
    return (palm @ model.perturbations(x[0], num_samples, seed) @ _base_from_palm(simulator)).numpy()


def sigma_point_hand_poses(simulator: PyBulletGraspSimulator, model: PhysicalInputNoise, x) -> np.ndarray:
    """The 13 hand base poses of the unscented palm perturbations at grasp ``x`` (centre first)."""
    x = torch.as_tensor(x, dtype=torch.float64).reshape(1, -1)
    palm = model.object_palm(x)[0]
    return (palm @ model.sigma_perturbations(x[0]) @ _base_from_palm(simulator)).numpy()


def physical_grasps(objective: Any, x, model: PhysicalInputNoise, num_samples: int = 100, seed: int = 0,
                    on_failure: float = 0.0, tick=None) -> Dict[str, Any]:
    """Grasp ``x`` re-simulated under ``num_samples`` 6-DoF pose errors (``noisy_hand_poses``).

    Args:
        objective: a ``GraspObjective`` (its retry is used) or a ``PyBulletGraspSimulator``.
        x: the grasp's parameters (d,).
        model: ``physical_noise(...)`` of the same simulator.
        num_samples: noisy grasps N.
        seed: seed of the pose errors (same seed, same errors: pairs two grasps' checks).
        on_failure: quality scored by a simulation that fails even after the retry.
        tick: optional callable, called after each grasp.

    Returns:
        ``{"values": N qualities, "force_closure": N bools, "failed": count}``; the summary
        (mean, worst, std, share in force closure) is ``ubotorch.experiments.studies.physical.physical_robustness``.
    """
    simulator = getattr(objective, "simulator", objective)
    return score_grasps(lambda pose: objective.grasp_at(pose, x), noisy_hand_poses(simulator, model, x, num_samples, seed),
                        on_failure, tick)

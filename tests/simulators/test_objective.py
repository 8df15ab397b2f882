"""GraspObjective: values, retry on a fresh client, clear errors."""

import pybullet as p
import pytest
import torch

from simulators.objective import GraspObjective, GraspSimulationError
from simulators.pybullet_sim import PyBulletGraspSimulator


class _Failing(PyBulletGraspSimulator):
    """A simulator whose first ``failures`` grasps raise like a dead PyBullet server."""

    budget = {"left": 0}

    def grasp(self, params):
        if self.budget["left"] > 0:
            self.budget["left"] -= 1
            raise p.error("Not connected to physics server.")
        return super().grasp(params)


@pytest.fixture(scope="module")
def hand():
    from kinematics import HandKinematics

    return HandKinematics()


def test_value_and_batch(hand):
    objective = GraspObjective("bottle", hand=hand)
    x = torch.tensor([0.5, 0.5], dtype=torch.float64)
    value = objective(x)
    assert isinstance(value, float) and value > 0
    batch = objective(torch.stack([x, x]))
    assert batch.shape == (2,) and float(batch[0]) == value
    with pytest.raises(ValueError, match="x must"):
        objective(torch.zeros(3, dtype=torch.float64))


def test_retry_on_fresh_client(hand):
    _Failing.budget["left"] = 1
    objective = GraspObjective(simulator_factory=lambda: _Failing("bottle", hand=hand))
    first = objective.simulator
    value = objective(torch.tensor([0.5, 0.5], dtype=torch.float64))
    assert value > 0 and objective.failures == 1 and objective.simulator is not first


def test_second_failure_raises(hand):
    _Failing.budget["left"] = 2
    objective = GraspObjective(simulator_factory=lambda: _Failing("bottle", hand=hand))
    with pytest.raises(GraspSimulationError):
        objective(torch.tensor([0.5, 0.5], dtype=torch.float64))


def test_bad_object_fails_at_construction(tmp_path):
    with pytest.raises(FileNotFoundError):
        GraspObjective(str(tmp_path / "missing.obj"))
    broken = tmp_path / "broken.obj"
    broken.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(ValueError):
        GraspObjective(str(broken))

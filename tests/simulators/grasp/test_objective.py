"""GraspObjective: values, in-place retry on a rebuilt client, clear errors."""

import pybullet as p
import pytest
import torch

from simulators.objects.catalog import Placement
from simulators.grasp.objective import GraspObjective, GraspSimulationError
from simulators.grasp.pybullet_sim import PyBulletGraspSimulator


class _DeadAfterConnect(PyBulletGraspSimulator):
    """A simulator whose every rebuilt client dies at once (a server that keeps crashing)."""

    def connect(self):
        super().connect()
        if getattr(self, "_setup_done", False):
            p.disconnect(physicsClientId=self.client)

    def _setup_closing(self):
        super()._setup_closing()
        self._setup_done = True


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


def test_retry_rebuilds_the_client_in_place(hand):
    objective = GraspObjective("bottle", hand=hand)
    held = objective.simulator
    x = torch.tensor([0.5, 0.5], dtype=torch.float64)
    expected = objective(x)
    p.disconnect(physicsClientId=held.client)  # the server dies under the objective
    value = objective(x)
    assert value == expected and objective.failures == 1
    assert objective.simulator is held, "the retry must not swap the simulator"
    # The reference held from before the failure works on the rebuilt client.
    assert held.grasp(x).quality == expected
    held.close()


def test_second_failure_raises(hand):
    simulator = _DeadAfterConnect("bottle", hand=hand)
    objective = GraspObjective(simulator=simulator)
    p.disconnect(physicsClientId=simulator.client)
    with pytest.raises(GraspSimulationError, match="failed twice"):
        objective(torch.tensor([0.5, 0.5], dtype=torch.float64))
    assert objective.failures == 1 and objective.simulator is simulator


def test_placement_and_overrides(hand):
    objective = GraspObjective("mug", placement=Placement(facet=2, thumb=1), thumb=3, hand=hand)
    assert objective.simulator.placement == Placement(facet=2, thumb=3)
    assert (objective.simulator.facet, objective.simulator.thumb) == (2, 3)
    objective.simulator.close()


def test_bad_object_fails_at_construction(tmp_path):
    with pytest.raises(FileNotFoundError):
        GraspObjective(str(tmp_path / "missing.obj"))
    broken = tmp_path / "broken.obj"
    broken.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\n")
    with pytest.raises(ValueError):
        GraspObjective(str(broken))

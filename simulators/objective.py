"""The grasp simulator as a black-box objective for the optimiser: x in [0, 1]^dims -> quality."""

from __future__ import annotations

from typing import Callable, Optional

import pybullet as p
import torch

from simulators.pybullet_sim import PyBulletGraspSimulator

__all__ = ["GraspObjective", "GraspSimulationError"]


class GraspSimulationError(RuntimeError):
    """A grasp could not be simulated, even on a fresh PyBullet client (recorded as a failure)."""


class GraspObjective:
    """Callable grasp quality, robust enough for long optimisation runs.

    ``f(x) = PyBulletGraspSimulator(...).grasp(x).quality``. A PyBullet error is retried once on a
    freshly built simulator (new client); a second failure raises ``GraspSimulationError``.

    Args:
        object: object name, mesh file or mesh (checked here, at construction).
        dims, facet, thumb, metric: as ``PyBulletGraspSimulator`` (``None``: the object's default
            placement, ``simulators.pybullet_sim.DEFAULT_PLACEMENT``).
        simulator_factory: builds the simulator (the default passes the arguments above and
            ``simulator_kwargs``); tests inject a failing one.
        **simulator_kwargs: further ``PyBulletGraspSimulator`` arguments.
    """

    def __init__(self, object="bottle", dims: int = 2, facet: Optional[int] = None, thumb: Optional[int] = None,
                 metric: str = "simox", simulator_factory: Optional[Callable[[], PyBulletGraspSimulator]] = None,
                 **simulator_kwargs) -> None:
        self.dims = dims
        self._factory = simulator_factory or (lambda: PyBulletGraspSimulator(
            object, metric=metric, facet=facet, thumb=thumb, dims=dims, **simulator_kwargs))
        self.simulator = self._factory()
        self.failures = 0

    def _quality(self, x: torch.Tensor) -> float:
        try:
            return float(self.simulator.grasp(x).quality)
        except p.error:
            self.failures += 1
            self.simulator = self._factory()
            try:
                return float(self.simulator.grasp(x).quality)
            except p.error as error:
                raise GraspSimulationError(f"grasp at {x.tolist()} failed twice: {error}") from error

    def __call__(self, x) -> float | torch.Tensor:
        """Quality at ``x`` of shape ``(dims,)`` (a float) or ``(B, dims)`` (a tensor of ``B``)."""
        x = torch.as_tensor(x, dtype=torch.float64)
        if x.dim() == 2:
            return torch.tensor([self._quality(row) for row in x], dtype=torch.float64)
        if x.shape != (self.dims,):
            raise ValueError(f"x must have shape ({self.dims},) or (B, {self.dims}), got {tuple(x.shape)}")
        return self._quality(x)

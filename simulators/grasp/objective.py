"""The grasp simulator as a black-box objective for the optimiser: x in [0, 1]^dims -> quality.

Recovery, not policy: a PyBullet error is retried once on a rebuilt client and a second one
raises ``GraspSimulationError``. What a failure scores is the caller's choice
(``ubotorch.evaluation.FailureTolerant``, the loop's ``on_failure``).
"""

from __future__ import annotations

from typing import Any, Callable, Dict, Iterable, Optional

import pybullet as p
import torch

from simulators.objects.catalog import Placement
from simulators.grasp.result import GraspResult
from simulators.grasp.pybullet_sim import PyBulletGraspSimulator

__all__ = ["GraspObjective", "GraspSimulationError", "score_grasps"]


class GraspSimulationError(RuntimeError):
    """A grasp could not be simulated, even on a rebuilt PyBullet client."""


class GraspObjective:
    """Callable grasp quality, robust enough for long optimisation runs.

    ``f(x) = simulator.grasp(x).quality``. On a PyBullet error the simulator rebuilds its client
    in place (``PyBulletGraspSimulator.connect``) and the grasp is retried once; a second failure
    raises ``GraspSimulationError``. ``self.simulator`` is never replaced, so a reference to it
    held elsewhere stays valid.

    Args:
        object: object name, mesh file or mesh (checked here, at construction).
        dims, placement, facet, thumb, metric: as ``PyBulletGraspSimulator`` (``None``: the
            object's ``simulators.objects.catalog.default_placement``).
        simulator: an already built simulator to wrap instead (the other arguments are then
            ignored and ``dims`` is the simulator's).
        **simulator_kwargs: further ``PyBulletGraspSimulator`` arguments.

    Attributes:
        simulator: the ``PyBulletGraspSimulator``.
        failures: how many grasps needed the retry.
    """

    def __init__(self, object="bottle", dims: int = 2, placement: Optional[Placement] = None,
                 facet: Optional[int] = None, thumb: Optional[int] = None, metric: str = "simox",
                 simulator: Optional[PyBulletGraspSimulator] = None, **simulator_kwargs) -> None:
        if simulator is None:
            simulator = PyBulletGraspSimulator(object, metric=metric, placement=placement, dims=dims, facet=facet,
                                               thumb=thumb, **simulator_kwargs)
        self.simulator = simulator
        self.dims = simulator.dims
        self.failures = 0

    def grasp(self, x) -> GraspResult:
        """The simulated grasp at ``x`` (``(dims,)``), with the one retry on a rebuilt client.

        Raises:
            GraspSimulationError: PyBullet failed twice.
        """
        x = torch.as_tensor(x, dtype=torch.float64)
        try:
            return self.simulator.grasp(x)
        except p.error:
            self.failures += 1
        try:
            self.simulator.connect()
            return self.simulator.grasp(x)
        except p.error as error:
            raise GraspSimulationError(f"grasp at {x.tolist()} failed twice: {error}") from error

    def grasp_at(self, hand_pose, params=None) -> GraspResult:
        """``simulator.grasp_at`` with the same one retry on a rebuilt client.

        Raises:
            GraspSimulationError: PyBullet failed twice.
        """
        try:
            return self.simulator.grasp_at(hand_pose, params)
        except p.error:
            self.failures += 1
        try:
            self.simulator.connect()
            return self.simulator.grasp_at(hand_pose, params)
        except p.error as error:
            raise GraspSimulationError(f"grasp at hand pose {hand_pose!r} failed twice: {error}") from error

    def _quality(self, x: torch.Tensor) -> float:
        return float(self.grasp(x).quality)

    def __call__(self, x) -> float | torch.Tensor:
        """Quality at ``x`` of shape ``(dims,)`` (a float) or ``(B, dims)`` (a tensor of ``B``)."""
        x = torch.as_tensor(x, dtype=torch.float64)
        if x.dim() == 2:
            return torch.tensor([self._quality(row) for row in x], dtype=torch.float64)
        if x.shape != (self.dims,):
            raise ValueError(f"x must have shape ({self.dims},) or (B, {self.dims}), got {tuple(x.shape)}")
        return self._quality(x)


def score_grasps(grasp: Callable[[Any], GraspResult], inputs: Iterable[Any], on_failure: float = 0.0,
                 tick: Optional[Callable[[], None]] = None) -> Dict[str, Any]:
    """Simulate one grasp per input; a simulation that raises scores ``on_failure``, no closure.

    Args:
        grasp: input -> ``GraspResult`` (e.g. ``GraspObjective.grasp`` for parameters, or a
            pose-taking call); may raise.
        inputs: the N inputs (perturbed parameters, perturbed hand poses).
        on_failure: the quality a failed simulation scores (the caller's failure policy).
        tick: optional callable, called after each grasp.

    Returns:
        ``{"values": N qualities, "force_closure": N bools, "failed": count}``.
    """
    values, closed, failed = [], [], 0
    for item in inputs:
        try:
            outcome = grasp(item)
            values.append(float(outcome.quality))
            closed.append(bool(outcome.force_closure))
        except Exception:  # noqa: BLE001 - a failed simulation scores the caller's value
            values.append(float(on_failure))
            closed.append(False)
            failed += 1
        if tick is not None:
            tick()
    return {"values": values, "force_closure": closed, "failed": failed}

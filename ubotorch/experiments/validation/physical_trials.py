"""Lift-and-shake trials of the main job's answer under a ``--noise`` job's physical noise.

Trial ``i`` puts the hand's base at ``simulators.grasp.physical.noisy_hand_poses(simulator, model, x, 1,
derive_seed("validate", seed, i))``: one 6-DoF palm error per trial, drawn from the same model the
robustness check uses, seeded by (seed, i) so that a validation grown from N to M trials keeps its
first N (as the isotropic trials of ``validation.trials.trial_params`` do).
"""
from __future__ import annotations

import contextlib
import dataclasses
import math
import time
from typing import Any, Dict, Sequence, Tuple

import numpy as np

from ubotorch.loop.seeding import derive_seed

__all__ = ["PhysicalTrials", "of_problem"]


class PhysicalTrials:
    """A ``perturbation`` of ``validation.trials.run_trials``: trials under a physical noise model.

    Args:
        model: ``simulators.grasp.physical.physical_noise`` of the validator's simulator.
        noise: the ``--noise`` string (the trial file's header records it).
    """

    def __init__(self, model, noise: str) -> None:
        self.model = model
        self.noise = f"--noise {noise} (6-DoF palm errors)"

    def hand_pose(self, simulator, x: Sequence[float], seed: int, index: int) -> np.ndarray:
        """The 4 x 4 hand base pose (object frame) of trial ``index`` around grasp ``x``."""
        from simulators.grasp.physical import noisy_hand_poses

        return noisy_hand_poses(simulator, self.model, list(x), 1, derive_seed("validate", seed, index))[0]

    def __call__(self, validator, x: Sequence[float], seed: int, index: int) -> Tuple[Dict[str, Any], Any]:
        """``({"params", "hand_pose"}, DynamicOutcome)`` of trial ``index``; a failed simulation is a failed trial."""
        from simulators.dynamic import DynamicOutcome

        started, pose = time.perf_counter(), self.hand_pose(validator.simulator, x, seed, index)
        fields = {"params": [float(v) for v in x], "hand_pose": pose.tolist()}
        try:
            result = validator.simulator.grasp_at(pose, list(x))
        except Exception as error:  # noqa: BLE001 - as DynamicGraspValidator.trial: a failed grasp fails the trial
            with contextlib.suppress(Exception):
                validator.simulator.connect()
            return fields, DynamicOutcome(False, math.nan, math.nan, math.nan, False, math.nan, 0.0, False, 0,
                                          error=f"static grasp: {type(error).__name__}: {error}",
                                          seconds=time.perf_counter() - started)
        return fields, dataclasses.replace(validator.simulate(result), seconds=time.perf_counter() - started)


def of_problem(simulator, pose_noise: str) -> PhysicalTrials:
    """The trials of a problem whose answers are validated under the physical noise ``pose_noise`` (a ``--noise`` string)."""
    from simulators.grasp.physical import physical_noise

    return PhysicalTrials(physical_noise(simulator, pose_noise), pose_noise)

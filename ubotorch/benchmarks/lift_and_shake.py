"""Seconds of one lift-and-shake trial on one core, in PyBullet and in MuJoCo, against a static grasp.

The trials are the default protocol's (``simulators.LiftAndShake``) on grasps of a light object
(the glass) at random poses; the baseline measured in the same run is the static grasp of the
same poses (``PyBulletGraspSimulator.grasp``), so ``trial_over_static`` holds on another machine
better than the seconds do. Times are process (CPU) times. Needs the simulator (PyBullet);
MuJoCo's row is ``None`` without the ``mujoco`` package.
"""
from __future__ import annotations

import time
from typing import Any, Callable, Dict, Optional

import numpy as np

__all__ = ["lift_and_shake_speed"]


def lift_and_shake_speed(object_name: str = "glass", count: int = 5, seed: int = 0,
                         log: Callable[[str], None] = lambda message: None) -> Dict[str, Any]:
    """CPU seconds per trial of ``count`` grasps at random 2-D poses (approach collisions skipped).

    Returns:
        object, count, static_seconds (per static grasp), engines ({engine: {seconds_per_trial,
        held, trial_over_static}} or None), mujoco_over_pybullet.

    Raises:
        ValueError: ``count < 1``.
        ImportError: PyBullet is missing.
    """
    from simulators import PyBulletGraspSimulator
    from simulators.dynamic.engines import ENGINES, engine_available, make_validator

    if int(count) < 1:
        raise ValueError(f"count must be >= 1, got {count!r}")
    simulator = PyBulletGraspSimulator(object_name)
    try:
        rng = np.random.default_rng(seed)
        results = []
        while len(results) < count:
            params = rng.random((4 * count, simulator.dims))
            start = time.process_time()
            batch = [simulator.grasp(x) for x in params]
            static = (time.process_time() - start) / len(batch)
            results += [r for r in batch if not r.collided_at_approach][:count - len(results)]
        log(f"  {object_name}: {count} lift-and-shake trials per engine (static grasp {1e3 * static:.1f} ms)")
        engines: Dict[str, Optional[Dict[str, Any]]] = {}
        for engine in ENGINES:
            if not engine_available(engine):
                engines[engine] = None
                continue
            validator = make_validator(engine, simulator)
            try:
                validator.simulate(results[0])  # warm caches outside the timed part
                start = time.process_time()
                outcomes = [validator.simulate(r) for r in results]
                seconds = (time.process_time() - start) / count
            finally:
                validator.close()
            engines[engine] = {"seconds_per_trial": seconds, "held": int(sum(o.held for o in outcomes)),
                               "trial_over_static": seconds / static}
            log(f"    {engine}: {seconds:.3f} s per trial = {seconds / static:.0f} static grasps")
        ratio = (engines["mujoco"]["seconds_per_trial"] / engines["pybullet"]["seconds_per_trial"]
                 if engines.get("mujoco") and engines.get("pybullet") else None)
        return {"object": object_name, "count": count, "static_seconds": static, "engines": engines,
                "mujoco_over_pybullet": ratio}
    finally:
        simulator.close()

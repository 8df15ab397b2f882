"""Grasp evaluations per second on one core, and where a grasp's time goes.

A grasp is the simulator's whole ``grasp(x)``: placing the open hand and checking the approach,
closing each finger until it would collide, the contact query and the wrench-space quality.
Needs the simulator (PyBullet); :func:`grasp_speed` raises ImportError without it.
"""
from __future__ import annotations

import time
from typing import Any, Callable, Dict

import numpy as np

__all__ = ["STAGES", "grasp_speed"]

#: The stages of one grasp, timed one by one.
STAGES = ("approach", "closing", "contacts", "quality")


def grasp_speed(object_name: str = "bottle", count: int = 400, seed: int = 0,
                log: Callable[[str], None] = lambda message: None) -> Dict[str, Any]:
    """Rate of whole grasp evaluations and the per-stage split, from ``count`` random 2-D poses.

    The poses are graded twice: once through ``simulator.grasp`` (the rate), then stage by stage
    (the split; a pose that collides at the approach stops there, a grasp with fewer than two
    contacts gets no quality).

    Args:
        object_name: a catalogue object (``simulators.objects.catalog``).
        count: number of random poses (>= 1).
        seed: seed of the poses.
        log: called with one line when the simulator is ready.

    Returns:
        object, facet, thumb, count, grasps_per_second, ms_per_grasp, split_ms (stage -> ms per
        grasp), split_share (stage -> fraction of the staged time), collided, scored, positive.
    """
    from simulators.grasp.pybullet_sim import PyBulletGraspSimulator
    from simulators.quality.wrench_space import evaluate_grasp_quality

    if int(count) < 1:
        raise ValueError(f"count must be >= 1, got {count!r}")
    count = int(count)
    simulator = PyBulletGraspSimulator(object_name)
    try:
        log(f"  {object_name}: {count} random poses")
        params = np.random.default_rng(seed).random((count, simulator.dims))
        simulator.grasp(params[0])  # warm caches outside the timed part
        start = time.perf_counter()
        results = [simulator.grasp(x) for x in params]
        total = time.perf_counter() - start
        split = dict.fromkeys(STAGES, 0.0)
        for x in params:
            t0 = time.perf_counter()
            simulator.place(x)
            collided = simulator.approach_collides()
            t1 = time.perf_counter()
            split["approach"] += t1 - t0
            if collided:
                continue
            simulator.close_hand()
            t2 = time.perf_counter()
            contacts = simulator.contacts()
            t3 = time.perf_counter()
            split["closing"] += t2 - t1
            split["contacts"] += t3 - t2
            if len(contacts) >= 2:
                evaluate_grasp_quality(np.array([c.point for c in contacts]), np.array([c.normal for c in contacts]),
                                       simulator.wrench_space, metric=simulator.metric)
                split["quality"] += time.perf_counter() - t3
        staged = sum(split.values()) or 1.0
        return dict(
            object=object_name, facet=simulator.facet, thumb=simulator.thumb, count=count,
            grasps_per_second=count / total, ms_per_grasp=1e3 * total / count,
            split_ms={k: 1e3 * v / count for k, v in split.items()},
            split_share={k: v / staged for k, v in split.items()},
            collided=int(sum(r.collided_at_approach for r in results)),
            scored=int(sum(r.num_contacts >= 2 and not r.collided_at_approach for r in results)),
            positive=int(sum(r.quality > 0 for r in results)),
        )
    finally:
        simulator.close()

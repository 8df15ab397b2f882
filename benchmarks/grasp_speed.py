"""Grasp evaluations per second on one core, and where the time goes.

Usage: ``python benchmarks/grasp_speed.py [object] [n]`` (defaults: bottle, 400 random 2-D poses).
Prints the rate and the split between placing the hand (pose + approach check), the closing loop,
the contact query and the quality (wrench hulls).
"""

from __future__ import annotations

import sys
import time

import numpy as np

from simulators.pybullet_sim import PyBulletGraspSimulator
from simulators.quality import evaluate_grasp_quality


def main(object_name: str = "bottle", count: int = 400) -> None:
    simulator = PyBulletGraspSimulator(object_name)
    params = np.random.default_rng(0).random((count, simulator.dims))
    simulator.grasp(params[0])  # warm caches outside the timed part
    start = time.perf_counter()
    results = [simulator.grasp(x) for x in params]
    total = time.perf_counter() - start
    # Same poses again, timing each stage of PyBulletGraspSimulator.grasp on its own.
    split = dict(approach=0.0, closing=0.0, contacts=0.0, quality=0.0)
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
    staged = sum(split.values())
    collided = sum(r.collided_at_approach for r in results)
    scored = sum(r.num_contacts >= 2 and not r.collided_at_approach for r in results)
    print(f"{object_name}, facet {simulator.facet}, thumb {simulator.thumb}, {count} random 2-D poses")
    print(f"  {count / total:.1f} grasp evaluations/s ({1e3 * total / count:.2f} ms each)")
    print(f"  poses: {collided} collide at approach, {scored} scored (>= 2 contacts), "
          f"{sum(r.quality > 0 for r in results)} with quality > 0")
    for name, seconds in split.items():
        print(f"  {name:9s} {1e3 * seconds / count:6.2f} ms/grasp  {100 * seconds / staged:5.1f} %")
    simulator.close()


if __name__ == "__main__":
    main(sys.argv[1] if len(sys.argv) > 1 else "bottle", int(sys.argv[2]) if len(sys.argv) > 2 else 400)

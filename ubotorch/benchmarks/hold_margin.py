"""Grasps per second with the hold margin, against Ferrari-Canny's epsilon in the same process.

A grasp is the simulator's whole ``grasp(x)``, closing included. The metrics' simulators share
the hand and take turns over the same random poses (the median of ``rounds`` turns each), so
their ratio holds on another machine better than either rate; Simox's metric, whose rate the
suite's grasp part records, is timed too, so a loaded machine's rates can be related to it. The split says where a
hold-margin grasp's time goes: the closing alone (approach check, closing, contact query), the
contacts' Jacobians (one forward-kinematics call) and the linear programme; a batched re-scoring
of the stored contacts (one forward-kinematics call for all grasps) gives the margin's own rate.

``python -m ubotorch.benchmarks.hold_margin [--object glass] [--count 200]`` prints the table.
"""
from __future__ import annotations

import argparse
import statistics
import time
from typing import Any, Callable, Dict, List

import numpy as np

__all__ = ["TARGET_GRASPS_PER_SECOND", "hold_margin_speed", "main"]

#: The rate the hold margin should reach, closing included.
TARGET_GRASPS_PER_SECOND = 200.0


def _rate(grasp: Callable[[Any], Any], poses: np.ndarray) -> float:
    start = time.perf_counter()
    for x in poses:
        grasp(x)
    return len(poses) / (time.perf_counter() - start)


def _closing_only(simulator, x) -> None:
    """The simulator's grasp without the quality: place, approach check, closing, contacts."""
    simulator.place(x)
    if not simulator.approach_collides():
        simulator.close_hand()
        simulator.contacts()


def hold_margin_speed(object_name: str = "glass", count: int = 200, rounds: int = 3, seed: int = 0,
                      log: Callable[[str], None] = lambda message: None) -> Dict[str, Any]:
    """Rates of whole grasps with the hold margin, with Ferrari-Canny's epsilon and with no quality.

    Args:
        object_name: a catalogue object.
        count: random 2-D poses (>= 1).
        rounds: turns per contender (>= 1); the median rate counts.
        seed: seed of the poses.
        log: called with one line when the simulators are ready.

    Returns:
        object, count, rounds, grasps_per_second (hold margin, closing included),
        ferrari_canny_grasps_per_second, closing_only_grasps_per_second,
        simox_grasps_per_second, ratio_vs_ferrari_canny (hold-margin rate / Ferrari-Canny rate),
        ratio_vs_simox, target_grasps_per_second,
        scored (grasps with >= 2 contacts), margin_ms (Jacobians and programme per scored grasp,
        from the batched re-scoring), jacobian_ms_batched, margins_per_second, holding (alpha >= 1).
    """
    from simulators.quality.hold_margin import hold_quality
    from simulators.grasp.pybullet_sim import PyBulletGraspSimulator

    if int(count) < 1 or int(rounds) < 1:
        raise ValueError(f"count and rounds must be >= 1, got {count!r} and {rounds!r}")
    margin = PyBulletGraspSimulator(object_name, metric="hold-margin")
    epsilon = PyBulletGraspSimulator(object_name, metric="ferrari-canny", hand=margin.hand)
    simox = PyBulletGraspSimulator(object_name, metric="simox", hand=margin.hand)
    try:
        poses = np.random.default_rng(seed).random((int(count), margin.dims))
        log(f"  {object_name}: {len(poses)} random poses, {rounds} turns per metric")
        for simulator in (margin, epsilon, simox):
            simulator.grasp(poses[0])  # warm caches outside the timed part
        rates: Dict[str, List[float]] = {"hold-margin": [], "ferrari-canny": [], "simox": [], "closing": []}
        for _ in range(int(rounds)):
            rates["hold-margin"].append(_rate(margin.grasp, poses))
            rates["ferrari-canny"].append(_rate(epsilon.grasp, poses))
            rates["simox"].append(_rate(simox.grasp, poses))
            rates["closing"].append(_rate(lambda x: _closing_only(margin, x), poses))
        rate = {name: statistics.median(values) for name, values in rates.items()}
        results = [margin.grasp(x) for x in poses]
        scored = [r for r in results if r.hold is not None]
        timing = _batched_margin(margin, scored, hold_quality)
        return dict(object=object_name, count=len(poses), rounds=int(rounds),
                    grasps_per_second=rate["hold-margin"], ferrari_canny_grasps_per_second=rate["ferrari-canny"],
                    closing_only_grasps_per_second=rate["closing"], simox_grasps_per_second=rate["simox"],
                    ratio_vs_ferrari_canny=rate["hold-margin"] / rate["ferrari-canny"],
                    ratio_vs_simox=rate["hold-margin"] / rate["simox"],
                    target_grasps_per_second=TARGET_GRASPS_PER_SECOND, scored=len(scored),
                    holding=int(sum(r.hold.alpha >= 1.0 for r in scored)), **timing)
    finally:
        for simulator in (margin, epsilon, simox):
            simulator.close()


def _batched_margin(simulator, scored, hold_quality) -> Dict[str, float]:
    """The margin alone on stored contacts: every Jacobian in one call, then one programme each."""
    if not scored:
        return {"margin_ms": float("nan"), "jacobian_ms_batched": float("nan"), "margins_per_second": float("nan")}
    scorer = simulator._hold
    links = [c.link for r in scored for c in r.contacts]
    points = np.array([c.point for r in scored for c in r.contacts])
    index = np.repeat(np.arange(len(scored)), [len(r.contacts) for r in scored])
    bases = simulator.link_pose(np.array([r.hand_pose for r in scored]))
    joints = np.array([r.joint_angles for r in scored])
    start = time.perf_counter()
    jacobians = scorer.jacobian(joints, links, points, bases, grasp_index=index)
    middle = time.perf_counter()
    for i, result in enumerate(scored):
        rows = index == i
        normals = np.array([c.normal for c in result.contacts])
        hold_quality(points[rows], normals, scorer.mesh, jacobians[rows], scorer.settings, scorer.jacobian.joint_names)
    end = time.perf_counter()
    return {"margin_ms": 1e3 * (end - start) / len(scored), "jacobian_ms_batched": 1e3 * (middle - start) / len(scored),
            "margins_per_second": len(scored) / (end - start)}


def main(argv=None) -> int:
    """Print the hold margin's speed table (one thread)."""
    from .timing import single_thread

    parser = argparse.ArgumentParser(prog="python -m ubotorch.benchmarks.hold_margin",
                                     description=__doc__.split("\n")[0])
    parser.add_argument("--object", default="glass", help="catalogue object (default: glass)")
    parser.add_argument("--count", type=int, default=200, help="random poses (default: 200)")
    parser.add_argument("--rounds", type=int, default=3, help="turns per metric, median counts (default: 3)")
    args = parser.parse_args(argv)
    if args.count < 1 or args.rounds < 1:
        parser.error(f"--count and --rounds must be >= 1, got {args.count} and {args.rounds}")
    with single_thread():
        row = hold_margin_speed(args.object, args.count, args.rounds, log=print)
    print(f"{'grasps per second, hold margin (closing included)':<52}{row['grasps_per_second']:8.1f}"
          f"   (target {row['target_grasps_per_second']:.0f})")
    print(f"{'grasps per second, Ferrari-Canny (same poses)':<52}{row['ferrari_canny_grasps_per_second']:8.1f}")
    print(f"{'ratio hold margin / Ferrari-Canny':<52}{row['ratio_vs_ferrari_canny']:8.2f}")
    print(f"{'grasps per second, Simox (same poses)':<52}{row['simox_grasps_per_second']:8.1f}"
          f"   (ratio {row['ratio_vs_simox']:.2f})")
    print(f"{'grasps per second, closing alone (no quality)':<52}{row['closing_only_grasps_per_second']:8.1f}")
    print(f"{'margin alone per scored grasp (ms), batched':<52}{row['margin_ms']:8.2f}"
          f"   (Jacobians {row['jacobian_ms_batched']:.3f} ms)")
    print(f"{'scored grasps, of which alpha >= 1':<52}{row['scored']:>5} {row['holding']:>4}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())

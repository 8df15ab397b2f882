"""Do grasps hold more often on the side-wrap rule's placement than on the per-object defaults, and with a guarded approach?

Usage: ``python benchmarks/placement_rule.py [--objects glass,mug,...] [--grid 3] [--trials 4]
[--noise 0.03] [--workers 2] [--out out/placement_rule.json]`` (the committed run:
``--out results/grasp_hold/placement_rule.json``).

Per object and placement (``default``: ``simulators.objects.catalog.default_placement``;
``side-wrap``: ``simulators.objects.placement_rules.side_wrap_placement``; each also with the
guarded approach, ``, contact``: ``Placement.approach = "contact"``), the grasps of a
``grid x grid`` lattice of ``(dx, dy)`` over the middle of the parameter box (0.3 to 0.7 per axis), each lifted
and shaken at its nominal pose and ``trials`` times under the input noise σₓ (the validation's
seeded draws, ``ubotorch.experiments.validation.trials.trial_params``), with the default
protocol. The same lattice and draws for both placements, so the difference is the placement's.
Writes the JSON atomically (one entry per object, placement: facet, thumb, grasps that held at
their nominal pose, held trials under the noise, approach collisions).
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Dict

import numpy as np


def _placements(name: str) -> Dict[str, Any]:
    from simulators.objects.catalog import default_placement
    from simulators.objects.placement_rules import side_wrap_for

    rules = {"default": default_placement(name), "side-wrap": side_wrap_for(name)}
    return {**rules, **{f"{label}, contact": rule.override(approach="contact") for label, rule in rules.items()}}


def sweep_object(name: str, grid: int, trials: int, noise: float) -> Dict[str, Any]:
    """``{placement: {facet, thumb, grasps, held_nominal, held_noisy, noisy_trials, collided, seconds}}``."""
    from simulators import PyBulletGraspSimulator
    from simulators.dynamic.validator import DynamicGraspValidator
    from ubotorch.experiments.validation.trials import trial_params
    from ubotorch.loop.seeding import derive_seed

    lattice = [(float(a), float(b)) for a in np.linspace(0.3, 0.7, grid) for b in np.linspace(0.3, 0.7, grid)]
    entry: Dict[str, Any] = {}
    for label, placement in _placements(name).items():
        simulator = PyBulletGraspSimulator(name, placement=placement)
        validator = DynamicGraspValidator(simulator)
        started, nominal, noisy, collided = time.perf_counter(), 0, 0, 0
        try:
            for k, x in enumerate(lattice):
                outcome = validator.trial(np.array(x))
                nominal += outcome.held
                collided += outcome.collided_at_approach
                key = derive_seed("placement-rule", name, k)
                noisy += sum(validator.trial(trial_params(x, noise, key, i)).held for i in range(trials))
        finally:
            validator.close()
            simulator.close()
        entry[label] = {"facet": placement.facet, "thumb": placement.thumb, "grasps": len(lattice),
                        "held_nominal": int(nominal), "held_noisy": int(noisy), "noisy_trials": len(lattice) * trials,
                        "collided": int(collided), "seconds": time.perf_counter() - started}
        print(f"{name:7s} {label:18s} facet {placement.facet} thumb {placement.thumb}: held {nominal}/{len(lattice)} "
              f"nominal, {noisy}/{len(lattice) * trials} noisy ({collided} approach collisions)", flush=True)
    return entry


def main(argv=None) -> Dict[str, Any]:
    from ubotorch.experiments.validation.metric_check import OBJECTS
    from ubotorch.loop.records import write_atomically

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--objects", default=",".join(OBJECTS))  # the metric check's six
    parser.add_argument("--grid", type=int, default=3)
    parser.add_argument("--trials", type=int, default=4)
    parser.add_argument("--noise", type=float, default=0.03)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--out", default="out/placement_rule.json")
    args = parser.parse_args(argv)
    objects = [name for name in args.objects.split(",") if name]
    if args.grid < 1 or args.trials < 0 or not args.noise >= 0 or args.workers < 1:
        parser.error("--grid and --workers must be >= 1, --trials and --noise >= 0")
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        found = list(pool.map(sweep_object, objects, [args.grid] * len(objects), [args.trials] * len(objects),
                              [args.noise] * len(objects)))
    report = {"grid": args.grid, "trials": args.trials, "noise": args.noise, "objects": dict(zip(objects, found))}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    write_atomically(Path(args.out), json.dumps(report, indent=2) + "\n")
    return report


if __name__ == "__main__":
    main()

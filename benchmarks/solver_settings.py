"""What does a faster PyBullet lift-and-shake cost in agreement? Step size and solver iterations.

Usage: ``python benchmarks/solver_settings.py [--calibration results/lift_and_shake/calibration.json]
[--settings time_step=1/120 solver_iterations=35 ...] [--objects glass,mug,...] [--grasps N] [--workers 2]
[--out out/solver_settings.json]`` (the committed run: ``--out results/lift_and_shake/solver_settings.json``).

The grasps of the engine cross-check (``ubotorch validate calibrate``) are lifted and shaken again
in PyBullet, once with the default protocol (the baseline, measured in the same run) and once
per setting (``FIELD=VALUE[,FIELD=VALUE]`` overriding ``simulators.LiftAndShake``'s defaults;
a value may be a fraction such as ``1/120``). MuJoCo is not run again: its verdicts are the
calibration file's. Per setting and object class: the share of grasps whose held / dropped verdict
matches the default protocol's (and the calibration file's PyBullet verdicts: the
baseline must reproduce them) and MuJoCo's, Spearman's ρ of the slips against MuJoCo's, and CPU
seconds per trial with their ratio to the baseline's. Writes the JSON atomically.
"""

from __future__ import annotations

import argparse
import json
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Dict, List

import numpy as np

DEFAULT_SETTINGS = ("time_step=1/200", "time_step=1/160", "time_step=1/120", "solver_iterations=35", "rolling_friction=0",
                    "time_step=1/160,rolling_friction=0", "time_step=1/160,solver_iterations=60,rolling_friction=0")


def parse_setting(text: str) -> Dict[str, float]:
    """``"time_step=1/120,solver_iterations=50"`` -> ``{"time_step": 0.00833.., "solver_iterations": 50}``."""
    from simulators.dynamic.lift_and_shake import LiftAndShake, parse_override

    try:
        fields = dict(parse_override(item) for item in filter(None, text.split(",")))
        LiftAndShake(**fields)  # a bad value is refused here, before anything runs
    except ValueError as error:
        raise ValueError(f"--settings {error}") from None
    return fields


def resimulate(name: str, grasps: List[Dict[str, Any]], settings: List[str]) -> Dict[str, List[Dict[str, Any]]]:
    """``{setting: [{held, slip, seconds}, ...]}`` for the grasps of one object ("default" included)."""
    from simulators import PyBulletGraspSimulator
    from simulators.dynamic.lift_and_shake import LiftAndShake
    from simulators.dynamic.validator import DynamicGraspValidator

    simulator = PyBulletGraspSimulator(name)
    results = [simulator.grasp(np.array(g["params"])) for g in grasps]
    found: Dict[str, List[Dict[str, Any]]] = {}
    try:
        for label in ("default", *settings):
            validator = DynamicGraspValidator(simulator, LiftAndShake(**({} if label == "default" else
                                                                           parse_setting(label))))
            try:
                rows = []
                for result in results:
                    start = time.process_time()
                    outcome = validator.simulate(result)
                    rows.append({"held": bool(outcome.held), "slip": float(outcome.displacement),
                                 "seconds": time.process_time() - start})
            finally:
                validator.close()
            found[label] = rows
            print(f"{name:7s} {label:40s} held {sum(r['held'] for r in rows):3d}/{len(rows)} "
                  f"{np.mean([r['seconds'] for r in rows]):.3f} s/trial", flush=True)
    finally:
        simulator.close()
    return found


def summarize(grasps: List[Dict[str, Any]], rows: List[Dict[str, Any]], default: List[Dict[str, Any]]) -> Dict[str, Any]:
    """Agreement with the default protocol's and MuJoCo's verdicts, slips' ρ against MuJoCo's, seconds."""
    from scipy.stats import spearmanr

    held = np.array([r["held"] for r in rows])
    mujoco = np.array([g["mujoco"]["held"] for g in grasps])
    seconds, baseline = np.mean([r["seconds"] for r in rows]), np.mean([r["seconds"] for r in default])
    rho = spearmanr([r["slip"] for r in rows], [g["mujoco"]["displacement"] for g in grasps])[0]
    return {"grasps": len(rows), "held": int(held.sum()), "mujoco_held": int(mujoco.sum()),
            "agreement_default": float(np.mean(held == np.array([r["held"] for r in default]))),
            "agreement_committed": float(np.mean(held == np.array([g["pybullet"]["held"] for g in grasps]))),
            "agreement_mujoco": float(np.mean(held == mujoco)), "rank_correlation_mujoco": float(rho),
            "seconds_per_trial": float(seconds), "over_default": float(seconds / baseline)}


def main(argv=None) -> Dict[str, Any]:
    from ubotorch.experiments.validation.calibrate import CLASSES
    from ubotorch.loop.records import write_atomically

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--calibration", default="results/lift_and_shake/calibration.json")
    parser.add_argument("--settings", nargs="+", default=list(DEFAULT_SETTINGS))
    parser.add_argument("--objects", default="")
    parser.add_argument("--grasps", type=int, default=0, help="the first N grasps per object (0: all)")
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--out", default="out/solver_settings.json")
    args = parser.parse_args(argv)
    try:
        for setting in args.settings:
            parse_setting(setting)
        calibration = json.loads(Path(args.calibration).read_text())
    except (OSError, ValueError) as error:
        parser.error(str(error))
    if args.workers < 1 or args.grasps < 0:
        parser.error("--workers must be >= 1 and --grasps >= 0")
    objects = [o for o in args.objects.split(",") if o] or list(calibration["objects"])
    grasps = {o: [g for g in calibration["grasps"] if g["object"] == o][:args.grasps or None] for o in objects}
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        found = dict(zip(objects, pool.map(resimulate, objects, [grasps[o] for o in objects],
                                           [args.settings] * len(objects))))
    light = CLASSES["light"]
    classes = {"light": [o for o in objects if o in light], "heavy": [o for o in objects if o not in light]}
    classes["all"] = objects
    report = {"calibration": args.calibration, "engine": "pybullet", "grasps_per_object": {o: len(grasps[o]) for o in objects},
              "mujoco": "the calibration file's verdicts (not run again)", "settings": {}}
    for label in ("default", *args.settings):
        report["settings"][label] = {
            group: summarize([g for o in members for g in grasps[o]], [r for o in members for r in found[o][label]],
                             [r for o in members for r in found[o]["default"]])
            for group, members in classes.items() if members}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    write_atomically(Path(args.out), json.dumps(report, indent=2) + "\n")
    return report


if __name__ == "__main__":
    main()

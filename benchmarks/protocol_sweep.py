"""Does the held rate move the right way with the joint torque and the object's density?

Usage: ``python benchmarks/protocol_sweep.py [--trials 20] [--noise 0.03] [--workers 2]
[--out out/sweep.json]`` (the committed run: ``--out results/lift_and_shake/sweep.json``).

Two committed answers (UBO's final answer of run 0 on the glass of the grasp study and on the
bunny of the beyond study), each written as a main job's ``result.json`` and validated with
``ubotorch validate FOLDER --trials N --no-pictures --protocol FIELD=VALUE`` (the Python call
``validate_result``), one field at a time, the others at the protocol's defaults. Writes the
JSON atomically: per answer and field, the held trials, the Wilson interval, the noise-free
trial's verdict and slip, the trials' upper median slip (the 11th of 20) and mean static
quality.
"""

from __future__ import annotations

import argparse
import json
import statistics
import tempfile
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Dict, Tuple

#: (object, the study folder whose UBO run 0 gives the answer swept).
ANSWERS = (("glass", "results/grasp"), ("bunny", "results/grasp_beyond"))
#: The values swept, as typed on the command line (the JSON's keys).
SWEEPS = {"joint_torque": ("0.05", "0.2", "1.0"), "density": ("100", "850", "3000")}


def final_answer(folder: str, name: str) -> list:
    """The normalised final answer of UBO's run 0 on problem ``name`` of a study folder."""
    from ubotorch.experiments.framework.runs import finished_runs

    return list(finished_runs(folder, name)[name]["ubo"][0].done.x_best)


def sweep_answer(name: str, folder: str, trials: int, noise: float) -> Tuple[str, Dict[str, Any]]:
    """``(name, {x, source, field: {value: entry}})`` for one answer."""
    from simulators import LiftAndShake
    from ubotorch.experiments.validation.validate import validate_result

    x = final_answer(folder, name)
    entry: Dict[str, Any] = {"x": x, "source": f"{folder}/runs/{name}-ubo-000.jsonl (final answer of run 0)"}
    with tempfile.TemporaryDirectory() as folder:
        for field, values in SWEEPS.items():
            entry[field] = {}
            for value in values:
                out = Path(folder) / f"{field}-{value}"
                out.mkdir()
                result = {"job": {"object": name, "dims": 2, "metric": "simox", "input_noise": noise, "seed": 0},
                          "x_best": x, "object": name, "method": "ubo"}
                (out / "result.json").write_text(json.dumps(result))
                summary = validate_result(out / "result.json", trials, pictures=False,
                                          protocol=LiftAndShake(**{field: float(value)}))
                lines = [json.loads(line) for line in (out / "validation.jsonl").read_text().splitlines()]
                slips = [line["displacement"] for line in lines if line.get("type") == "trial"]
                entry[field][value] = {
                    "held": summary["held"], "trials": summary["trials"], "success_rate": summary["success_rate"],
                    "ci95": summary["ci95"], "mass_kg": summary["mass_kg"], "nominal_held": summary["nominal"]["held"],
                    "nominal_slip_m": summary["nominal"]["displacement"], "slip_median_m": float(statistics.median_high(slips)),
                    "static_quality_mean": summary["static_quality_mean"], "seconds": summary["seconds"]}
                print(f"{name:6s} {field} = {value}: held {summary['held']}/{summary['trials']}", flush=True)
    return name, entry


def main(argv=None) -> Dict[str, Any]:
    from ubotorch.loop.records import write_atomically

    parser = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    parser.add_argument("--trials", type=int, default=20)
    parser.add_argument("--noise", type=float, default=0.03)
    parser.add_argument("--workers", type=int, default=1)
    parser.add_argument("--out", default="out/sweep.json")
    args = parser.parse_args(argv)
    if args.trials < 1 or not args.noise >= 0 or args.workers < 1:
        parser.error("--trials and --workers must be >= 1, --noise >= 0")
    for name, folder in ANSWERS:
        if not list(Path(folder, "runs").glob(f"{name}-ubo-000.jsonl*")):
            parser.error(f"missing {folder}/runs/{name}-ubo-000.jsonl (run from the repository root)")
    with ProcessPoolExecutor(max_workers=args.workers) as pool:
        found = dict(pool.map(sweep_answer, *zip(*ANSWERS), [args.trials] * len(ANSWERS), [args.noise] * len(ANSWERS)))
    defaults = ", ".join(f"{field} {values[1]}" for field, values in SWEEPS.items())
    report = {"trials": args.trials, "noise": args.noise, "engine": "pybullet",
              "how": "each answer written as a result.json {job: {object, dims: 2, metric: simox, input_noise: "
                     f"{args.noise:g}, seed: 0}}, x_best, object, method: ubo}}, then: ubotorch validate FOLDER --trials "
                     f"{args.trials} --no-pictures --protocol FIELD=VALUE (the other fields at their defaults: {defaults})",
              "answers": {name: found[name] for name, _ in ANSWERS}}
    Path(args.out).parent.mkdir(parents=True, exist_ok=True)
    write_atomically(Path(args.out), json.dumps(report, indent=1) + "\n")
    return report


if __name__ == "__main__":
    main()

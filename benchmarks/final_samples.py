"""The grasp table's last iteration with the paper's 20 noisy grasps instead of our 100.

Usage: ``python benchmarks/final_samples.py [DIR] [TARGET]`` (defaults ``results/grasp``, read only,
and ``out/final_samples.json``; the committed one is ``results/ablations/final_samples.json``). For every
finished run it re-measures the final answer with the per-iteration protocol (20 samples, the
perturbations the runner uses at every iteration before the last) and prints, per object and method, the mean
over runs of the mean / worst / std from 20 samples next to the committed ones from 100. The
minimum of 100 draws is lower than the minimum of 20, so only the 20-sample worst case compares
with the paper's. Writes ``TARGET``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np
import torch

from simulators import GraspObjective
from ubotorch.evaluation import FailureTolerant, robustness
from ubotorch.experiments.studies.protocols import GRASP
from ubotorch.experiments.framework.runs import FIGURES, finished_runs
from ubotorch.loop.seeding import derive_seed


def main(out_dir: str = "results/grasp", target: str = "out/final_samples.json") -> dict:
    report = {}
    for name, methods in finished_runs(out_dir).items():
        quality = FailureTolerant(GraspObjective(name, dims=2), GRASP[name].loop["on_failure"])
        report[name] = {}
        for method, runs in sorted(methods.items()):
            rows = {20: [], 100: []}
            for run, finished in sorted(runs.items()):
                spec = finished.spec
                seed = derive_seed(spec.get("seed_problem") or spec["problem"], run, spec["base_seed"], "robustness",
                                   "every")
                x = torch.tensor(finished.done.x_best, dtype=torch.float64)
                rows[20].append(robustness(quality, x, spec["input_noise_std"], num_samples=20, seed=seed,
                                           boundary="reset"))
                rows[100].append(finished.done.final)
            report[name][method] = {f"{f}_{n}": float(np.mean([r[f] for r in rows[n]])) for n in (20, 100)
                                    for f in FIGURES}
            report[name][method]["runs"] = len(runs)
            entry = report[name][method]
            print(f"{name:7s} {method:4s} " + "  ".join(f"{f} {entry[f + '_20']:.3f} (20) {entry[f + '_100']:.3f} (100)"
                                                        for f in FIGURES), flush=True)
    Path(target).parent.mkdir(parents=True, exist_ok=True)
    Path(target).write_text(json.dumps(report, indent=2) + "\n")
    return report


if __name__ == "__main__":
    main(*(sys.argv[1:2] or ["results/grasp"]), *sys.argv[2:3])

"""How close each method's final grasp comes to the robust optimum of the grasp landscape.

Usage: ``python benchmarks/grasp_robust_optimum.py [DIR] [resolution]`` (defaults:
``results/grasp``, 40). For every object of a finished ``ubotorch reproduce grasp`` folder it
evaluates the true quality on a ``resolution x resolution`` grid of the default facet, its exact
expectation under the protocol's input noise (``expected_under_noise``: no Monte Carlo), and
prints, per method, the mean over runs of the final answer's measured robustness mean next to the
grid's best expected quality (the robust optimum), with the number of answers within 0.05 of it.
Writes ``DIR/robust_optimum.json``.
"""

from __future__ import annotations

import json
import sys
from pathlib import Path

import numpy as np

from simulators import GraspObjective
from ubotorch.experiments.grasp_job import ZeroOnFailure, expected_under_noise
from ubotorch.experiments.runner import read_jsonl


def main(out_dir: str = "results/grasp", resolution: int = 40) -> dict:
    out_dir = Path(out_dir)
    grid = (np.arange(resolution) + 0.5) / resolution
    report = {}
    for name in json.loads((out_dir / "experiment.json").read_text())["problems"]:
        answers, input_noise_std = {}, None
        for method in ("bo", "ubo"):
            for path in sorted((out_dir / "runs").glob(f"{name}-{method}-[0-9][0-9][0-9].jsonl")):
                records = read_jsonl(path)
                done = [r for r in records if r["type"] == "done"]
                if done:
                    input_noise_std = records[0]["spec"]["input_noise_std"]
                    answers.setdefault(method, []).append((done[-1]["x_best"], done[-1]["final"]["mean"]))
        if not answers:
            print(f"{name:8s} no finished runs", flush=True)
            continue
        quality = ZeroOnFailure(GraspObjective(name, dims=2))
        values = np.array([[quality(np.array([dx, dy])) for dx in grid] for dy in grid])
        expected = expected_under_noise(values, input_noise_std)
        row, column = np.unravel_index(expected.argmax(), expected.shape)
        optimum = [float(grid[column]), float(grid[row])]
        entry = {"robust_optimum": optimum, "robust_optimum_expected": float(expected.max()),
                 "max_quality": float(values.max()), "resolution": resolution}
        for method, pairs in answers.items():
            near = sum(float(np.hypot(x[0] - optimum[0], x[1] - optimum[1])) < 0.05 for x, _ in pairs)
            entry[method] = {"runs": len(pairs), "final_mean": float(np.mean([m for _, m in pairs])),
                             "within_0.05": int(near)}
        report[name] = entry
        methods = "  ".join(f"{m.upper()} {e['final_mean']:.3f} ({e['within_0.05']}/{e['runs']} near)"
                            for m, e in ((m, entry[m]) for m in ("bo", "ubo") if m in entry))
        print(f"{name:8s} robust optimum {entry['robust_optimum_expected']:.3f} at "
              f"({optimum[0]:.2f}, {optimum[1]:.2f})  {methods}", flush=True)
    (out_dir / "robust_optimum.json").write_text(json.dumps(report, indent=2))
    return report


if __name__ == "__main__":
    main(*(sys.argv[1:2] or ["results/grasp"]), *(int(a) for a in sys.argv[2:3]))

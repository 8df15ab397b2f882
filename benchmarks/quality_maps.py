"""The grasp landscapes of ``results/quality_maps/``: quality over each object's default facet.

Usage: ``python benchmarks/quality_maps.py [OUT] [resolution]`` (defaults: ``out/quality_maps``,
25; pass ``results/quality_maps`` to replace the committed maps). For every built-in object it evaluates the landscape of the placement ``GraspObjective``
uses by default (``ubotorch.experiments.job.landscape``), writes ``OUT/<object>.png`` and prints and
writes ``OUT/stats.json``: min, max, mean, the fraction of grasps with quality > 0, and the
seconds the ``resolution**2`` grasps took.
"""

from __future__ import annotations

import json
import sys
import time
from pathlib import Path

from simulators import GraspObjective, save_quality_map_png
from simulators.objects.catalog import OBJECT_NAMES
from ubotorch.experiments.job.landscape import grasp_landscape
from ubotorch.experiments.studies.protocols import GRASP


def main(out_dir: str = "out/quality_maps", resolution: int = 25) -> dict:
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    stats = {}
    for name in OBJECT_NAMES:
        objective = GraspObjective(name, dims=2)
        start = time.perf_counter()
        values = grasp_landscape(objective, resolution, GRASP[name].loop["input_noise_std"]).values
        simulator = objective.simulator
        save_quality_map_png(values, out_dir / f"{name}.png",
                             title=f"{simulator.object_name}, facet {simulator.facet}, thumb {simulator.thumb}")
        stats[name] = {"facet": simulator.facet, "min": float(values.min()), "max": float(values.max()),
                       "mean": float(values.mean()), "fraction_positive": float((values > 0).mean()),
                       f"seconds_{resolution ** 2}_grasps": round(time.perf_counter() - start, 1)}
        print(name, json.dumps(stats[name]), flush=True)
    (out_dir / "stats.json").write_text(json.dumps(stats, indent=2))
    return stats


if __name__ == "__main__":
    main(*(sys.argv[1:2] or ["out/quality_maps"]), *(int(a) for a in sys.argv[2:3]))

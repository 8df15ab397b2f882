"""Re-score the committed robust study's answers under another boundary model, exactly, where the
method's proposals do not depend on the boundary rule (plain BO: EI and the best observation).

    PYTHONPATH=. python benchmarks/rescore_extend.py --runs results/robust/runs \
        --out results/robust_extend/bo_rescored.json

For each run file ``<problem>-<method>-<run>.jsonl`` of the methods given, the final answer
(``x_best`` of its done record) is scored by the exact robust regret J* - J(x) under ``--boundary``
(``ubotorch.experiments.studies.robust``, against ``boundary_optima.BOUNDARY_OPTIMA``) next to the
committed regret under reset. A plain BO run of the "extend" suite makes the same proposals as the
committed one (the same seeds), so its regret there is this re-score.
"""
from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

import torch

from ubotorch.experiments.studies import robust
from ubotorch.loop.records import JsonLines, write_atomically


def rescore(runs_dir: Path, methods, boundary: str) -> dict:
    table = {}
    for name, (cls, _, std) in robust.FUNCTIONS.items():
        function = cls()
        expected = robust.exact_expectation(function, std, boundary)
        optimum = robust.robust_optimum(name, boundary)[1]
        bounds = torch.as_tensor(cls.bounds, dtype=torch.float64)
        for method in methods:
            rows = []
            # Plain or compacted (``<run>.jsonl.xz``, ``ubotorch reproduce compress``): JsonLines reads either.
            paths = sorted({Path(str(p).removesuffix(".xz"))
                            for p in runs_dir.glob(f"{name}-{method}-[0-9][0-9][0-9].jsonl*")})
            for path in paths:
                records = [r for r in JsonLines(path).read_raw() if isinstance(r, dict)]
                done = [r for r in records if r.get("type") == "done"]
                last = [r for r in records if r.get("type") == "robustness"]
                if not done or not last:
                    continue  # an unfinished run
                x = torch.tensor(done[-1]["x_best"], dtype=torch.float64)
                u = ((x - bounds[0]) / (bounds[1] - bounds[0])).unsqueeze(0)
                rows.append({"run": path.stem, "regret": optimum - float(expected(u)[0]),
                             "regret_reset": last[-1].get("regret")})
            if rows:
                table.setdefault(name, {})[method] = {
                    "runs": len(rows), "median_regret": statistics.median(r["regret"] for r in rows),
                    "median_regret_reset": statistics.median(r["regret_reset"] for r in rows), "per_run": rows}
    return table


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, default=Path("results/robust/runs"))
    parser.add_argument("--out", required=True)
    parser.add_argument("--methods", nargs="+", default=["bo-map", "bo-mcmc"])
    parser.add_argument("--boundary", default="extend", choices=["extend", "clip"])
    args = parser.parse_args()
    data = {"boundary": args.boundary, "source": str(args.runs), "problems": rescore(args.runs, args.methods, args.boundary)}
    write_atomically(args.out, json.dumps(data, indent=1))
    for name, methods in data["problems"].items():
        for method, row in methods.items():
            print(f"{name:10s} {method:8s} runs {row['runs']:3d}  median regret extend {row['median_regret']:.4g}"
                  f"  reset {row['median_regret_reset']:.4g}")


if __name__ == "__main__":
    main()

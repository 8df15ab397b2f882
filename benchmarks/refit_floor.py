"""What the lengthscale floor changes in an answer: refit a finished run's last model with and
without ``lengthscale_floor="noise"`` on the same data, and score both answers exactly.

    PYTHONPATH=. python benchmarks/refit_floor.py --out results/robust_extend/refit_floor.json

For every finished run of the extend study's UBO arms without the floor (``--methods``) on the
problems given, the run is resumed from its loop log (the model as the run left it), then its
GP is refitted by MAP (``fit_map``, seed 0) once as it was and once with every lengthscale held
at or above the input noise's std. Each model's answer (the arm's own rule: the observed point
with the best unscented outcome, or the continuous argmax) is scored by the exact regret
J* - J(answer) under extend; the best observation's regret is written beside them. The data
are the run's, so this separates the fit from the sampling: what the floor does to the answer
on data it did not choose.
"""
from __future__ import annotations

import argparse
import json
import statistics
from pathlib import Path

import torch

from ubotorch.experiments.studies import robust
from ubotorch.loop.bayesian_optimizer import BayesianOptimizer
from ubotorch.loop.records import JsonLines, write_atomically
from ubotorch.models import fit_map


def _answer_regret(optimizer: BayesianOptimizer, expected, optimum: float) -> float:
    # The answer of the model just fitted: a new fit count invalidates the cached continuous answer.
    optimizer._outcomes = None
    optimizer._fits += 1
    return optimum - float(expected(optimizer._incumbent_unit().unsqueeze(0))[0])


def _finished(log: Path) -> bool:
    run = JsonLines(str(log).replace(".loop.jsonl", ".jsonl"))
    return run.existing_path().exists() and any(isinstance(r, dict) and r.get("type") == "done"
                                                  for r in run.read_raw())


def refit_run(log: Path, name: str) -> dict:
    """One run: lengthscales and answer regrets as run, refitted, and refitted with the floor."""
    cls, _, std = robust.FUNCTIONS[name]
    expected = robust.exact_expectation(cls(), std, "extend")
    optimum = robust.robust_optimum(name, "extend")[1]
    optimizer = BayesianOptimizer.resume(log)
    X, Y = torch.stack(optimizer._X), torch.tensor(optimizer._Y, dtype=torch.float64)
    row = {"run": log.name.replace(".loop.jsonl", "").replace(".xz", ""),
           "best_observation_regret": optimum - float(expected(X[Y.argmax()].unsqueeze(0))[0]),
           "lengthscales_as_run": optimizer.model.kernel.lengthscale[0].tolist(),
           "regret_as_run": _answer_regret(optimizer, expected, optimum)}
    for key, floor in (("refit", None), ("floor", [float(std)] * optimizer.dim)):
        optimizer.model.lengthscale_floor = None if floor is None else tuple(floor)
        fit_map(optimizer.model, seed=0)
        row[f"lengthscales_{key}"] = optimizer.model.kernel.lengthscale[0].tolist()
        row[f"regret_{key}"] = _answer_regret(optimizer, expected, optimum)
    return row


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--runs", type=Path, default=Path("results/robust_extend/runs"))
    parser.add_argument("--out", required=True)
    parser.add_argument("--problems", nargs="+", default=["peak4", "hartmann6"])
    parser.add_argument("--methods", nargs="+", default=["ubo-auto-map", "ubo-auto-cont-map", "ubo-auto-cont-ds-map"])
    args = parser.parse_args()
    table = {}
    for name in args.problems:
        for method in args.methods:
            logs = sorted({p.with_suffix("") if p.suffix == ".xz" else p
                           for p in args.runs.glob(f"{name}~extend-{method}-[0-9][0-9][0-9].loop.jsonl*")})
            rows = [refit_run(log, name) for log in logs if _finished(log)]
            if rows:
                table.setdefault(name, {})[method] = {
                    "runs": len(rows), "input_noise_std": robust.FUNCTIONS[name][2],
                    **{f"median_regret_{k}": statistics.median(r[f"regret_{k}"] for r in rows)
                       for k in ("as_run", "refit", "floor")},
                    "per_run": rows}
                print(name, method, {k: round(v, 4) for k, v in table[name][method].items() if k.startswith("median")},
                      flush=True)
    write_atomically(args.out, json.dumps({"source": str(args.runs), "problems": table}, indent=1))


if __name__ == "__main__":
    main()

"""Pilot of the robust study under the "extend" boundary model: plain BO, UBO with its answer among
the observed points (``incumbent="unscented"``, the library's rule) and UBO with the continuous
answer (with either lengthscale prior), all without the lengthscale floor, on a few seeds of the
d >= 4 problems, with the study's budgets unless ``--iters`` says otherwise.

    PYTHONPATH=. python benchmarks/boundary_pilot.py --out results/robust_extend/pilot.json \
        --problems peak4 hartmann6 --seeds 0 1 2 3 4 5 6 7

The answer pilot asks why the library's default (``LoopConfig()``, MAP here) trails plain BO at
d >= 4: the same default with the answer's integral taken on 256 QMC points
(``incumbent_rule="qmc-256"``), that plus UEI's improvement measured from the best unscented
outcome (``best_f="unscented"``), and UBO's answer on the points plain EI asks for:

    PYTHONPATH=. python benchmarks/boundary_pilot.py --out results/robust_extend/answer_pilot.json \
        --problems peak4 hartmann6 --seeds 0 1 2 3 4 5 6 7 8 9 --workers 2 \
        --methods bo ubo-default ubo-accurate-answer ubo-robust-best-f ubo-ei-samples

Each run is scored at every iteration by the exact robust regret J* - J(answer) under "extend"
(``ubotorch.experiments.studies.robust``: closed form, against ``boundary_optima.BOUNDARY_OPTIMA``). The
methods share each seed's initial design (paired). MAP hyperparameters throughout (cost).
The output is rewritten atomically after every run, so a killed pilot keeps its finished runs.
"""
from __future__ import annotations

import argparse
import json
import statistics
import time
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path

import torch

from ubotorch import BayesianOptimizer
from ubotorch.loop.config import PRESETS, LoopConfig
from ubotorch.experiments.studies import robust
from ubotorch.experiments.studies.protocols import ROBUST
from ubotorch.loop.records import write_atomically

#: The first pilot's arms (the default of ``--methods``); the answer pilot's are the others.
FIRST_PILOT = ("bo", "ubo-unscented", "ubo-continuous", "ubo-continuous-dimscaled")
METHODS = {
    "bo": PRESETS["bo"].replace(boundary="extend", sigma_point_boundary=None, hyperparameters="map"),
    "ubo-unscented": LoopConfig(hyperparameters="map", incumbent="unscented", lengthscale_floor="none"),
    "ubo-continuous": LoopConfig(hyperparameters="map", incumbent="continuous", lengthscale_floor="none"),
    "ubo-continuous-dimscaled": LoopConfig(hyperparameters="map", incumbent="continuous", lengthscale_floor="none",
                                           lengthscale_prior="dim-scaled"),
    "ubo-default": LoopConfig(hyperparameters="map"),
    "ubo-accurate-answer": LoopConfig(hyperparameters="map", incumbent_rule="qmc-256"),
    "ubo-robust-best-f": LoopConfig(hyperparameters="map", incumbent_rule="qmc-256", best_f="unscented"),
    "ubo-ei-samples": LoopConfig(hyperparameters="map", incumbent_rule="qmc-256", acquisition="ei"),
}


def run_one(name: str, method: str, seed: int, n_iter: int) -> dict:
    cls, _, std = robust.FUNCTIONS[name]
    function = cls()
    expected = robust.exact_expectation(function, std, "extend")
    optimum = robust.robust_optimum(name, "extend")[1]
    bounds = torch.as_tensor(cls.bounds, dtype=torch.float64)
    loop = {k: v for k, v in ROBUST[name].loop.items() if v is not None}
    config = METHODS[method].replace(seed=seed, **loop)
    regrets, start = [], time.perf_counter()

    def score(optimizer, record):
        if record.index + 1 >= config.n_init and record.incumbent is not None:
            u = (torch.tensor(record.incumbent, dtype=torch.float64) - bounds[0]) / (bounds[1] - bounds[0])
            regrets.append(optimum - float(expected(u.unsqueeze(0))[0]))

    optimizer = BayesianOptimizer(bounds, config)
    optimizer.run(lambda x: float(function.evaluate_true(x)), n_iter, progress=False, callback=score)
    seconds = time.perf_counter() - start
    return {"problem": name, "method": method, "seed": seed, "n_init": config.n_init, "n_iter": n_iter,
            "final_regret": regrets[-1], "regret": regrets, "seconds": seconds,
            "answer": optimizer.incumbent().tolist()}


def summary(runs: list) -> dict:
    table = {}
    for run in runs:
        table.setdefault(run["problem"], {}).setdefault(run["method"], []).append(run)
    return {problem: {method: {"runs": len(rs), "median_final_regret": statistics.median(r["final_regret"] for r in rs),
                               "final_regrets": [r["final_regret"] for r in rs],
                               "seconds_per_iteration": sum(r["seconds"] for r in rs) / sum(r["n_iter"] for r in rs)}
                      for method, rs in methods.items()} for problem, methods in table.items()}


def _run_task(task: tuple) -> dict:
    torch.set_num_threads(1)  # one thread per worker, as the study's runs
    return run_one(*task)


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", required=True)
    parser.add_argument("--problems", nargs="+", default=["peak4", "hartmann6"], choices=sorted(robust.FUNCTIONS))
    parser.add_argument("--seeds", nargs="+", type=int, default=[0, 1, 2])
    parser.add_argument("--iters", type=int, default=0, help="BO iterations (0: the robust study's budget)")
    parser.add_argument("--methods", nargs="+", default=list(FIRST_PILOT), choices=list(METHODS))
    parser.add_argument("--workers", type=int, default=1, help="runs at once (processes)")
    args = parser.parse_args()
    out = Path(args.out)
    runs = json.loads(out.read_text())["runs"] if out.exists() else []  # a stopped pilot resumes
    done = {(r["problem"], r["method"], r["seed"]) for r in runs}
    # seeds outermost: a pilot stopped early keeps whole pairs
    tasks = [(name, method, seed, args.iters or ROBUST[name].n_iter) for seed in args.seeds
             for name in args.problems for method in args.methods if (name, method, seed) not in done]

    def record(run: dict) -> None:
        runs.append(run)
        print(json.dumps({k: v for k, v in run.items() if k != "regret"}), flush=True)
        data = {"boundary": "extend", "hyperparameters": "map", "command": vars(args),
                "summary": summary(runs), "runs": runs}
        write_atomically(args.out, json.dumps(data, indent=1))

    if args.workers <= 1:
        for task in tasks:
            record(run_one(*task))
        return
    with ProcessPoolExecutor(args.workers) as pool:
        for run in pool.map(_run_task, tasks):
            record(run)


if __name__ == "__main__":
    main()

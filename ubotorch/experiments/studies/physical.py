"""Grasps under the robot's physical pose noise: the robustness summary and the study's problems.

``ubotorch reproduce physical`` (``protocols.PHYSICAL``) runs, per object, on the same seeds:
BO and UBO with the paper's isotropic sigma_x (problem ``<object>~isotropic``) and UBO whose
unscented transform uses the covariance of the arm's encoder noise mapped into the grasp
parameters (``<object>~physical``, ``kinematics.noise``). Every incumbent is measured the same way
for all three: re-simulated under the physical noise in all six degrees of freedom
(``simulators.grasp.physical``), the pose errors shared by the runs of one index.
"""
from __future__ import annotations

import argparse
import json
import math
from pathlib import Path
from typing import Any, Dict, List, Union

import numpy as np
import torch

from ubotorch.evaluation import FailureTolerant
from ubotorch.robustness_summary import summarize_robustness

from .protocols import GRASP_OBJECTS, PHYSICAL
from ubotorch.experiments.reporting.report import paired_tests
from ubotorch.experiments.reporting.report_files import write_json, write_text
from ubotorch.experiments.framework.runs import FIGURES, finished_runs
from ubotorch.experiments.framework.spec import Problem

__all__ = ["compare_arms", "figures", "make_problem", "physical_robustness"]

#: The study's arms: (problem variant, method), the reference last.
ARMS = (("physical", "ubo"), ("physical-pp", "ubo"), ("isotropic", "bo"), ("isotropic", "ubo"))
_REFERENCE = ("isotropic", "ubo")
_BO = ("isotropic", "bo")


def physical_robustness(objective: Any, x, model, num_samples: int = 100, seed: int = 0, on_failure: float = 0.0,
                        tick=None) -> Dict[str, Any]:
    """Mean / worst / std (and q10, cvar10) of grasp ``x`` under the physical 6-DoF pose noise.

    Args:
        objective: a ``GraspObjective`` (or its simulator).
        x: grasp parameters (d,) in [0, 1]^d.
        model: ``simulators.grasp.physical.physical_noise`` of the objective's simulator.
        num_samples: noisy grasps N.
        seed: seed of the pose errors.
        on_failure: the quality a failed simulation scores.
        tick: called after each grasp.

    Returns:
        ``ubotorch.robustness_summary.summarize_robustness`` of the N qualities: the profile,
        ``force_closure`` (share of the N grasps in force closure), ``samples`` and ``failed``.
    """
    from simulators.grasp.physical import physical_grasps

    grasps = physical_grasps(objective, x, model, num_samples, seed, on_failure, tick)
    return summarize_robustness(grasps["values"], grasps["force_closure"], grasps["failed"])


def make_problem(name: str) -> Problem:
    """The problem ``<object>~isotropic|physical|physical-pp`` of ``protocols.PHYSICAL``."""
    from simulators import GraspObjective
    from simulators.grasp.physical import physical_noise

    if name not in PHYSICAL:
        raise ValueError(f"problem must be one of {sorted(PHYSICAL)}, got {name!r}")
    protocol = PHYSICAL[name]
    base, options = name.split("~")[0], protocol.simulator
    dims = int(options.get("dims", 2))  # a variant may search (dx, dy, dz, ...) too, or stand off farther
    objective = GraspObjective(base, dims=dims, **({"standoff": options["standoff"]} if "standoff" in options else {}))
    covariance = options["covariance"]
    model = physical_noise(objective.simulator, options["noise"], per_point=covariance == "per-point")
    on_failure = float(protocol.loop["on_failure"])
    loop_covariance = {None: None, "centre": model.centre_covariance, "per-point": model}[covariance]

    def measure(u, num_samples: int, seed: int) -> Dict[str, Any]:
        return physical_robustness(objective, u, model, num_samples, seed, on_failure)

    bounds = torch.stack([torch.zeros(dims), torch.ones(dims)]).double()
    return Problem(name=name, bounds=bounds, objective=objective, label=protocol.label,
                   true_objective=FailureTolerant(objective, on_failure), input_covariance=loop_covariance,
                   robustness=measure)


#: Cache of the final answers' force-closure shares (``final_force_closure``).
FORCE_CLOSURE_FILE = "force_closure.json"


def final_force_closure(out_dir: Union[str, Path], runs) -> Dict[str, float]:
    """Share of the final answer's noisy grasps in force closure, per run (``problem/method/run``).

    A run file's done record holds it (the problem's ``metrics``); one written before records
    carried metrics keeps mean / worst / std only, so its final measure is re-simulated: the same
    answer, the same seed and samples as the runner's last iteration
    (``ubotorch.loop.seeding.robustness_seed``), hence the same grasps; the recomputed mean must
    equal the recorded one (checked, 1e-9). Cached in ``force_closure.json`` by answer.

    Raises:
        RuntimeError: a recomputed mean differs from the run file's (the grasps would not be the same).
    """
    from ubotorch.loop.seeding import robustness_seed

    path = Path(out_dir) / FORCE_CLOSURE_FILE
    cache = json.loads(path.read_text()) if path.exists() else {}
    problems: Dict[str, Problem] = {}
    shares: Dict[str, float] = {}
    for name, methods in runs.items():
        for method, found in methods.items():
            for index, run in found.items():
                key = f"{name}/{method}/{index}"
                answer = [float(v) for v in run.done.x_best]
                if (run.done.final or {}).get("force_closure") is not None:
                    shares[key] = float(run.done.final["force_closure"])
                    continue
                if key in cache and cache[key]["x"] == answer:
                    shares[key] = cache[key]["force_closure"]
                    continue
                spec = run.spec
                seed = robustness_seed(spec.get("seed_problem") or name, index, spec.get("base_seed", 0), final=True)
                if name not in problems:
                    problems[name] = make_problem(name)
                figures = problems[name].robustness(torch.tensor(answer, dtype=torch.float64),
                                             int(spec["final_robustness_samples"]), seed)
                if abs(figures["mean"] - run.done.final["mean"]) > 1e-9:
                    raise RuntimeError(f"{key}: the re-simulated final mean {figures['mean']} is not the run's "
                                       f"{run.done.final['mean']}")
                cache[key] = {"x": answer, "force_closure": figures["force_closure"]}
                shares[key] = figures["force_closure"]
                path.write_text(json.dumps(cache, indent=1) + "\n")
    return shares


def compare_arms(out_dir: Union[str, Path]) -> Dict[str, Any]:
    """Per object and arm: the last iteration's figures (under the physical noise) and the final
    answer's force-closure share, mean over the runs every arm finished, and the Wilcoxon p of each
    arm against UBO with the isotropic sigma (``p_vs_isotropic_ubo``) and against BO (``p_vs_bo``)."""
    runs = finished_runs(out_dir)
    closure = final_force_closure(out_dir, runs)
    report: Dict[str, Any] = {}
    for name in GRASP_OBJECTS:
        arms = {(variant, method): runs.get(f"{name}~{variant}", {}).get(method, {}) for variant, method in ARMS}
        arms = {arm: found for arm, found in arms.items() if found}
        if _REFERENCE not in arms:
            continue
        common = sorted(set.intersection(*(set(found) for found in arms.values())))
        last = {arm: {i: int(found[i].iterations[-1]) for i in common} for arm, found in arms.items()}
        common = [i for i in common if len({last[arm][i] for arm in arms}) == 1]
        if not common:
            continue
        entry: Dict[str, Any] = {"pairs": len(common)}

        def figures_of(arm):
            found, problem = arms[arm], f"{name}~{arm[0]}"
            values = {f: [found[i].at(f, last[arm][i]) for i in common] for f in FIGURES}
            values["force_closure"] = [closure[f"{problem}/{arm[1]}/{i}"] for i in common]
            return values

        values = {arm: figures_of(arm) for arm in arms}

        def p_value(arm, against, figure):
            if against not in arms or arm == against:
                return None
            return _finite(paired_tests(values[against][figure], values[arm][figure])["wilcoxon"])

        for arm in arms:
            entry["~".join(arm)] = {f: {"mean": float(np.mean(values[arm][f])),
                                        "p_vs_isotropic_ubo": p_value(arm, _REFERENCE, f),
                                        "p_vs_bo": p_value(arm, _BO, f)}
                                    for f in (*FIGURES, "force_closure")}
        report[name] = entry
    return report


def _finite(value: float):
    return value if math.isfinite(value) else None


def figures(out_dir: Union[str, Path], args: argparse.Namespace) -> List[Path]:
    """Write ``physical.md`` and ``physical.json`` (every arm against UBO with sigma_x and against BO) into ``out_dir``."""
    out_dir = Path(out_dir)
    report = compare_arms(out_dir)
    write_json(out_dir / "physical.json", report)
    lines = ["| object | arm | runs | mean (p, p BO) | worst (p, p BO) | std (p, p BO) | force closure (p, p BO) |",
             "|---|---|---|---|---|---|---|"]

    def cell(v: Dict[str, Any]) -> str:
        tests = [f"{v[key]:.2g}" if v[key] is not None else "-" for key in ("p_vs_isotropic_ubo", "p_vs_bo")]
        return f"{v['mean']:.4g}" + ("" if tests == ["-", "-"] else f" ({', '.join(tests)})")

    for name, entry in report.items():
        for arm, figures_ in entry.items():
            if arm == "pairs":
                continue
            cells = [cell(figures_[f]) for f in (*FIGURES, "force_closure")]
            lines.append(f"| {name} | {arm} | {entry['pairs']} | " + " | ".join(cells) + " |")
    lines += ["", "Last iteration's robustness of the final answer under the physical 6-DoF pose noise "
              f"({PHYSICAL[GRASP_OBJECTS[0] + '~physical'].simulator['noise']}), mean over the runs every arm "
              "finished (paired by run index: same initial design, same pose errors); force closure: the share of "
              "the final answer's noisy grasps in force closure; p: two-sided Wilcoxon signed-rank test against "
              "isotropic~ubo (UBO with the paper's sigma_x = 0.03), p BO: against isotropic~bo (plain BO)."]
    write_text(out_dir / "physical.md", "\n".join(lines) + "\n")
    return [out_dir / "physical.md"]

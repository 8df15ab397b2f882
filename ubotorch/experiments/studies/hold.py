"""Grasps that hold: BO against UBO on the hold margin, judged by the robot's own pose noise.

``ubotorch reproduce hold`` (``protocols.HOLD``) runs, per object, BO and UBO on the hold margin
(``simulators.quality.hold_margin``: the largest multiple of the lift-and-shake's disturbances the
closed hand resists within friction and joint torques) with the paper's grasp protocol. Each
incumbent's robustness is measured under the physical 6-DoF palm errors of the arm's encoder noise
(as in ``studies.physical``), and ``ubotorch validate`` of the folder lifts and shakes every final
answer under the same noise. The report's ``summary.json`` adds, per object, the metric check of
``ubotorch validate metrics`` in the same folder (Spearman's ρ and AUROC of each static metric)
and the held rates of the answers (``"objects"``). ``ubotorch reproduce hold-rule``
(``protocols.HOLD_RULE``) runs the same on the side-wrap placement rule with the guarded approach.
"""
from __future__ import annotations

import json
from pathlib import Path
from typing import Any, Dict, Union

import torch

from ubotorch.evaluation import FailureTolerant

from .physical import physical_robustness
from .protocols import GRASP_LOOP, HOLD, HOLD_RULE
from ubotorch.experiments.framework.spec import Problem

__all__ = ["hold_objects", "make_problem", "make_report"]

#: Every problem of the two hold studies (the object's own placement and the rule's).
_PROTOCOLS = {**HOLD, **HOLD_RULE}


def make_problem(name: str) -> Problem:
    """The problem ``<object>~hold`` of ``protocols.HOLD`` or ``<object>~hold~side-wrap`` of ``protocols.HOLD_RULE``."""
    from simulators import GraspObjective
    from simulators.grasp.physical import physical_noise

    if name not in _PROTOCOLS:
        raise ValueError(f"problem must be one of {sorted(_PROTOCOLS)}, got {name!r}")
    protocol = _PROTOCOLS[name]
    options = dict(protocol.simulator)
    noise, dims = options.pop("noise"), int(options.pop("dims"))
    obj = name.split("~")[0]
    if options.pop("placement", None) == "side-wrap":
        from simulators.objects.placement_rules import side_wrap_for

        options["placement"] = side_wrap_for(obj)
    objective = GraspObjective(obj, dims=dims, **options)
    model = physical_noise(objective.simulator, noise)
    on_failure = float(GRASP_LOOP["on_failure"])

    def measure(u, num_samples: int, seed: int) -> Dict[str, Any]:
        return physical_robustness(objective, u, model, num_samples, seed, on_failure)

    bounds = torch.stack([torch.zeros(dims), torch.ones(dims)]).double()
    return Problem(name=name, bounds=bounds, objective=objective, label=protocol.label,
                   true_objective=FailureTolerant(objective, on_failure), robustness=measure, pose_noise=noise)


def _read(folder: Path, name: str) -> Dict[str, Any]:
    path = folder / name
    return json.loads(path.read_text()) if path.exists() else {}


def hold_objects(out_dir: Union[str, Path], summary: Dict[str, Any]) -> Dict[str, Any]:
    """``{"objects": {object: {"spearman", "auroc", "held_bo", "held_ubo", "p", "pairs"}}}`` of a hold folder.

    ``spearman`` and ``auroc`` map each static metric to its figure in ``metrics.json`` (None where
    the check has not run); ``held_bo`` / ``held_ubo`` are the mean held rates of the methods' final
    answers in ``validation.json``, ``p`` the paired Wilcoxon test over the pairs (None before the
    answers are validated).
    """
    out_dir = Path(out_dir)
    check = _read(out_dir, "metrics.json").get("objects", {})
    validation = _read(out_dir, "validation.json").get("problems", {})
    objects: Dict[str, Any] = {}
    for problem in [p for p in _PROTOCOLS if p in summary]:
        name = problem.split("~")[0]
        metrics = check.get(name, {})
        validated = validation.get(problem, {})
        methods = validated.get("methods", {})
        paired = validated.get("ubo_vs_bo", {})
        objects[name] = {"spearman": metrics.get("spearman"), "auroc": metrics.get("auroc"),
                         "held_bo": methods.get("bo", {}).get("mean"), "held_ubo": methods.get("ubo", {}).get("mean"),
                         "p": paired.get("wilcoxon_p"), "pairs": paired.get("pairs")}
    return {"objects": objects}


def make_report(out_dir: Union[str, Path]) -> Dict[str, Any]:
    """The standard report (``reporting.report.make_report``) with :func:`hold_objects` in ``summary.json``.

    Returns:
        The summary written, and its problems' entries under ``"problems"`` (as ``Study.report`` returns them).
    """
    from ubotorch.experiments.reporting.report import make_report as standard_report

    summary = standard_report(out_dir, annotate=hold_objects)
    return {**summary, "problems": {problem: summary[problem] for problem in _PROTOCOLS if problem in summary}}

"""``ubotorch reproduce ablation``: the departures of FAITHFULNESS.md, one switch at a time.

Each problem ``base~variant`` (``protocols.ABLATIONS``) is its base problem's protocol with one
setting changed, run with the base's seeds, so run i of a variant and run i of the base share
their initial design and their robustness perturbations. Besides the generic report (BO against
UBO per variant, ``table.md``), :func:`figures` writes ``ablations.md`` and ``ablations.json``:
per variant and method, the last iteration's figures against the base's, paired by run, with a
Wilcoxon test. The base's runs are the variant ``base~ours`` of the same folder, or the committed
reproduction's (``results/grasp``) for the grasp problems.
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any, Dict, List, Optional, Union

import numpy as np
import torch

from .protocols import ABLATIONS, GRASP
from ubotorch.experiments.reporting.report import paired_tests
from ubotorch.experiments.reporting.report_files import write_json, write_text
from ubotorch.experiments.framework.runs import FIGURES, FinishedRun, finished_runs
from ubotorch.experiments.framework.spec import Problem

__all__ = ["compare_to_base", "figures", "make_problem"]

PathLike = Union[str, Path]


def make_problem(name: str) -> Problem:
    """The problem of ablation ``name`` (``base~variant``): the base's, with its simulator options."""
    from ubotorch.evaluation import FailureTolerant

    if name not in ABLATIONS:
        raise ValueError(f"ablation must be one of {sorted(ABLATIONS)}, got {name!r}")
    base, protocol = name.split("~")[0], ABLATIONS[name]
    if base not in GRASP:
        from .synthetic import make_problem as synthetic_problem

        problem = synthetic_problem(base)
        problem.name, problem.label = name, protocol.label
        return problem
    from simulators import GraspObjective
    from simulators.objects.catalog import Placement

    options = dict(protocol.simulator)
    if "untuned" in options:
        facet, thumb = options.pop("untuned")
        options["placement"] = Placement(facet=facet, thumb=thumb)  # object-independent reach, stand-off
    objective = GraspObjective(base, dims=2, **options)
    bounds = torch.tensor([[0.0, 0.0], [1.0, 1.0]], dtype=torch.float64)
    return Problem(name=name, bounds=bounds, objective=objective, label=protocol.label,
                   true_objective=FailureTolerant(objective, protocol.loop["on_failure"]))


def _last(run: FinishedRun) -> Dict[str, float]:
    last = int(run.iterations[-1])
    return {figure: run.at(figure, last) for figure in FIGURES}


def _base_runs(name: str, here: Dict[str, Any], committed: Dict[str, Any]) -> Dict[str, Dict[int, FinishedRun]]:
    base = name.split("~")[0]
    return here.get(f"{base}~ours") or committed.get(base, {})


def compare_to_base(out_dir: PathLike, committed_dir: Optional[PathLike] = None) -> Dict[str, Any]:
    """Per variant and method: mean of each figure, the base's on the same runs, Wilcoxon p."""
    here = finished_runs(out_dir)
    committed_dir = Path(committed_dir if committed_dir is not None else "results/grasp")
    committed = finished_runs(committed_dir) if (committed_dir / "runs").exists() else {}
    report: Dict[str, Any] = {}
    for name in sorted(here):
        if name.endswith("~ours") or "~untuned" in name:
            continue  # the base itself; untuned placements are judged BO against UBO (table.md)
        base_runs = _base_runs(name, here, committed)
        for method, runs in here[name].items():
            base_method = base_runs.get(method, {})
            # Pairs only where both ran the same budget (a smoke variant never meets a full base).
            paired = sorted(i for i in set(runs) & set(base_method)
                            if int(runs[i].iterations[-1]) == int(base_method[i].iterations[-1]))
            if not paired:
                continue
            entry = {"pairs": len(paired)}
            for figure in FIGURES:
                variant = [_last(runs[i])[figure] for i in paired]
                base = [_last(base_runs[method][i])[figure] for i in paired]
                p_value = paired_tests(base, variant)["wilcoxon"]
                entry[figure] = {"variant": float(np.mean(variant)), "base": float(np.mean(base)),
                                 "p": p_value if math.isfinite(p_value) else None}
            report.setdefault(name, {})[method] = entry
    return report


def _table(report: Dict[str, Any]) -> str:
    def p(value: float) -> str:
        return "n/a" if value is None or not math.isfinite(value) else f"{value:.2g}"

    lines = ["| variant | method | pairs | mean: variant / base (p) | worst | std |", "|---|---|---|---|---|---|"]
    for name, methods in report.items():
        for method, entry in methods.items():
            cells = [f"{entry[f]['variant']:.4g} / {entry[f]['base']:.4g} ({p(entry[f]['p'])})" for f in FIGURES]
            lines.append(f"| {ABLATIONS[name].label} | {method.upper()} | {entry['pairs']} | " + " | ".join(cells) + " |")
    lines += ["", "Last iteration's robustness of the final answer, mean over the runs both the variant and the base "
              "finished (paired by run index: same initial design, same perturbations); p: two-sided Wilcoxon "
              "signed-rank test of variant against base."]
    return "\n".join(lines) + "\n"


def figures(out_dir: PathLike, args: argparse.Namespace) -> List[Path]:
    """Write ``ablations.md`` and ``ablations.json`` (variant against base) into ``out_dir``."""
    out_dir = Path(out_dir)
    report = compare_to_base(out_dir)
    write_json(out_dir / "ablations.json", report)
    write_text(out_dir / "ablations.md", _table(report))
    return [out_dir / "ablations.md"]

"""``ubotorch reproduce report DIR``: the paper's Table 1 and Figures 3-4 from a folder of runs.

Reads the run files that :mod:`ubotorch.experiments.framework.runner` wrote under ``DIR/runs`` (any
problems: synthetic functions or grasp objects) and writes

- ``DIR/table.md``: per problem, the last-iteration mean over runs of the incumbent's mean /
  worst / std under input noise, BO vs UBO, each with a 95% t confidence interval, and a paired
  Wilcoxon signed-rank test (two-sided, runs paired by index: same initial design, same
  robustness perturbations); the paired t-test's p-value is kept in ``summary.json`` too;
- ``DIR/<problem>_iterations.png``: the three figures against the iteration, mean over runs with
  a 95% band, BO vs UBO;
- ``DIR/summary.json``: the table's numbers, p-values and the wall time of the runs.

A study's own figures (Figure 2, Figure 5) are drawn by its module (``synthetic``, ``grasp``). A
folder of a study with its own report (``ubotorch reproduce robust``) gets that report instead.
"""
from __future__ import annotations

import argparse
import math
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
from matplotlib.figure import Figure
from scipy import stats

from ubotorch.experiments.studies.protocols import PAPER_TABLE1, STUDIES
from .report_files import ReportRefused, guard_summary, write_figure, write_json, write_text
from ubotorch.loop.records import JsonLines

from ubotorch.experiments.framework.runs import FIGURES, FinishedRun, finished_runs, read_experiment, run_file_paths
from ubotorch.experiments.framework.spec import canonical_path, load_function

__all__ = [
    "compared_methods",
    "confidence_interval",
    "paired_tests",
    "summarize",
    "write_table",
    "plot_problem",
    "make_report",
    "study_report",
    "write_report",
    "without_nan",
    "configure_parser",
    "main",
]

# Under input noise a good answer has a high mean and worst case and a low spread.
_HIGHER_IS_BETTER = {"mean": True, "worst": True, "std": False}
_METHOD_LABELS = {"bo": "BO", "ubo": "UBO"}
_META_KEYS = ("p_values", "tests", "wall_seconds", "objects")  # summary.json's keys that are not problems
Runs = Dict[str, Dict[int, FinishedRun]]


def confidence_interval(values: Sequence[float], level: float = 0.95) -> Tuple[float, float]:
    """Student-t confidence interval of the mean of ``values`` (NaNs if fewer than 2 values)."""
    values = np.asarray(values, dtype=float)
    if values.size < 2:
        return (math.nan, math.nan)
    mean, sem = values.mean(), stats.sem(values)
    if sem == 0:  # scipy rejects a zero scale; the interval is then the point itself
        return (float(mean), float(mean))
    low, high = stats.t.interval(level, values.size - 1, loc=mean, scale=sem)
    return (float(low), float(high))


def compared_methods(methods) -> Optional[Tuple[str, str]]:
    """``(plain BO's arm, UBO's arm)`` among a study's method names, or ``None``.

    ``("bo", "ubo")`` where both ran; otherwise the one variant ``bo-*`` and the one ``ubo-*`` (a
    study whose arms are, say, ``bo-mcmc`` and ``ubo-auto-mcmc``; BoTorch's ``botorch-*`` arms are
    neither).
    """
    names = set(methods)
    if {"bo", "ubo"} <= names:
        return ("bo", "ubo")
    bo = sorted(name for name in names if name.startswith("bo-"))
    ubo = sorted(name for name in names if name.startswith("ubo-"))
    return (bo[0], ubo[0]) if len(bo) == 1 and len(ubo) == 1 else None


def paired_tests(bo: Sequence[float], ubo: Sequence[float]) -> Dict[str, float]:
    """Two-sided paired tests of UBO against BO: ``{"wilcoxon": p, "ttest": p}``.

    Identical samples give p = 1 (no evidence of a difference); fewer than 2 pairs give NaN.
    """
    bo, ubo = np.asarray(bo, dtype=float), np.asarray(ubo, dtype=float)
    if bo.size < 2:
        return {"wilcoxon": math.nan, "ttest": math.nan}
    if np.all(ubo == bo):
        return {"wilcoxon": 1.0, "ttest": 1.0}
    return {
        "wilcoxon": float(stats.wilcoxon(ubo, bo).pvalue),
        "ttest": float(stats.ttest_rel(ubo, bo).pvalue),
    }


def _common_iterations(methods: Dict[str, Runs]) -> List[int]:
    sets = [set(run.iterations.tolist()) for runs in methods.values() for run in runs.values()]
    return sorted(set.intersection(*sets)) if sets else []


def summarize(out_dir: Union[str, Path], runs: Optional[Dict[str, Dict[str, Runs]]] = None) -> Dict[str, Any]:
    """The report's numbers (the content of ``summary.json``).

    Args:
        out_dir: experiment folder.
        runs: its ``finished_runs`` when the caller has read them already.

    Returns:
        ``{problem: {method: {"mean", "worst", "std", "ci95": {figure: [lo, hi]}, "runs",
        "iterations", "seconds_per_run"}}, "p_values": {problem: {figure: Wilcoxon p}},
        "tests": {problem: {"p_values": "wilcoxon", "pairs": n, "ttest": {figure: p}}},
        "wall_seconds": float or None}``;
        figures are at the last common iteration, averaged over finished runs.
    """
    experiment = read_experiment(out_dir)
    summary: Dict[str, Any] = {}
    p_values: Dict[str, Dict[str, float]] = {}
    tests: Dict[str, Dict[str, Any]] = {}
    runs = finished_runs(out_dir) if runs is None else runs
    known = experiment.get("problems", {})  # the order the problems were run in
    order = [p for p in known if p in runs] + sorted(set(runs) - set(known))
    for problem in order:
        methods = runs[problem]
        iterations = _common_iterations(methods)
        if not iterations:
            continue
        last = iterations[-1]
        summary[problem] = {}
        for method, method_runs in methods.items():
            entry: Dict[str, Any] = {"ci95": {}}
            for figure in FIGURES:
                values = [r.at(figure, last) for r in method_runs.values()]
                entry[figure] = float(np.mean(values))
                entry["ci95"][figure] = list(confidence_interval(values))
            entry["runs"] = len(method_runs)
            entry["iterations"] = int(last)
            entry["seconds_per_run"] = float(np.mean([r.done.seconds for r in method_runs.values()]))
            summary[problem][method] = entry
        paired = sorted(set(methods.get("bo", {})) & set(methods.get("ubo", {})))
        p_values[problem] = {}
        tests[problem] = {"p_values": "wilcoxon signed-rank, two-sided", "pairs": len(paired), "ttest": {}}
        for figure in FIGURES:
            result = paired_tests(
                [methods["bo"][i].at(figure, last) for i in paired],
                [methods["ubo"][i].at(figure, last) for i in paired],
            )
            p_values[problem][figure] = result["wilcoxon"]
            tests[problem]["ttest"][figure] = result["ttest"]
    summary["p_values"] = p_values
    summary["tests"] = tests
    summary["wall_seconds"] = experiment.get("wall_seconds")
    return summary


def _number(value: float) -> str:
    return "n/a" if value is None or not math.isfinite(value) else f"{value:.4g}"


def _cell(entry: Dict[str, Any], figure: str, bold: bool) -> str:
    low, high = entry["ci95"][figure]
    half = (high - low) / 2 if math.isfinite(low) else math.nan
    text = f"{_number(entry[figure])} ± {_number(half)}"
    return f"**{text}**" if bold else text


def write_table(summary: Dict[str, Any], path: Union[str, Path], labels: Optional[Dict[str, str]] = None) -> None:
    """Write the Markdown table (paper's Table 1 layout) of a :func:`summarize` result."""
    labels = labels or {}
    problems = [p for p in summary if p not in _META_KEYS]
    header = ["", "runs"]
    for figure in FIGURES:
        header += [f"{figure} y_mc(x*) BO", "UBO", "p"]
    lines = ["| " + " | ".join(header) + " |", "|" + "---|" * len(header)]
    for problem in problems:
        entries = summary[problem]
        if not {"bo", "ubo"} <= set(entries):
            continue
        row = [labels.get(problem, problem), f"{entries['bo']['runs']} / {entries['ubo']['runs']}"]
        for figure in FIGURES:
            sign = 1 if _HIGHER_IS_BETTER[figure] else -1
            ubo_better = sign * (entries["ubo"][figure] - entries["bo"][figure]) > 0
            bo_better = sign * (entries["bo"][figure] - entries["ubo"][figure]) > 0
            row += [
                _cell(entries["bo"], figure, bo_better),
                _cell(entries["ubo"], figure, ubo_better),
                _number(summary["p_values"][problem][figure]),
            ]
        lines.append("| " + " | ".join(row) + " |")
    iterations = {summary[p]["ubo"]["iterations"] for p in problems if "ubo" in summary[p]}
    lines += [
        "",
        f"Incumbent's robustness at the last iteration ({', '.join(map(str, sorted(iterations)))}), mean over runs "
        "± half-width of the 95% Student-t confidence interval; bold: the better method (higher mean and worst, "
        "lower std). p: two-sided Wilcoxon signed-rank test on the runs paired by index (same initial design, "
        "same robustness perturbations); paired t-test p-values are in summary.json.",
    ]
    known = [p for p in problems if p in PAPER_TABLE1]
    if known:
        lines += ["", "The paper's Table 1 (BO / UBO), for comparison:", ""]
        lines += ["| | mean | worst | std |", "|---|---|---|---|"]
        for problem in known:
            cells = [f"{bo:.3f} / {ubo:.3f}" for bo, ubo in (PAPER_TABLE1[problem][f] for f in FIGURES)]
            lines.append(f"| {labels.get(problem, problem)} | " + " | ".join(cells) + " |")
    wall = summary.get("wall_seconds")
    if wall is not None:
        lines += ["", f"Wall time of the runs: {wall / 60:.1f} min."]
    write_text(path, "\n".join(lines) + "\n")


def plot_problem(methods: Dict[str, Runs], label: str, path: Union[str, Path]) -> None:
    """Mean / worst / std against the iteration, mean over runs with a 95% band, BO vs UBO."""
    iterations = _common_iterations(methods)
    figure = Figure(figsize=(13, 3.6), layout="constrained")
    axes = figure.subplots(1, len(FIGURES))
    for ax, name in zip(axes, FIGURES):
        for color, method in zip(("C0", "C3"), ("bo", "ubo")):
            if method not in methods:
                continue
            values = np.array([[r.at(name, i) for i in iterations] for r in methods[method].values()])
            mean = values.mean(0)
            bands = np.array([confidence_interval(values[:, j]) for j in range(len(iterations))])
            ax.plot(iterations, mean, color=color, label=f"{_METHOD_LABELS[method]} ({len(values)} runs)")
            ax.fill_between(iterations, bands[:, 0], bands[:, 1], color=color, alpha=0.2, linewidth=0)
        ax.set_xlabel("iteration")
        ax.set_title(f"{label}: {name} y_mc(x*)" if name != "std" else f"{label}: std y_mc(x*)")
        ax.grid(alpha=0.3)
    axes[0].legend()
    write_figure(figure, path, dpi=120)


def make_report(out_dir: Union[str, Path], annotate: Optional[Callable[[Path, Dict[str, Any]], Dict[str, Any]]] = None
                ) -> Dict[str, Any]:
    """Write ``table.md``, ``summary.json`` and one figure per problem into ``out_dir``.

    Args:
        out_dir: the experiment folder.
        annotate: ``(out_dir, summary) -> keys`` a study adds to ``summary.json`` beside its problems
            (each key also in ``_META_KEYS``), or None.

    Returns:
        The summary (as written to ``summary.json``, NaN written as null).
    """
    out_dir = Path(out_dir)
    runs = finished_runs(out_dir)  # read once: the files of a large study take seconds to parse
    summary = summarize(out_dir, runs)
    if annotate is not None:
        summary.update(annotate(out_dir, summary))
    guard_summary(out_dir, summary)
    labels = read_experiment(out_dir).get("problems", {})
    write_table(summary, out_dir / "table.md", labels)
    for problem in summary:
        if problem in runs:
            plot_problem(runs[problem], labels.get(problem, problem), out_dir / f"{problem}_iterations.png")
    summary = without_nan(summary)
    write_json(out_dir / "summary.json", summary)
    return summary


def without_nan(value: Any) -> Any:
    """``value`` (nested dicts, lists, numbers) with every non-finite float replaced by None.

    NaN is not JSON; null says "not computable" (e.g. a confidence interval from one run).
    """
    if isinstance(value, dict):
        return {k: without_nan(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [without_nan(v) for v in value]
    if isinstance(value, float) and not math.isfinite(value):
        return None
    return value


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Options of ``ubotorch reproduce report``."""
    parser.add_argument("dir", help="experiment folder written by `ubotorch reproduce <study>`")


def study_report(out_dir: Union[str, Path]) -> Optional[str]:
    """The ``"module:function"`` of the study report that ``out_dir``'s runs call for, or None.

    A study with a report of its own (``Study.report``: the robust study's regret tables) is
    recognised by the problem factory in its run files' spec lines; None means this module's
    :func:`make_report` (the paper's BO / UBO table), also for a folder without runs.
    """
    reports = {study.factory: study.report for study in STUDIES.values()}
    for path in run_file_paths(out_dir):
        records = JsonLines(path).read_raw()
        if records and "spec" in records[0]:  # no records: a spec line cut off by a crash
            factory = records[0]["spec"].get("factory")
            return reports.get(canonical_path(factory)) if isinstance(factory, str) else None
    return None


def write_report(out_dir: Union[str, Path], report: Optional[str] = None) -> List[str]:
    """Write the report ``report`` names (a ``Study.report``), else :func:`make_report`'s.

    Returns:
        The problems it covers.
    """
    if report is None:
        return [p for p in make_report(out_dir) if p not in _META_KEYS]
    return list(load_function(report)(out_dir)["problems"])


def main(args: argparse.Namespace) -> int:
    """Write the report of ``args.dir`` (its study's own where it has one); 1, writing nothing, if it would shrink one."""
    try:
        write_report(args.dir, study_report(args.dir))
    except ReportRefused as refusal:
        print(f"ubotorch reproduce report: {refusal}")
        return 1
    print(Path(args.dir, "table.md").read_text())
    return 0

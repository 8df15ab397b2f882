"""The robust study's report: every method against the paper's UBO, per problem, and a ranking.

Reads the finished runs of ``DIR/runs`` (``ubotorch.experiments.framework.runs``) and writes

- ``DIR/table.md``: an overview (the final answer's regret, or mean, per problem for the paper's
  UBO, every rule and BoTorch's methods, and the pooled wins and losses per group); then per
  problem, per method at the last common iteration, the mean over runs of the answer's mean /
  worst / std under the noise and its regret against the robust optimum, each
  ± the half-width of the 95% Student-t interval; the two-sided Wilcoxon signed-rank p-value of
  the regret (the mean where no regret is known) against the reference method (the paper's UBO,
  ``ubo-mcmc``, else ``ubo-map``), runs paired by index (same initial design, same robustness
  perturbations); and the wall time per iteration (median over runs). Then the mean rank of
  each method over the problems (rank 1: the lowest mean regret, or highest mean), and, pooled
  over every (problem, run) pair, how often each method's answer beats the reference's, with the
  two-sided sign test (scale-free, so problems of any range pool), and the same counts for the
  pairs of :data:`HEAD_TO_HEAD` (cubature against QMC-32, plain BO against cubature, ...);
- ``DIR/<problem>_iterations.png``: regret (or mean), worst and wall time against the iteration;
- ``DIR/summary.json``: the numbers.
"""
from __future__ import annotations

import math
from pathlib import Path
from typing import Any, Dict, List, Sequence, Tuple, Union

import numpy as np

from ubotorch.boundary import BOUNDARIES
from ubotorch.loop.records import JsonLines, RobustnessRecord

from .report import without_nan, confidence_interval, paired_tests
from .report_files import guard_summary, write_figure, write_json, write_text
from ubotorch.experiments.framework.runs import finished_runs, read_experiment

__all__ = ["EXTEND_HEAD_TO_HEAD", "EXTEND_REFERENCES", "HEAD_TO_HEAD", "REFERENCES", "make_report", "read_curves",
           "summarize"]

#: The reference of the paired tests: the first of these that ran on the problem.
REFERENCES = ("ubo-mcmc", "ubo-map", "ubo")
#: The reference of a study whose problems all carry a boundary model (``<name>~extend``): plain
#: BO, the method a robust one must not lose to.
EXTEND_REFERENCES = ("bo-map", "bo-mcmc", "bo")
_FIGURES = ("mean", "worst", "std", "regret")
_HIGHER = {"mean": True, "worst": True, "std": False, "regret": False}
#: The pooled comparison's groups of problems, by input dimension: the paper's kappa = 3 - d gives
#: the unscented transform's centre a negative weight from d = 4 on.
_GROUPS = {"all": lambda d: True, "d <= 3": lambda d: d <= 3, "d >= 4": lambda d: d >= 4}
#: The overview's columns: each of ubotorch's methods with sampled hyperparameters where it ran
#: (else MAP), and BoTorch's.
_OVERVIEW = ("bo", "ubo", "ubo-sc", "ubo-gh", "ubo-qmc", "ubo-incqmc", "ubo-auto", "ubo-auto-floor", "ubo-auto-cont",
             "ubo-auto-cont-floor", "ubo-auto-cont-ds", "ubo-auto-cont-ds-floor")
_OVERVIEW_BOTORCH = ("botorch-exp-32", "botorch-var-32", "botorch-exp-2d1", "botorch-var-2d1", "botorch-exp-2d1-mcmc",
                     "botorch-var-2d1-mcmc", "botorch-exp-32-mcmc", "botorch-var-32-mcmc")
#: The head-to-head comparisons besides the reference's (``(method, against)``), the ones the
#: recommended default and the README's reading rest on: cubature against QMC-32 from d = 4, plain
#: BO against cubature, n_w = 32 against 2d+1, and BoTorch's fully Bayesian GP against its MAP fit.
HEAD_TO_HEAD = (("ubo-sc-mcmc", "ubo-qmc-mcmc"), ("ubo-sc-map", "ubo-qmc-map"), ("bo-mcmc", "ubo-sc-mcmc"),
                ("ubo-map", "ubo-mcmc"), ("botorch-exp-32", "botorch-exp-2d1"), ("botorch-var-32", "botorch-var-2d1"),
                ("botorch-exp-2d1-mcmc", "botorch-exp-2d1"), ("botorch-var-2d1-mcmc", "botorch-var-2d1"),
                ("botorch-var-2d1-mcmc", "botorch-exp-2d1-mcmc"), ("botorch-exp-32-mcmc", "botorch-exp-32"),
                ("botorch-var-32-mcmc", "botorch-var-32"))
#: The extend study's pairs: what the lengthscale floor changes, the floor's arms against BoTorch,
#: and the slice-sampled arms (the library's default fit) against plain BO fitted the same way.
EXTEND_HEAD_TO_HEAD = (("ubo-auto-floor-map", "ubo-auto-map"), ("ubo-auto-cont-floor-map", "ubo-auto-cont-map"),
                       ("ubo-auto-cont-ds-floor-map", "ubo-auto-cont-ds-map"),
                       ("ubo-auto-cont-ds-floor-map", "ubo-auto-cont-floor-map"),
                       ("ubo-auto-cont-floor-map", "botorch-exp-32"), ("ubo-auto-cont-ds-floor-map", "botorch-exp-32"),
                       ("ubo-auto-cont-floor-map", "botorch-exp-2d1"), ("ubo-auto-cont-ds-floor-map", "botorch-exp-2d1"),
                       ("ubo-auto-cont-floor-mcmc", "bo-mcmc"), ("ubo-auto-mcmc", "bo-mcmc"),
                       ("ubo-auto-cont-floor-mcmc", "ubo-auto-mcmc"), ("ubo-auto-cont-floor-mcmc", "botorch-exp-32"),
                       ("ubo-auto-cont-floor-mcmc", "ubo-auto-cont-floor-map"), ("bo-mcmc", "bo-map"),
                       ("ubo-auto-map", "ubo-map"), ("ubo-auto-map", "ubo-sc-map"))


def read_curves(out_dir: Union[str, Path]) -> Dict[str, Dict[str, Dict[int, Dict[str, np.ndarray]]]]:
    """``{problem: {method: {run: {"iteration", "mean", "worst", "std", "regret", "seconds", "dim"}}}}``.

    Finished runs only; ``regret`` is NaN where the run file has none (the grasp problem).
    """
    out = Path(out_dir)
    curves: Dict[str, Dict[str, Dict[int, Dict[str, np.ndarray]]]] = {}
    for problem, methods in finished_runs(out).items():
        for method, runs in methods.items():
            for index, run in runs.items():
                stem = f"{problem}-{method}-{index:03d}"
                records = [r for r in JsonLines(out / "runs" / f"{stem}.jsonl").read() if isinstance(r, RobustnessRecord)]
                by_iteration = {r.iteration: r for r in records}
                iterations = sorted(by_iteration)
                entry = {"iteration": np.array(iterations), "dim": len(records[0].incumbent)}
                for name in ("mean", "worst", "std", "seconds"):
                    entry[name] = np.array([by_iteration[i][name] for i in iterations], dtype=float)
                entry["regret"] = np.array([math.nan if by_iteration[i].regret is None else by_iteration[i].regret
                                            for i in iterations], dtype=float)
                curves.setdefault(problem, {}).setdefault(method, {})[index] = entry
    return curves


def _at(entry: Dict[str, np.ndarray], name: str, iteration: int) -> float:
    return float(entry[name][list(entry["iteration"]).index(iteration)])


def _seconds_per_iteration(entry: Dict[str, np.ndarray]) -> float:
    iterations, seconds = entry["iteration"], entry["seconds"]
    if len(iterations) < 2:
        return math.nan
    return float((seconds[-1] - seconds[0]) / (iterations[-1] - iterations[0]))


def summarize(out_dir: Union[str, Path], head_to_head: Sequence[Tuple[str, str]] = HEAD_TO_HEAD,
              references: Sequence[str] = REFERENCES) -> Dict[str, Any]:
    """The report's numbers: ``{"problems": {problem: {...}}, "ranking": {method: {...}}, "pooled":
    {group: {...}}, "head_to_head": {group: {"method vs against": counts}}}``.

    Args:
        out_dir: the study's folder (``DIR/runs`` holds the runs).
        head_to_head: ``(method, against)`` pairs counted like the pooled comparison; pairs that
            share no (problem, run) are left out.
        references: the paired tests' reference, the first of these that ran.
    """
    curves = read_curves(out_dir)
    known = read_experiment(out_dir).get("problems", {})
    problems: Dict[str, Any] = {}
    finals: Dict[str, Dict[str, Dict[int, float]]] = {}  # problem -> method -> run -> the tested figure
    for problem in [p for p in known if p in curves] + sorted(set(curves) - set(known)):
        methods = curves[problem]
        common = set.intersection(*[set(e["iteration"].tolist()) for runs in methods.values() for e in runs.values()])
        if not common:
            continue
        last = max(common)
        reference = next((m for m in references if m in methods), next(iter(methods)))
        has_regret = all(np.isfinite(_at(e, "regret", last)) for runs in methods.values() for e in runs.values())
        tested = "regret" if has_regret else "mean"
        entries = {}
        finals[problem] = {method: {i: _at(e, tested, last) for i, e in runs.items()} for method, runs in methods.items()}
        for method, runs in methods.items():
            entry: Dict[str, Any] = {"runs": len(runs), "ci95": {}}
            for name in _FIGURES:
                values = [_at(e, name, last) for e in runs.values()]
                entry[name] = float(np.mean(values))
                entry["ci95"][name] = list(confidence_interval(values))
            paired = sorted(set(runs) & set(methods[reference]))
            entry["p_vs_reference"] = paired_tests([finals[problem][reference][i] for i in paired],
                                                   [finals[problem][method][i] for i in paired])["wilcoxon"]
            entry["pairs"] = len(paired)
            entry["seconds_per_iteration"] = float(np.median([_seconds_per_iteration(e) for e in runs.values()]))
            entry["seconds_per_run"] = float(np.mean([e["seconds"][-1] for e in runs.values()]))
            entries[method] = entry
        dim = next(iter(next(iter(methods.values())).values()))["dim"]
        problems[problem] = {"label": known.get(problem, problem), "dim": dim, "iteration": int(last),
                             "reference": reference, "tested": tested, "methods": entries}
    grouped = {group: {p: (d["tested"], finals[p]) for p, d in problems.items() if keep(d["dim"])}
               for group, keep in _GROUPS.items()}
    return {"problems": problems, "ranking": _ranking(problems),
            "pooled": {group: _pooled(values, references) for group, values in grouped.items()},
            "head_to_head": {group: _head_to_head(values, head_to_head) for group, values in grouped.items()}}


def _wins(problems: Dict[str, Tuple[str, Dict[str, Dict[int, float]]]], method: str, against: str) -> Dict[str, Any]:
    """``method`` against ``against`` over every (problem, run) pair both ran, of ``{problem:
    (tested figure, {method: {run: value}})}``: ``{"wins", "losses", "ties", "pairs", "problems",
    "p_sign"}``; a win is a lower regret (a higher mean where no regret is known) on the same run."""
    from scipy import stats

    entry = {"wins": 0, "losses": 0, "ties": 0, "pairs": 0, "problems": 0}
    for tested, values in problems.values():
        if method not in values or against not in values:
            continue
        sign = 1.0 if _HIGHER[tested] else -1.0
        paired = sorted(set(values[method]) & set(values[against]))
        entry["problems"] += bool(paired)
        for i in paired:
            gain = sign * (values[method][i] - values[against][i])
            entry["pairs"] += 1
            entry["wins" if gain > 0 else "losses" if gain < 0 else "ties"] += 1
    decided = entry["wins"] + entry["losses"]
    entry["p_sign"] = float(stats.binomtest(entry["wins"], decided).pvalue) if decided else math.nan
    return entry


def _pooled(problems: Dict[str, Tuple[str, Dict[str, Dict[int, float]]]], references: Sequence[str]) -> Dict[str, Any]:
    """Each method against the reference (the first of ``references`` run everywhere), by
    :func:`_wins`: ``{"reference", "methods": {method: counts}}``, best net wins first."""
    everywhere = [m for m in references if all(m in values for _, values in problems.values())]
    if not problems or not everywhere:
        return {"reference": None, "methods": {}}
    reference = everywhere[0]
    methods = dict.fromkeys(m for _, values in problems.values() for m in values if m != reference)
    counts = {m: _wins(problems, m, reference) for m in methods}
    order = sorted(counts, key=lambda m: -(counts[m]["wins"] - counts[m]["losses"]) / max(counts[m]["pairs"], 1))
    return {"reference": reference, "methods": {m: counts[m] for m in order}}


def _head_to_head(problems: Dict[str, Tuple[str, Dict[str, Dict[int, float]]]],
                  pairs: Sequence[Tuple[str, str]]) -> Dict[str, Dict[str, Any]]:
    """``{"method vs against": counts}`` for the ``pairs`` that share at least one (problem, run);
    ``counts["by_problem"]``: each problem's own counts and two-sided Wilcoxon ``p`` on the pairs."""
    counts = {}
    for m, a in pairs:
        entry = _wins(problems, m, a)
        if not entry["pairs"]:
            continue
        entry["by_problem"] = {}
        for problem, (tested, values) in problems.items():
            if m in values and a in values:
                paired = sorted(set(values[m]) & set(values[a]))
                own = _wins({problem: (tested, values)}, m, a)
                own["p"] = paired_tests([values[a][i] for i in paired], [values[m][i] for i in paired])["wilcoxon"]
                entry["by_problem"][problem] = {k: own[k] for k in ("wins", "losses", "ties", "p")}
        counts[f"{m} vs {a}"] = entry
    return counts


def _ranking(problems: Dict[str, Any]) -> Dict[str, Any]:
    ranks: Dict[str, List[float]] = {}
    for data in problems.values():
        figure = data["tested"]
        sign = 1.0 if _HIGHER[figure] else -1.0
        order = sorted(data["methods"], key=lambda m: -sign * data["methods"][m][figure])
        for rank, method in enumerate(order, 1):
            ranks.setdefault(method, []).append(rank)
    return {m: {"mean_rank": float(np.mean(r)), "problems": len(r)} for m, r in sorted(ranks.items(), key=lambda kv: np.mean(kv[1]))}


def _cell(entry: Dict[str, Any], name: str, digits: int = 4) -> str:
    value, (low, high) = entry[name], entry["ci95"][name]
    if value is None or not math.isfinite(value):
        return "n/a"
    half = (high - low) / 2 if low is not None and math.isfinite(low) else math.nan
    return f"{value:.{digits}g} ± {half:.2g}" if math.isfinite(half) else f"{value:.{digits}g}"


def _overview_columns(summary: Dict[str, Any]) -> List[str]:
    ran = {m for data in summary["problems"].values() for m in data["methods"]}
    columns = [next((m for m in (f"{base}-mcmc", f"{base}-map") if m in ran), None) for base in _OVERVIEW]
    return [m for m in (*columns, *_OVERVIEW_BOTORCH) if m in ran]


def _overview(summary: Dict[str, Any]) -> List[str]:
    """The final answer's tested figure per problem and method, mean ± 95% half-width; a cell's
    own run count in brackets where it has fewer than the row's most; bold: the row's best."""
    columns = _overview_columns(summary)
    lines = ["| problem | runs | " + " | ".join(columns) + " |", "|---" * (len(columns) + 2) + "|"]
    for data in summary["problems"].values():
        tested, entries = data["tested"], data["methods"]
        present = [m for m in columns if m in entries]
        counts = [entries[m]["runs"] for m in present]
        sign = 1.0 if _HIGHER[tested] else -1.0
        best = max(present, key=lambda m: sign * entries[m][tested])
        cells = []
        for method in columns:
            if method not in entries:
                cells.append("—")
                continue
            entry = entries[method]
            text = _cell(entry, tested, digits=3)
            if entry["runs"] < max(counts):
                text += f" ({entry['runs']})"
            cells.append(f"**{text}**" if method == best else text)
        runs = f"{min(counts)}/{max(counts)}" if min(counts) < max(counts) else str(max(counts))
        label = data["label"] if tested == "regret" else f"{data['label']} ({tested})"
        lines.append("| " + " | ".join([label, runs, *cells]) + " |")
    return lines


def _counts_table(title: str, groups: Dict[str, Dict[str, Dict[str, Any]]]) -> List[str]:
    """One row per compared method (or pair): wins–losses (ties), sign-test p, one column per group
    of ``{group: {row: counts}}``."""
    rows = list(dict.fromkeys(r for counts in groups.values() for r in counts))
    lines = [f"| {title} | " + " | ".join(f"{g}: wins–losses (ties), p" for g in groups) + " |",
             "|---" * (len(groups) + 1) + "|"]
    for row in rows:
        cells = []
        for counts in groups.values():
            c = counts.get(row)
            if c is None or not c["pairs"]:
                cells.append("—")
                continue
            ties = f" ({c['ties']})" if c["ties"] else ""
            p = "n/a" if not math.isfinite(c["p_sign"]) else format(c["p_sign"], ".2g")
            cells.append(f"{c['wins']}–{c['losses']}{ties}, {p}")
        lines.append("| " + " | ".join([row, *cells]) + " |")
    return lines


def _pooled_overview(summary: Dict[str, Any]) -> List[str]:
    """One row per method against the reference, per group (:func:`_counts_table`)."""
    groups = {g: p for g, p in summary.get("pooled", {}).items() if p.get("reference")}
    if not groups:
        return []
    reference = next(iter(groups.values()))["reference"]
    return _counts_table(f"against {reference}", {g: p["methods"] for g, p in groups.items()})


def write_table(summary: Dict[str, Any], path: Union[str, Path]) -> None:
    """The Markdown report of a :func:`summarize` result."""
    lines = ["# Robust BO: the answer's robustness per method", "",
             "## Overview: the final answer's regret (the mean where no regret is known), mean ± 95% half-width", "",
             *_overview(summary), ""]
    pooled = _pooled_overview(summary)
    if pooled:
        lines += ["## Overview: pooled wins and losses (sign test)", "", *pooled, ""]
    head_to_head = summary.get("head_to_head", {})
    if any(head_to_head.values()):
        lines += ["## Head to head: the first method against the second, pooled like the overview (sign test)", "",
                  *_counts_table("method vs against", head_to_head), ""]
    for problem, data in summary["problems"].items():
        lines += [f"## {data['label']} (iteration {data['iteration']}; p: Wilcoxon on {data['tested']} "
                  f"vs {data['reference']})", "",
                  "| method | runs | mean | worst | std | regret | p | s / iteration |", "|---|---|---|---|---|---|---|---|"]
        for method, entry in data["methods"].items():
            p = entry["p_vs_reference"]
            cells = [method, str(entry["runs"]), *(_cell(entry, name) for name in _FIGURES),
                     "—" if method == data["reference"] else ("n/a" if p is None or not math.isfinite(p) else f"{p:.3g}"),
                     f"{entry['seconds_per_iteration']:.3g}"]
            lines.append("| " + " | ".join(cells) + " |")
        lines.append("")
    lines += ["## Mean rank over the problems (1: lowest regret, or highest mean where no regret is known)", "",
              "| method | mean rank | problems |", "|---|---|---|"]
    lines += [f"| {m} | {r['mean_rank']:.2f} | {r['problems']} |" for m, r in summary["ranking"].items()]
    for group, pooled in summary.get("pooled", {}).items():
        if not pooled.get("reference"):
            continue
        scope = "every problem" if group == "all" else f"the problems with {group}"
        lines += ["", f"## Against {pooled['reference']}, pooled over every (problem, run) pair of {scope}", "",
                  "| method | wins | losses | ties | pairs | problems | sign test p |", "|---|---|---|---|---|---|---|"]
        lines += [f"| {m} | {c['wins']} | {c['losses']} | {c['ties']} | {c['pairs']} | {c['problems']} | "
                  f"{'n/a' if not math.isfinite(c['p_sign']) else format(c['p_sign'], '.3g')} |"
                  for m, c in pooled["methods"].items()]
    lines += ["", "Means over runs ± half-width of the 95% Student-t interval. mean / worst / std: of the true function "
              "at Monte Carlo perturbations of the answer; regret: J* - J(answer), J the exact expected value under "
              "the noise, J* its maximum by dense quadrature (ubotorch.robust_functions). A win: a lower regret (a higher "
              "mean where no regret is known) than the reference's answer of the same run (same initial design)."]
    write_text(path, "\n".join(lines) + "\n")


def plot_problem(methods: Dict[str, Dict[int, Dict[str, np.ndarray]]], label: str, path: Union[str, Path]) -> None:
    """Regret (or mean), worst and cumulative wall time against the iteration, one line per method."""
    from matplotlib import colormaps
    from matplotlib.figure import Figure

    common = sorted(set.intersection(*[set(e["iteration"].tolist()) for runs in methods.values() for e in runs.values()]))
    first = next(iter(next(iter(methods.values())).values()))
    lead = "regret" if np.isfinite(first["regret"]).all() else "mean"
    figure = Figure(figsize=(15, 4.2), layout="constrained")
    axes = figure.subplots(1, 3)
    colours = colormaps["tab20"]
    for k, (method, runs) in enumerate(methods.items()):
        style = "--" if method.startswith("botorch") else "-"
        for ax, name in zip(axes, (lead, "worst", "seconds")):
            values = np.array([[_at(e, name, i) for i in common] for e in runs.values()])
            ax.plot(common, values.mean(0), style, color=colours(k % 20), lw=1.2, label=f"{method} ({len(values)})")
    for ax, name in zip(axes, (lead, "worst", "wall time (s, cumulative)")):
        ax.set_xlabel("iteration")
        ax.set_title(f"{label}: {name}")
        ax.grid(alpha=0.3)
    if lead == "regret":
        axes[0].set_yscale("symlog", linthresh=1e-3)
    axes[2].legend(fontsize=6, ncol=2)
    write_figure(figure, path, dpi=110)


def make_report(out_dir: Union[str, Path]) -> Dict[str, Any]:
    """Write ``table.md``, ``summary.json`` and one figure per problem; returns the summary.

    A study whose problems all carry a boundary model is compared with plain BO
    (:data:`EXTEND_REFERENCES`, :data:`EXTEND_HEAD_TO_HEAD`); any other with the paper's UBO."""
    out = Path(out_dir)
    problems = read_experiment(out).get("problems", {})
    if problems and all(name.rpartition("~")[2] in BOUNDARIES for name in problems):  # "<function>~extend"
        summary = summarize(out, EXTEND_HEAD_TO_HEAD, EXTEND_REFERENCES)
    else:
        summary = summarize(out)
    guard_summary(out, summary)
    write_table(summary, out / "table.md")
    curves = read_curves(out)
    for problem, data in summary["problems"].items():
        plot_problem(curves[problem], data["label"], out / f"{problem}_iterations.png")
    summary = without_nan(summary)
    write_json(out / "summary.json", summary)
    return summary

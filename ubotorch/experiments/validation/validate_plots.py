"""The figure of a reproduction's dynamic validation (``validation.png`` beside ``validation.json``)."""
from __future__ import annotations

import os
from typing import Any, Dict

import numpy as np

__all__ = ["plot_validation"]

_COLOURS = ("C0", "C1")  # plain BO, UBO


def _t_half_width(values: np.ndarray) -> float:
    """Half-width of the 95 % Student-t interval of the mean (0 for fewer than 2 values)."""
    from scipy import stats

    if values.size < 2:
        return 0.0
    return float(stats.t.ppf(0.975, values.size - 1) * values.std(ddof=1) / np.sqrt(values.size))


def plot_validation(summary: Dict[str, Any], path: os.PathLike) -> None:
    """Per problem and method: the answers' lift-and-shake success rates.

    Bars: the mean over the runs' answers of each answer's success rate over its trials, with
    the 95 % Student-t interval over the answers; dots: the answers themselves; above each pair
    the paired Wilcoxon p of UBO against BO (``validate_runs``'s ``ubo_vs_bo``).

    Args:
        summary: ``validate_runs``'s result (``validation.json``).
        path: the PNG to write.
    """
    from matplotlib.figure import Figure

    from ubotorch.experiments.reporting.report import compared_methods

    problems = list(summary["problems"])
    figure = Figure(figsize=(max(4.5, 1.6 * len(problems) + 1.5), 3.8), layout="constrained")
    ax = figure.subplots()
    width = 0.38
    jitter = np.random.default_rng(0)
    for i, problem in enumerate(problems):
        entry = summary["problems"][problem]
        for k, method in enumerate(compared_methods(entry["methods"]) or sorted(entry["methods"])[:2]):
            rates = np.array(list(entry["methods"][method]["runs"].values()), dtype=float) * 100
            centre = i + (k - 0.5) * width
            ax.bar(centre, rates.mean(), width * 0.9, yerr=_t_half_width(rates), capsize=3,
                   color=_COLOURS[k], alpha=0.55, label=method.upper() if i == 0 else None)
            ax.scatter(centre + jitter.uniform(-0.12, 0.12, rates.size) * width, rates, s=7,
                       color=_COLOURS[k], edgecolors="k", linewidths=0.2, zorder=3)
        test = entry.get("ubo_vs_bo")
        if test and test.get("wilcoxon_p") is not None:
            ax.annotate(f"p = {test['wilcoxon_p']:.2g}", (i, 1.0), xycoords=("data", "axes fraction"),
                        ha="center", va="bottom", fontsize=8)
    ax.set_xticks(range(len(problems)), [summary["problems"][p].get("label", p) for p in problems], fontsize=8)
    ax.set_ylabel("answers' success rate (%)")
    ax.set_ylim(-2, 103)  # dots at 0 and 100 % stay visible
    ax.legend(fontsize=8, loc="upper left")
    figure.suptitle(f"Lift and shake: {summary['trials']} noisy trials per answer, mean ± 95 % t-interval over the "
                    "answers (dots); p: paired Wilcoxon, UBO vs BO", fontsize=8)
    figure.savefig(path, dpi=110)

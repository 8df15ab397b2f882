"""Tables and sentences of the study pages, built from a study's committed files (no number by hand).

Each function takes a results folder (``results/<study>``) or the parsed JSON of one of its files
and returns Markdown. :mod:`ubotorch.experiments.reporting.study_pages` assembles them into pages.
"""
from __future__ import annotations

import json
import re
import statistics
from pathlib import Path
from typing import Dict, List, Optional

from .report import compared_methods

__all__ = ["bo_ubo_reading", "embed", "figure", "format_number", "format_p", "held", "quality_map_table", "read_json",
           "robust_optimum_table", "robust_reading", "validation_table"]

#: Below this p a difference is called significant in the generated sentences (two-sided tests).
SIGNIFICANCE = 0.05


def read_json(folder: Path, name: str) -> Optional[dict]:
    """The parsed ``folder/name``, or None where the study has no such file."""
    path = Path(folder) / name
    return json.loads(path.read_text()) if path.is_file() else None


def format_number(value: float, digits: int = 4) -> str:
    """``value`` with ``digits`` significant digits, in plain notation unless tiny or huge."""
    if value == 0:
        return "0"
    text = f"{value:.{digits}g}"
    return text.replace("e-0", "e-").replace("e+0", "e+")


def format_p(p: Optional[float]) -> str:
    """A p-value as the pages quote it: two significant digits, ``-`` where there is none."""
    return "-" if p is None else format_number(p, 2)


def held(rate: float) -> str:
    """A success rate (0 to 1) as a percentage with one decimal."""
    return f"{100 * rate:.1f} %"


def embed(markdown: str, shift: int = 1) -> str:
    """A generated Markdown file's text placed inside a page: its headings ``shift`` levels down."""
    return re.sub(r"^(#+) ", lambda m: "#" * min(len(m.group(1)) + shift, 6) + " ", markdown.strip(),
                  flags=re.M) + "\n"


def figure(name: str) -> str:
    """An image line for the picture ``name`` of the study's folder, its caption from the file name."""
    caption = Path(name).stem.replace("~", ", ").replace("_", " ")
    return f"![{caption}]({name})"


def bo_ubo_reading(summary: dict, labels: Dict[str, str]) -> List[str]:
    """One sentence per problem of a BO / UBO study's ``summary.json``: who is safer, by how much.

    Args:
        summary: ``{problem: {"bo": figures, "ubo": figures}, "p_values": {problem: {figure: p}}}``
            with figures ``{"mean", "worst", "std", "runs"}``.
        labels: problem name -> display name (``experiment.json``'s ``problems``).
    """
    lines = []
    for problem, label in labels.items():
        if problem not in summary or not {"bo", "ubo"} <= set(summary[problem]):
            continue
        bo, ubo, p = summary[problem]["bo"], summary[problem]["ubo"], summary["p_values"][problem]
        better = [name for name, sign in (("mean", 1), ("worst", 1), ("std", -1))
                  if sign * (ubo[name] - bo[name]) > 0 and (p.get(name) or 1.0) < SIGNIFICANCE]
        parts = [f"{name} {format_number(bo[name])} / {format_number(ubo[name])} (p = {format_p(p.get(name))})"
                 for name in ("mean", "worst", "std")]
        verdict = ("UBO is significantly better on " + ", ".join(better)) if better else \
            "no significant advantage of UBO"
        lines.append(f"- **{label}** ({ubo['runs']} pairs), BO / UBO: {'; '.join(parts)}: {verdict}.")
    return lines


def validation_table(validation: dict, labels: Dict[str, str]) -> List[str]:
    """The lift-and-shake table of a ``validation.json``: success rates of BO's and UBO's answers."""
    lines = ["| problem | held BO | held UBO | UBO − BO (paired Wilcoxon p) | static quality BO / UBO | "
             "r(held, quality) BO / UBO |", "|---|---|---|---|---|---|"]
    for problem, entry in validation["problems"].items():
        base, robust = compared_methods(entry["methods"])
        bo, ubo, pair = entry["methods"][base], entry["methods"][robust], entry["ubo_vs_bo"]
        correlation = " / ".join("n/a" if m["correlation"] is None else f"{m['correlation']:.2f}" for m in (bo, ubo))
        lines.append(f"| {labels.get(problem, problem)} | {held(bo['mean'])} | {held(ubo['mean'])} | "
                     f"{100 * pair['mean_difference']:+.1f} points (p = {format_p(pair['wilcoxon_p'])}) | "
                     f"{bo['static_quality_mean']:.3f} / {ubo['static_quality_mean']:.3f} | {correlation} |")
    trials = sum(m["trials"] for e in validation["problems"].values() for m in e["methods"].values())
    arms = sorted({compared_methods(e["methods"]) for e in validation["problems"].values()} - {("bo", "ubo")})
    named = "".join(f" BO is the arm `{base}`, UBO the arm `{robust}`." for base, robust in arms)
    lines += ["", f"{validation['trials']} noisy lift-and-shake trials per final answer, {trials:,} in all; "
              f"{validation['test']}.{named}"]
    return lines


def robust_optimum_table(optimum: dict, labels: Dict[str, str]) -> List[str]:
    """How close each method's answers come to the facet's robust optimum (``robust_optimum.json``)."""
    lines = ["| problem | robust optimum (grid) | BO's mean, % of it | UBO's mean, % of it |", "|---|---|---|---|"]
    for problem, entry in optimum.items():
        best = entry["robust_optimum_expected"]
        cells = [f"{format_number(entry[m]['final_mean'])} ({100 * entry[m]['final_mean'] / best:.0f} %)"
                 for m in ("bo", "ubo")]
        lines.append(f"| {labels.get(problem, problem)} | {format_number(best)} at {entry['robust_optimum']} | "
                     + " | ".join(cells) + " |")
    resolution = {entry["resolution"] for entry in optimum.values()}
    lines += ["", f"The expected quality under the input noise on a {'/'.join(map(str, sorted(resolution)))}-point "
              "grid per axis of the facet, exact on that grid (`python benchmarks/grasp_robust_optimum.py`)."]
    return lines


def quality_map_table(stats: dict) -> List[str]:
    """The quality maps' summary (``stats.json``): how much of each facet grasps at all."""
    lines = ["| object | facet | max quality | mean quality | grasps with quality > 0 | seconds for the map |",
             "|---|---|---|---|---|---|"]
    for name, entry in stats.items():
        lines.append(f"| {name} | {entry['facet']} | {entry['max']:.3f} | {entry['mean']:.3f} | "
                     f"{100 * entry['fraction_positive']:.0f} % | {entry['seconds_625_grasps']} |")
    return lines


def robust_reading(summary: dict) -> List[str]:
    """The robust study's pooled counts against its reference (the paper's UBO, or plain BO), best net
    wins first."""
    pooled = summary["pooled"]
    reference = pooled["all"]["reference"]
    name = "plain BO" if reference.startswith("bo") else "the paper's UBO"
    rows = sorted(pooled["all"]["methods"].items(), key=lambda kv: kv[1]["losses"] - kv[1]["wins"])
    lines = [f"Against {name} (`{reference}`) on the same initial designs, pooled over every "
             "(problem, run) pair (wins: a lower regret, or a higher mean where no regret is known; two-sided "
             "sign test, not corrected for the many comparisons):", "",
             "| method | all: wins–losses (ties), p | d <= 3 | d >= 4 |", "|---|---|---|---|"]
    splits = [key for key in pooled if key != "all"]
    for method, entry in rows:
        cells = []
        for key in ["all", *splits]:
            counts = pooled[key]["methods"].get(method)
            if counts is None or not counts["pairs"]:
                cells.append("—")
                continue
            ties = f" ({counts['ties']})" if counts["ties"] else ""
            cells.append(f"{counts['wins']}–{counts['losses']}{ties}, {format_p(counts['p_sign'])}")
        lines.append(f"| {method} | " + " | ".join(cells[:3]) + " |")
    return lines


def head_to_head_by_problem(summary: dict, pairs: List[str]) -> List[str]:
    """Per problem, each ``"method vs against"`` of ``pairs`` (those in the summary): wins–losses and
    the two-sided Wilcoxon p on the pairs."""
    found = {pair: summary["head_to_head"]["all"][pair] for pair in pairs if pair in summary["head_to_head"]["all"]}
    if not found:
        return []
    lines = ["| problem | " + " | ".join(f"{pair}: wins–losses, p" for pair in found) + " |",
             "|---|" + "---|" * len(found)]
    for problem, data in summary["problems"].items():
        cells = []
        for entry in found.values():
            own = entry["by_problem"].get(problem)
            cells.append("—" if own is None else f"{own['wins']}–{own['losses']}, {format_p(own['p'])}")
        lines.append(f"| {problem.partition('~')[0]} (d = {data['dim']}) | " + " | ".join(cells) + " |")
    return lines


def pilot_counts(summary: dict, method: str, reference: str = "bo") -> tuple:
    """Wins, losses and the two-sided sign-test p of ``method``'s final regrets against ``reference``'s,
    seed by seed over every problem of a boundary pilot (ties left out)."""
    from scipy.stats import binomtest

    wins = losses = 0
    for methods in summary.values():
        if method in methods and reference in methods:
            for mine, theirs in zip(methods[method]["final_regrets"], methods[reference]["final_regrets"]):
                wins, losses = wins + (mine < theirs), losses + (mine > theirs)
    p = binomtest(wins, wins + losses).pvalue if wins + losses else None
    return wins, losses, p


def pilot_table(pilot: dict) -> List[str]:
    """The boundary pilot's final regret per problem and method: median (mean), wins–losses against plain BO."""
    summary = pilot["summary"]
    methods = list(dict.fromkeys(m for entry in summary.values() for m in entry))
    lines = ["| problem | " + " | ".join(methods) + " |", "|---|" + "---|" * len(methods)]
    for problem, entry in summary.items():
        cells = []
        for method in methods:
            regrets = entry.get(method, {}).get("final_regrets")
            cells.append("-" if not regrets else
                         f"{format_number(statistics.median(regrets), 2)} ({format_number(statistics.mean(regrets), 2)})")
        lines.append(f"| {problem}, median (mean) | " + " | ".join(cells) + " |")
    counts = [pilot_counts(summary, m) if m != "bo" else None for m in methods]
    lines.append("| wins–losses against bo (sign test p) | " + " | ".join(
        "-" if c is None else f"{c[0]}–{c[1]} (p = {format_p(c[2])})" for c in counts) + " |")
    seconds = [[entry[m]["seconds_per_iteration"] for entry in summary.values() if m in entry] for m in methods]
    lines.append("| seconds per iteration | " + " | ".join(" / ".join(f"{s:.2f}" for s in row) for row in seconds)
                 + " |")
    return lines


def rescore_table(rescored: dict) -> List[str]:
    """Plain BO's committed answers scored exactly under both boundary models: median regret per problem."""
    lines = ["| problem | method | runs | median regret, extend | median regret, reset |", "|---|---|---|---|---|"]
    for problem, methods in rescored["problems"].items():
        for method, entry in methods.items():
            lines.append(f"| {problem} | {method} | {entry['runs']} | {format_number(entry['median_regret'], 3)} | "
                         f"{format_number(entry['median_regret_reset'], 3)} |")
    return lines


def refit_floor_table(refit: dict) -> List[str]:
    """A run's last model refitted with and without the lengthscale floor on the same data: how many fits
    go below the noise, and the answer's median regret each way."""
    lines = ["| problem | method | runs | fits below the noise, as run | median (worst) regret: as run / refitted / "
             "with the floor | best observation |", "|---|---|---|---|---|---|"]
    for problem, methods in refit["problems"].items():
        for method, entry in methods.items():
            below = sum(min(r["lengthscales_as_run"]) < entry["input_noise_std"] for r in entry["per_run"])
            best = statistics.median(r["best_observation_regret"] for r in entry["per_run"])
            regrets = " / ".join(f"{format_number(entry[f'median_regret_{k}'], 2)} "
                                 f"({format_number(max(r[f'regret_{k}'] for r in entry['per_run']), 2)})"
                                 for k in ("as_run", "refit", "floor"))
            lines.append(f"| {problem} | {method} | {entry['runs']} | {below} | {regrets} | {format_number(best, 2)} |")
    return lines

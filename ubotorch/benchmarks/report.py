"""The suite's tables (Markdown, also what it prints) and its report."""
from __future__ import annotations

from typing import Any, Dict, List, Optional

from .iteration import METHODS

__all__ = ["render_markdown", "render_tables", "HEADLINE_KEYS"]

#: The summary's headline keys, in the report's order.
HEADLINE_KEYS = (
    "iteration_ratio_vs_botorch_input_perturbation",
    "iteration_ratio_vs_botorch_logei",
    "iteration_ratio_vs_botorch_input_perturbation_d6",
    "iteration_ratio_vs_botorch_logei_d6",
    "iteration_ratio_mcmc_vs_botorch_input_perturbation",
    "iteration_ratio_mcmc_vs_botorch_input_perturbation_d6",
    "iteration_ratio_mcmc_burn_in_100_vs_botorch_input_perturbation",
    "iteration_ratio_default_vs_botorch_input_perturbation_32_d6",
    "grasps_per_second",
    "synthetic_reproduction_minutes",
    "grasp_reproduction_minutes",
)


def _ms(seconds: Optional[float]) -> str:
    return "skipped" if seconds is None else f"{1e3 * seconds:.0f}" if seconds >= 0.01 else f"{1e3 * seconds:.2f}"


def _x(value: Optional[float]) -> str:
    return "-" if value is None else f"{value:.2f}x"


def _table(header: List[str], rows: List[List[str]]) -> str:
    lines = ["| " + " | ".join(header) + " |", "|" + "|".join("---:" for _ in header) + "|"]
    return "\n".join(lines + ["| " + " | ".join(row) + " |" for row in rows])


def _iteration_table(summary: Dict[str, Any]) -> str:
    header = ["d", "n"] + [f"{m} (ms)" for m in METHODS] + ["MAP / LogEI", "MAP / IP(2d+1)", "MCMC / IP(2d+1)",
                                                           "MCMC-100 / IP(2d+1)", "default / IP(32)"]
    rows = [[str(r["d"]), str(r["n"])] + [_ms(r.get(m)) for m in METHODS]
            + [_x(r.get("ubo-map/botorch-logei")), _x(r.get("ubo-map/botorch-ip-2d+1")),
               _x(r.get("ubo-mcmc/botorch-ip-2d+1")), _x(r.get("ubo-mcmc-100/botorch-ip-2d+1")),
               _x(r.get("ubo-default/botorch-ip-32"))]
            for r in summary["iterations"]]
    return _table(header, rows)


def _cost_table(summary: Dict[str, Any]) -> str:
    rows = summary["uei_over_ei_rows"]
    candidates = sorted({r["candidates"] for r in rows})
    header = ["d", "P = 2d+1"] + [f"b = {b}" for b in candidates]
    body = []
    for d in sorted({r["d"] for r in rows}):
        mine = {r["candidates"]: r for r in rows if r["d"] == d}
        body.append([str(d), str(next(iter(mine.values()))["points"])]
                    + [_x(mine[b]["ratio"]) if b in mine else "-" for b in candidates])
    return _table(header, body)


def _grasp_table(grasp: Dict[str, Any]) -> str:
    rows = [[name, f"{grasp['split_ms'][name]:.2f}", f"{100 * grasp['split_share'][name]:.1f} %"]
            for name in grasp["split_ms"]]
    return (f"{grasp['grasps_per_second']:.1f} grasps/s on one core ({grasp['ms_per_grasp']:.2f} ms each; "
            f"{grasp['object']}, {grasp['count']} random poses: {grasp['collided']} collide at the approach, "
            f"{grasp['scored']} scored)\n\n" + _table(["stage", "ms / grasp", "share"], rows))


def render_tables(summary: Dict[str, Any]) -> str:
    """The suite's tables as Markdown (also printed by the command line)."""
    parts = []
    if "iterations" in summary:
        parts.append("One BO iteration, median ms (ratios: ubotorch / BoTorch, same process)\n\n"
                     + _iteration_table(summary))
    if "uei_over_ei_rows" in summary:
        parts.append("UEI / EI cost, forward + backward, by candidates b (P = points per candidate)\n\n"
                     + _cost_table(summary))
    if summary.get("grasp"):
        parts.append(_grasp_table(summary["grasp"]))
    if "reproductions" in summary:
        rows = [[study, "-" if e is None else f"{e['minutes']:.1f}", "-" if e is None else str(e["workers"]),
                 "-" if e is None else str(e["runs"]), "not found" if e is None else e["source"]]
                for study, e in summary["reproductions"].items()]
        parts.append("Committed reproductions\n\n" + _table(["study", "minutes", "workers", "runs", "source"], rows))
    return "\n\n".join(parts)


def render_markdown(summary: Dict[str, Any]) -> str:
    """The report: machine, notes, headline ratios and the tables."""
    machine = summary["machine"]
    lines = [
        f"# ubotorch benchmarks ({summary['size']})",
        "",
        f"Machine: {machine['cpu']}, {machine['cores']} cores ({machine['usable_cores']} usable), "
        f"{machine['platform']}; Python {machine['python']}, torch {machine['torch']}, NumPy {machine['numpy']}, "
        f"SciPy {machine['scipy']}, BoTorch {machine['botorch'] or 'not installed'}, ubotorch {machine['ubotorch']}.",
        "",
        *[f"- {note}" for note in summary["notes"]],
        "",
        "## Headline",
        "",
        _table(["key", "value"], [[key, "-" if summary.get(key) is None else f"{summary[key]:.3g}"]
                                  for key in HEADLINE_KEYS if key in summary]),
        "",
        render_tables(summary),
        "",
        f"Benchmark wall time: {summary['benchmark_seconds']:.0f} s.",
        "",
    ]
    return "\n".join(lines)

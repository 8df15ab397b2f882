"""The benchmark suite: sizes, one run of every part, and the summary it writes.

Every ratio in the summary is measured in one process, its two sides taking turns, so it holds
on another machine better than any absolute time does. BoTorch's parts are skipped (their keys
are null, with a note) when BoTorch is not installed; the grasp part is skipped without the
simulator; the reproduction times are read from ``results/`` when it is there.
"""
from __future__ import annotations

import dataclasses
import json
import os
import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

from .iteration import METHODS, IterationSettings, ratio, time_iterations

__all__ = ["SIZES", "Size", "run_suite", "summarise_iterations"]


@dataclasses.dataclass(frozen=True)
class Size:
    """How much of the suite runs.

    Attributes:
        name: "tiny" (CI: proves the code runs), "quick" or "full".
        grid: the (d, n) cells of the iteration benchmark.
        headline_n: the n of the headline ratios (100 in the quick and full sizes).
        repeats: timed iterations per contender and cell (median).
        settings: shared settings of the contenders.
        cost_dims, cost_candidates, cost_n, cost_repeats: the UEI / EI cost table.
        grasp_count: random poses of the grasp benchmark.
        lift_count: lift-and-shake trials per engine.
    """

    name: str
    grid: Tuple[Tuple[int, int], ...]
    headline_n: int
    repeats: int
    settings: IterationSettings
    cost_dims: Tuple[int, ...]
    cost_candidates: Tuple[int, ...]
    cost_n: int
    cost_repeats: int
    grasp_count: int
    lift_count: int = 5


SIZES: Dict[str, Size] = {
    "tiny": Size("tiny", ((2, 8), (6, 8)), 8, 1,
                 IterationSettings(num_restarts=2, raw_samples=32, mc_samples=16, num_samples=2, burn_in=3),
                 (2,), (1, 16), 8, 1, 3, 1),
    "quick": Size("quick", ((2, 100), (6, 100)), 100, 5, IterationSettings(), (2, 6), (1, 16, 256, 1024), 100, 3,
                  100),
    "full": Size("full", tuple((d, n) for d in (1, 2, 6) for n in (20, 100, 300)), 100, 5, IterationSettings(),
                 (2, 6), (1, 4, 16, 64, 256, 1024), 100, 5, 400),
}


def summarise_iterations(rows: Sequence[Dict[str, Any]], headline_n: int) -> Dict[str, Optional[float]]:
    """The headline ratios from the grid's rows (None where a side is missing).

    Args:
        rows: dicts with d, n and one seconds entry per method (None when skipped).
        headline_n: the n of the headline.
    """
    def at(d: int) -> Dict[str, Any]:
        return next((r for r in rows if r["d"] == d and r["n"] == headline_n), {})

    def r(row: Dict[str, Any], top: str, bottom: str) -> Optional[float]:
        value = ratio(row.get(top), row.get(bottom))
        return None if value != value else value  # NaN -> None (JSON null)

    d2, d6 = at(2), at(6)
    return {
        "iteration_ratio_vs_botorch_input_perturbation": r(d2, "ubo-map", "botorch-ip-2d+1"),
        "iteration_ratio_vs_botorch_logei": r(d2, "ubo-map", "botorch-logei"),
        "iteration_ratio_vs_botorch_input_perturbation_d6": r(d6, "ubo-map", "botorch-ip-2d+1"),
        "iteration_ratio_vs_botorch_logei_d6": r(d6, "ubo-map", "botorch-logei"),
        "iteration_ratio_mcmc_vs_botorch_input_perturbation": r(d2, "ubo-mcmc", "botorch-ip-2d+1"),
        "iteration_ratio_mcmc_vs_botorch_input_perturbation_d6": r(d6, "ubo-mcmc", "botorch-ip-2d+1"),
        "iteration_ratio_mcmc_burn_in_100_vs_botorch_input_perturbation": r(d2, "ubo-mcmc-100", "botorch-ip-2d+1"),
        "iteration_ratio_default_vs_botorch_input_perturbation_32_d6": r(d6, "ubo-default", "botorch-ip-32"),
    }


def _iteration_part(size: Size, botorch: bool, log: Callable[[str], None]) -> List[Dict[str, Any]]:
    methods = [m for m in METHODS if botorch or not m.startswith("botorch")]
    rows = []
    for d, n in size.grid:
        seconds = time_iterations(d, n, methods, size.repeats, size.settings, log=log)
        row = {"d": d, "n": n, **{m: seconds.get(m) for m in METHODS}}
        for top, bottom in (("ubo-map", "botorch-logei"), ("ubo-map", "botorch-ip-2d+1"),
                            ("ubo-mcmc", "botorch-ip-2d+1"), ("ubo-mcmc-100", "botorch-ip-2d+1"),
                            ("ubo-map", "botorch-ip-32"),
                            ("ubo-mcmc", "botorch-ip-32"), ("ubo-default", "botorch-ip-32")):
            value = ratio(row[top], row[bottom])
            row[f"{top}/{bottom}"] = None if value != value else value
        rows.append(row)
        log("  " + ", ".join(f"{m} {1e3 * s:.0f} ms" for m, s in seconds.items()))
    return rows


def _cost_part(size: Size, log: Callable[[str], None]) -> Tuple[List[Dict[str, Any]], Dict[str, Any]]:
    from .acquisition_cost import acquisition_costs

    log("UEI / EI cost (forward + backward)")
    rows = acquisition_costs(size.cost_dims, size.cost_candidates, n=size.cost_n, repeats=size.cost_repeats,
                             min_seconds=0.0 if size.name == "tiny" else 0.02)
    by_d: Dict[str, Any] = {}
    for row in rows:
        entry = by_d.setdefault(str(row["d"]), {"points": row["points"], "by_candidates": {}})
        entry["by_candidates"][str(row["candidates"])] = row["ratio"]
    return rows, by_d


def _simulator_part(name: str, title: str, run: Callable[[], Dict[str, Any]],
                    log: Callable[[str], None]) -> Tuple[Optional[Dict[str, Any]], Optional[str]]:
    """``run()``'s figures, or a note that the ``name`` benchmark was skipped where the simulator does not import."""
    log(f"{title} (one core)")
    try:
        return run(), None
    except ImportError as error:
        return None, f"{name} benchmark skipped: the simulator is not importable ({error})"


def run_suite(size: Union[str, Size], out: Union[str, os.PathLike], results: Union[str, os.PathLike] = "results",
              log: Callable[[str], None] = print, parts: Sequence[str] = ("iteration", "cost", "grasp",
                                                                          "lift", "reproduction")) -> Dict[str, Any]:
    """Run the suite on one thread, print its tables, write ``report.md`` and ``summary.json``.

    Args:
        size: a name in :data:`SIZES` or a :class:`Size`.
        out: folder for the report and the summary (created).
        results: folder of the committed reproductions (``synthetic/`` and ``grasp/`` under it).
        log: where progress and the tables go.
        parts: which parts run (all by default).

    Returns:
        The summary (also in ``out/summary.json``).
    """
    from .machine import botorch_version, machine_info
    from .report import render_markdown, render_tables
    from .reproduction import reproduction_minutes
    from .timing import single_thread

    size = SIZES[size] if isinstance(size, str) else size
    unknown = sorted(set(parts) - {"iteration", "cost", "grasp", "lift", "reproduction"})
    if unknown:
        raise ValueError(f"unknown parts {unknown}; the parts are iteration, cost, grasp, lift, reproduction")
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    botorch = botorch_version() is not None
    notes = [f"size {size.name!r}: grid {list(size.grid)}, median of {size.repeats} timed iteration(s) per cell"
             + ("" if size.name == "full" else " (a subset of the full grid d in {1, 2, 6} x n in {20, 100, 300})"),
             "one thread (torch and BLAS); ubotorch keeps its GP between iterations (MAP warm start plus random "
             "restarts, slice sampling continues its chain) while BoTorch fits a fresh SingleTaskGP at every "
             "iteration: each library's own loop",
             "the contenders take turns from the same n points, one point added per iteration; an iteration's time "
             "varies with its optimisers' step counts, so the ratios of a short run move by tens of percent"]
    if not botorch:
        notes.append("BoTorch parts skipped: botorch is not installed (pip install 'ubotorch[botorch]')")
    start = time.perf_counter()
    summary: Dict[str, Any] = {"size": size.name, "settings": dataclasses.asdict(size.settings), "notes": notes}
    with single_thread():
        summary["machine"] = machine_info()
        if "iteration" in parts:
            contenders = [m for m in METHODS if botorch or m.startswith("ubo")]
            log(f"one BO iteration ({size.name}): {', '.join(contenders)}")
            rows = _iteration_part(size, botorch, log)
            summary["iterations"] = rows
            summary.update(summarise_iterations(rows, size.headline_n))
        if "cost" in parts:
            summary["uei_over_ei_rows"], summary["uei_over_ei_cost"] = _cost_part(size, log)
        if "grasp" in parts:
            from .grasp import grasp_speed

            grasp, note = _simulator_part("grasp", "grasps per second",
                                          lambda: grasp_speed("bottle", size.grasp_count, log=log), log)
            summary["grasp"] = grasp
            summary["grasps_per_second"] = None if grasp is None else grasp["grasps_per_second"]
            if grasp is not None:  # the hold margin against Ferrari-Canny, same poses, in turns
                from .hold_margin import hold_margin_speed

                summary["hold_margin"] = hold_margin_speed("bottle", size.grasp_count, 1 if size.name == "tiny" else 3,
                                                           log=log)
                summary["hold_margin_ratio_vs_ferrari_canny"] = summary["hold_margin"]["ratio_vs_ferrari_canny"]
            if note:
                notes.append(note)
        if "lift" in parts:
            from .lift_and_shake import lift_and_shake_speed

            lift, note = _simulator_part("lift-and-shake", "lift-and-shake trials",
                                         lambda: lift_and_shake_speed("glass", size.lift_count, log=log), log)
            summary["lift_and_shake"] = lift
            if note:
                notes.append(note)
    if "reproduction" in parts:
        reproductions = {study: reproduction_minutes(Path(results) / study) for study in ("synthetic", "grasp")}
        summary["reproductions"] = reproductions
        for study, entry in reproductions.items():
            summary[f"{study}_reproduction_minutes"] = None if entry is None else entry["minutes"]
            if entry is None:
                notes.append(f"{study} reproduction time: no {Path(results) / study / 'experiment.json'}")
    summary["benchmark_seconds"] = time.perf_counter() - start
    log(render_tables(summary))
    (out / "report.md").write_text(render_markdown(summary))
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    log(f"wrote {out / 'report.md'} and {out / 'summary.json'}")
    return summary

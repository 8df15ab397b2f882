"""Does a static grasp metric predict holding? (``ubotorch validate metrics``)

Per object, ``grasps`` grasps are drawn uniformly over the object's default facet (seeded by the
object's name, one draw at a time; approach collisions and poses where fewer than two contacts
form are redrawn, so every grasp touches, and a larger ``grasps`` extends the same sequence). Each is scored statically by every metric at its nominal pose (the hold margin,
Ferrari–Canny's ε, the Simox volume, force closure) and lifted and shaken ``trials`` times under
the input noise σₓ (``ubotorch.experiments.validation.trials.run_trials``). Per object and
metric the summary gives Spearman's ρ between the metric and the held rate, and the AUROC of the
metric for "held in at least half of the trials" (None where no grasp, or every grasp, holds).

Each object's grasps go to ``metrics/<object>.jsonl`` as they finish (a header, then a line per
grasp); a rerun keeps the grasps there and refuses a file of other settings. ``metrics.json``
is the summary, written atomically from the files.
"""
from __future__ import annotations

import json
import os
from concurrent.futures import ProcessPoolExecutor
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence

import numpy as np

from ubotorch.loop.records import JsonLines, write_atomically

__all__ = ["METRIC_NAMES", "OBJECTS", "auroc", "metric_check", "metric_summary", "score_metrics"]

#: The objects of the check: light (<= 150 g) first, then the heavy ones.
OBJECTS = ("glass", "mug", "bunny", "carton", "bottle", "drill")
#: The static metrics compared, as recorded per grasp.
METRIC_NAMES = ("hold_margin", "ferrari_canny", "simox_volume", "force_closure")
#: A grasp counts as holding when held in at least this share of its trials.
HOLDS = 0.5


class MetricCheckInputError(ValueError):
    """An object file that holds a check of other settings."""


def auroc(scores: Sequence[float], positive: Sequence[bool]) -> Optional[float]:
    """``P(s⁺ > s⁻) + P(s⁺ = s⁻) / 2`` over the positive and negative scores (Mann–Whitney U / n⁺n⁻); None if a class is empty."""
    from scipy import stats

    scores, positive = np.asarray(scores, dtype=float), np.asarray(positive, dtype=bool)
    if positive.all() or not positive.any():
        return None
    u = stats.mannwhitneyu(scores[positive], scores[~positive], alternative="two-sided").statistic
    return float(u / (positive.sum() * (~positive).sum()))


def _spearman(scores: Sequence[float], rate: Sequence[float]) -> Optional[float]:
    from scipy import stats

    scores, rate = np.asarray(scores, dtype=float), np.asarray(rate, dtype=float)
    if len(scores) < 3 or np.ptp(scores) == 0 or np.ptp(rate) == 0:
        return None
    return float(stats.spearmanr(scores, rate).statistic)


def score_metrics(simulator, scorer, result) -> Dict[str, float]:
    """Every static metric of ``result`` (a ``GraspResult`` of a Simox-metric simulator)."""
    contacts = result.contacts
    margin = 0.0
    if len(contacts) >= 2 and not result.collided_at_approach:
        margin = float(scorer.score(result, simulator.link_pose(result.hand_pose)).quality)
    return {"hold_margin": margin, "ferrari_canny": float(result.epsilon), "simox_volume": float(result.volume),
            "force_closure": float(bool(result.force_closure))}


def _header(name: str, trials: int, noise: float, seed: int, protocol) -> Dict[str, Any]:
    return {"type": "header", "object": name, "trials": int(trials), "noise": float(noise), "seed": int(seed),
            "protocol": protocol.to_dict(), "facet": "the object's default placement",
            "draws": "uniform, redrawn on an approach collision or below 2 contacts"}


def _check_object(name: str, grasps: int, trials: int, noise: float, seed: int, folder: str, protocol,
                  cache_dir: Optional[str]) -> str:
    """Run (or continue) one object's grasps into ``folder/<name>.jsonl``; returns ``name``."""
    from simulators import DynamicGraspValidator, HoldMarginScorer, PyBulletGraspSimulator

    from ubotorch.experiments.validation.validate import run_trials
    from ubotorch.loop.seeding import derive_seed

    log = JsonLines(Path(folder) / f"{name}.jsonl")
    lines = log.read_raw(repair=True)
    header = _header(name, trials, noise, seed, protocol)
    if lines and lines[0] != header:
        raise MetricCheckInputError(f"{log.path} holds a check of other settings: remove it or write elsewhere")
    if not lines:
        log.path.parent.mkdir(parents=True, exist_ok=True)
        log.append(header)
    done = len([line for line in lines if line.get("type") == "grasp"])
    if done >= grasps:
        return name
    simulator = PyBulletGraspSimulator(name)
    validator = DynamicGraspValidator(simulator, protocol, cache_dir)
    scorer = HoldMarginScorer(simulator.hand, simulator.mesh)
    rng = np.random.default_rng(derive_seed("metric-check", name, seed))
    try:
        index = 0
        while index < grasps:
            params = rng.uniform(size=simulator.dims)
            result = simulator.grasp(params)
            if result.collided_at_approach or result.num_contacts < 2:
                continue  # not a grasp: every metric is 0 and it drops, which would flatter them all
            if index >= done:
                records = run_trials(validator, params.tolist(), noise, trials, derive_seed("metric-check", name, index))
                held = [bool(r["held"]) for r in records]
                # A trial that never closed on the object (an approach collision, a failed simulation) has no slip.
                slips = [r["displacement"] for r in records if r["displacement"] is not None]
                log.append({"type": "grasp", "index": index, "params": params.tolist(),
                            "metrics": score_metrics(simulator, scorer, result), "held": int(sum(held)),
                            "trials": len(held), "slip_median_m": float(np.median(slips)) if slips else None,
                            "unsimulated": len(held) - len(slips),
                            "failed": sum(r.get("error") is not None for r in records)})
            index += 1
    finally:
        validator.close()
        simulator.close()
    return name


def metric_summary(folder: os.PathLike, objects: Sequence[str] = OBJECTS) -> Dict[str, Any]:
    """The per-object ρ and AUROC of every metric, from the object files under ``folder``."""
    summary: Dict[str, Any] = {"metrics": list(METRIC_NAMES), "holds_if_held_share_at_least": HOLDS, "objects": {}}
    for name in objects:
        lines = JsonLines(Path(folder) / f"{name}.jsonl").read_raw()
        rows = [line for line in lines if line.get("type") == "grasp"]
        if not rows:
            continue
        rate = np.array([r["held"] / r["trials"] for r in rows])
        holds = rate >= HOLDS
        summary["objects"][name] = {
            "grasps": len(rows), "trials_per_grasp": lines[0]["trials"], "noise": lines[0]["noise"],
            "holding": int(holds.sum()), "mean_held_rate": float(rate.mean()),
            "spearman": {m: _spearman([r["metrics"][m] for r in rows], rate) for m in METRIC_NAMES},
            "auroc": {m: auroc([r["metrics"][m] for r in rows], holds) for m in METRIC_NAMES}}
    return summary


def metric_check(out: os.PathLike, grasps: int = 60, trials: int = 20, noise: float = 0.03, seed: int = 0,
                 objects: Sequence[str] = OBJECTS, workers: int = 1, protocol=None,
                 cache_dir: Optional[os.PathLike] = None) -> Dict[str, Any]:
    """Run the check into ``out`` (``metrics/<object>.jsonl``, ``metrics.json``, a figure per object).

    The summary and the figures cover every object with a file under ``out``, also those not in
    ``objects``.

    Raises:
        ValueError: an unknown object, ``grasps`` or ``trials`` below 1, or a negative ``noise``.
        MetricCheckInputError: an object file of other settings (nothing is run then).
    """
    from simulators import LiftAndShake

    unknown = [name for name in objects if name not in OBJECTS]
    if unknown or grasps < 1 or trials < 1 or not noise >= 0:
        raise ValueError(f"objects must be among {', '.join(OBJECTS)} (got {list(objects)}), grasps and trials "
                         f">= 1 (got {grasps}, {trials}) and noise >= 0 (got {noise})")
    protocol = LiftAndShake() if protocol is None else protocol
    folder = Path(out) / "metrics"
    for name in objects:  # refuse before running anything
        lines = JsonLines(folder / f"{name}.jsonl").read_raw()
        if lines and lines[0] != _header(name, trials, noise, seed, protocol):
            raise MetricCheckInputError(f"{folder / name}.jsonl holds a check of other settings: remove it or "
                                        "write elsewhere")
    jobs = [(name, grasps, trials, noise, seed, str(folder), protocol, None if cache_dir is None else str(cache_dir))
            for name in objects]
    if workers > 1:
        with ProcessPoolExecutor(max_workers=workers) as pool:
            list(pool.map(_check_object, *zip(*jobs)))
    else:
        for job in jobs:
            _check_object(*job)
    # Every object with a file, not only those run now: a rerun of one object keeps the others' figures.
    summary = metric_summary(folder)
    write_atomically(Path(out) / "metrics.json", json.dumps(summary, indent=1) + "\n")
    _figures(folder, Path(out), summary)
    return summary


def _figures(folder: Path, out: Path, summary: Dict[str, Any]) -> List[Path]:
    """``metrics_<object>.png``: each metric against the held rate, one panel per metric."""
    from matplotlib.figure import Figure

    written = []
    for name, entry in summary["objects"].items():
        rows = [line for line in JsonLines(folder / f"{name}.jsonl").read_raw() if line.get("type") == "grasp"]
        rate = [r["held"] / r["trials"] for r in rows]
        figure = Figure(figsize=(12, 3.2), layout="constrained")
        for k, metric in enumerate(METRIC_NAMES):
            ax = figure.add_subplot(1, len(METRIC_NAMES), k + 1)
            ax.scatter([r["metrics"][metric] for r in rows], rate, s=12, alpha=0.6)
            rho, area = entry["spearman"][metric], entry["auroc"][metric]
            ax.set_title(f"{metric.replace('_', ' ')}: ρ {'n/a' if rho is None else format(rho, '.2f')}, "
                         f"AUROC {'n/a' if area is None else format(area, '.2f')}", fontsize=9)
            ax.set_xlabel(metric.replace("_", " "))
            ax.set_ylabel("held rate" if k == 0 else "")
            ax.set_ylim(-0.05, 1.05)
        figure.suptitle(f"{name}: {entry['grasps']} grasps, {entry['trials_per_grasp']} noisy lift-and-shake trials each")
        path = out / f"metrics_{name}.png"
        write_atomically(path, lambda tmp: figure.savefig(tmp, dpi=90, format="png"))
        written.append(path)
    return written

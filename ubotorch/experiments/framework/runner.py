"""Problem-agnostic experiment runner: many BO / UBO runs, each resumable, locally or on Ray.

:func:`run_one` (``framework/run.py``) executes one
:class:`~ubotorch.experiments.framework.spec.RunSpec` (writing its files as it goes, see
:mod:`ubotorch.experiments.framework.runs`) and :func:`run_all` spreads many over a process pool
or a Ray cluster (``framework/pool.py``). A killed run resumes from its files without losing an
evaluation; a failing run records its error and never takes the others down.
"""
from __future__ import annotations

import logging
import time
from pathlib import Path
from typing import Any, Dict, List, Optional, Sequence, Union

import torch
from tqdm.auto import tqdm

from .pool import run_pool, run_ray
from .run import RunInProgressError, run_one, run_safely
from .runs import library_versions, update_experiment
from .spec import RunSpec, load_problem

__all__ = ["RunInProgressError", "run_one", "run_all"]  # run_one, RunInProgressError: from .run

logger = logging.getLogger(__name__)


def _label(spec: RunSpec) -> str:
    # A problem that cannot be built fails its own runs (recorded by run_one), not the whole set.
    try:
        return load_problem(spec.factory, spec.problem).label or spec.problem
    except Exception:  # noqa: BLE001
        return spec.problem


def run_all(
    specs: Sequence[RunSpec],
    out_dir: Union[str, Path],
    workers: int = 2,
    ray_address: Optional[str] = None,
    progress: bool = True,
) -> List[Dict[str, Any]]:
    """Run every spec (skipping finished ones, resuming unfinished ones), saving results as they come.

    Args:
        specs: the runs.
        out_dir: experiment folder (created).
        workers: local worker processes; ``<= 1`` runs in this process, one run after another.
        ray_address: send each run to Ray as a task instead: an address, ``"auto"`` for the
            cluster this machine belongs to, or ``"local"`` for a private ``ray.init(num_cpus=
            workers)``; an already initialised Ray is used as it is. Needs ``ubotorch[ray]``.
        progress: show tqdm bars for runs and evaluations.

    Returns:
        One outcome per spec, in order: its ``done`` record with ``status`` ``"done"`` or
        ``"skipped"``, or ``{"status": "failed", "error": ...}``.
    """
    out_dir = Path(out_dir)
    (out_dir / "runs").mkdir(parents=True, exist_ok=True)
    specs = list(specs)
    if len({s.stem for s in specs}) != len(specs):
        raise ValueError("specs must be distinct (problem, method, run) triples")
    update_experiment(out_dir, {s.problem: _label(s) for s in specs})

    outcomes: Dict[str, Dict[str, Any]] = {}
    started, libraries = time.time(), library_versions()
    run_bar = tqdm(total=len(specs), desc="runs", unit="run", disable=not progress, position=0)
    total = sum(s.evaluations for s in specs)
    eval_bar = tqdm(total=total, desc="evaluations", unit="eval", disable=not progress, position=1)

    def record_session(ended: bool) -> None:
        statuses = [o["status"] for o in outcomes.values()]
        session = {
            "started": started,
            "wall_seconds": time.time() - started,
            "workers": workers,
            "backend": "ray" if ray_address is not None else ("pool" if workers > 1 else "serial"),
            "ended": ended,  # False while running, and for ever if the invocation was killed
            "libraries": libraries,
            **{status: statuses.count(status) for status in ("done", "skipped", "failed")},
        }
        update_experiment(out_dir, {}, session)

    def on_outcome(spec: RunSpec, outcome: Dict[str, Any]) -> None:
        outcomes[spec.stem] = outcome
        run_bar.update(1)
        if outcome["status"] != "skipped":
            record_session(ended=False)
        if outcome["status"] == "failed":
            message = f"{spec.stem} failed: {outcome.get('error')}"
            logger.error(message)
            tqdm.write(message)
        elif ray_address is not None:  # local runs report every evaluation as it happens
            eval_bar.update(outcome["evaluations"])

    try:
        if ray_address is not None:
            run_ray(specs, out_dir, workers, ray_address, on_outcome)
        elif workers <= 1:
            # One thread, as in a pool worker, so that a run gives the same numbers either way.
            threads = torch.get_num_threads()
            torch.set_num_threads(1)
            try:
                for spec in specs:
                    on_outcome(spec, run_safely(spec, str(out_dir), eval_bar.update))
            finally:
                torch.set_num_threads(threads)
        else:
            run_pool(specs, out_dir, workers, on_outcome, eval_bar.update)
    finally:
        run_bar.close()
        eval_bar.close()
        record_session(ended=True)
    return [outcomes[s.stem] for s in specs]

"""The lift-and-shake trials of a reproduction's final answers, in one process or a pool of them.

``validation.validate.validate_runs`` hands the answers here. Each answer's trials go to its own
file (``validation/<problem>-<method>-<run>.jsonl``, resumable), so answers can be validated in
any order and by any process: with ``workers > 1`` each problem's answers are split into chunks
of :data:`CHUNK` that worker processes take in turn, each building its own validator. The trials
of an answer are the same either way (their seeds are the answer's, not the process's).
"""
from __future__ import annotations

import os
from concurrent.futures import ProcessPoolExecutor, as_completed
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple

from ubotorch.loop.seeding import derive_seed

__all__ = ["CHUNK", "answer_trials"]

#: Answers per task of a worker process: a validator is built once per task.
CHUNK = 8
Answer = Tuple[str, str, int, Dict[str, Any], List[float]]  # problem, method, run, spec, x


def _chunk_trials(answers: Sequence[Answer], trials: int, noise: Optional[float], seed: int, out: str, protocol,
                  cache_dir: Optional[str], engine: str, tick: Optional[Callable[[], None]] = None) -> Dict[str, Any]:
    """``{"records": {problem: {method: {run: trial records}}}, "objects", "noises", "skipped"}`` of ``answers``."""
    from simulators import make_validator

    from ubotorch.experiments.framework.spec import load_problem, method_preset

    from .physical_trials import of_problem
    from .trials import run_trials

    validators: Dict[str, Any] = {}
    perturbations: Dict[str, Any] = {}
    found: Dict[str, Any] = {"records": {}, "objects": {}, "noises": {}, "skipped": {}}
    try:
        for problem, method, run, spec, x in answers:
            if problem not in validators:
                loaded = load_problem(spec["factory"], problem)
                simulator = getattr(loaded.objective, "simulator", None)
                validators[problem] = (None if simulator is None
                                       else make_validator(engine, simulator, protocol, cache_dir))
                pose_noise = getattr(loaded, "pose_noise", None)
                perturbations[problem] = (None if simulator is None or pose_noise is None
                                          else of_problem(simulator, pose_noise))
            validator, perturbation = validators[problem], perturbations[problem]
            if validator is None:
                found["skipped"][problem] = "not a grasp problem"
                continue
            found["objects"][problem] = validator.simulator.object_name
            if perturbation is not None:
                found["noises"][problem] = perturbation.noise
            sigma = float(spec["input_noise_std"] if noise is None else noise)
            key = derive_seed("validate", spec.get("seed_problem") or problem, run, spec.get("base_seed", 0), seed)
            path = Path(out) / "validation" / f"{problem}-{method}-{run:03d}.jsonl"
            # The noise lands where the run's boundary model says (the paper's presets: "reset").
            boundary = (spec.get("loop_options") or {}).get("boundary") or method_preset(method).boundary
            found["records"].setdefault(problem, {}).setdefault(method, {})[run] = run_trials(
                validator, x, sigma if perturbation is None else perturbation.noise, trials, key, path, tick,
                perturbation=perturbation, boundary=boundary)
    finally:
        for validator in validators.values():
            if validator is not None:
                validator.close()
    return found


def _merge(into: Dict[str, Any], found: Dict[str, Any]) -> None:
    for problem, methods in found["records"].items():
        for method, runs in methods.items():
            into["records"].setdefault(problem, {}).setdefault(method, {}).update(runs)
    for key in ("objects", "noises", "skipped"):
        into[key].update(found[key])


def answer_trials(answers: Sequence[Answer], trials: int, noise: Optional[float], seed: int, out: os.PathLike,
                  protocol, cache_dir: Optional[os.PathLike] = None, engine: str = "pybullet",
                  tick: Optional[Callable[[], None]] = None, workers: int = 1) -> Dict[str, Any]:
    """The first ``trials`` trial records of every answer (those in their files are not rerun).

    Args:
        answers: ``(problem, method, run, spec, x)`` of the finished runs.
        trials, noise, seed, protocol, cache_dir, engine: as ``validation.validate.validate_runs``.
        out: the folder of ``validation/``.
        tick: called after each trial (with workers: per finished chunk, once per trial of it).
        workers: processes; 1 runs in this one.

    Returns:
        ``{"records": {problem: {method: {run: records}}}, "objects": {problem: object name},
        "noises": {problem: the physical noise's name}, "skipped": {problem: why}}``.
    """
    out, cache = str(out), None if cache_dir is None else str(cache_dir)
    if workers <= 1:
        return _chunk_trials(answers, trials, noise, seed, out, protocol, cache, engine, tick)
    by_problem: Dict[str, List[Answer]] = {}
    for answer in answers:
        by_problem.setdefault(answer[0], []).append(answer)
    chunks = [items[i:i + CHUNK] for items in by_problem.values() for i in range(0, len(items), CHUNK)]
    merged: Dict[str, Any] = {"records": {}, "objects": {}, "noises": {}, "skipped": {}}
    with ProcessPoolExecutor(max_workers=workers) as pool:
        futures = {pool.submit(_chunk_trials, chunk, trials, noise, seed, out, protocol, cache, engine): chunk
                   for chunk in chunks}
        for future in as_completed(futures):
            _merge(merged, future.result())
            for _ in range(len(futures[future]) * trials if tick is not None else 0):
                tick()
    ordered: Dict[str, Any] = {}  # the answers' order, as one process gives it, whatever finished first
    for problem, method, run, _, _ in answers:
        if run in merged["records"].get(problem, {}).get(method, {}):
            ordered.setdefault(problem, {}).setdefault(method, {})[run] = merged["records"][problem][method][run]
    return {**merged, "records": ordered}

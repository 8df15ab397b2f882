"""Dynamic validation of chosen grasps: lift-and-shake trials under the input noise.

One answer ``x`` gets N trials: trial ``i`` grasps at ``x + σ ε_i`` (``ubotorch.evaluation.perturb``:
the paper's normalised noise and reset rule, one draw per trial seeded by (seed, i), so a
validation grown from N to M trials keeps its first N) and runs the lift and shake
(``simulators.dynamic.validator``). The summary is the success rate with its 95 % Wilson score interval,
the static qualities of the same trials and their correlation with success (point-biserial:
Pearson's r between held in {0, 1} and the static quality).

Trials are appended to a JSON-lines file as they finish: a ``validation`` header (answer, noise,
seed, protocol) and one ``trial`` line each; a rerun skips the trials already there, and a file
whose header differs is refused (or, for the main job, whose answer may change on a resume,
started afresh). Two inputs:

- a main job's folder (``result.json``): ``validation.jsonl``, ``validation.json`` and the
  picture strip ``lift_and_shake.png`` of the answer itself, next to it;
- a reproduction folder (``runs/*.jsonl``): every finished run's final answer, into
  ``validation/<stem>.jsonl``; ``validation.json`` gives per problem and method the success
  rates, and UBO against BO paired by run (two-sided Wilcoxon signed-rank test);
  ``validation.png`` draws them. BO and UBO of
  one run index meet the same perturbations (the seed is the problem's, the run's and the
  base seed's, not the method's).
"""
from __future__ import annotations

import json
import math
import os
from pathlib import Path
from typing import Any, Callable, Dict, Optional, Sequence, Tuple, Union

import numpy as np

from ubotorch.loop.seeding import derive_seed

from .trials import ValidationInputError, noise_record, run_trials, trial_params

__all__ = ["FIGURE_FILE", "STRIP_FILE", "SUMMARY_FILE", "TRIALS_FILE", "ValidationInputError", "point_biserial", "run_trials",
           "strip_title", "summarize_trials", "trial_params", "validate_answer", "validate_result", "validate_runs",
           "wilson_interval"]

PathLike = Union[str, os.PathLike]
Tick = Optional[Callable[[], None]]
TRIALS_FILE, SUMMARY_FILE, STRIP_FILE = "validation.jsonl", "validation.json", "lift_and_shake.png"
#: A reproduction folder's figure of the success rates (``validate_plots.plot_validation``).
FIGURE_FILE = "validation.png"
#: Two-sided 95 % normal quantile.
_Z95 = 1.959963984540054


def wilson_interval(successes: int, trials: int, z: float = _Z95) -> Tuple[float, float]:
    """Wilson score interval of a binomial proportion ``k / n``.

    ``(p̂ + z²/2n ± z √(p̂(1 − p̂)/n + z²/4n²)) / (1 + z²/n)`` with ``p̂ = k / n``; unlike the normal
    approximation it stays inside [0, 1] and is not empty at 0 or n successes.

    Raises:
        ValueError: ``trials < 1`` or ``successes`` outside ``0..trials``.
    """
    if trials < 1 or not 0 <= successes <= trials:
        raise ValueError(f"need 0 <= successes <= trials and trials >= 1, got {successes} of {trials}")
    n, share = float(trials), successes / trials
    centre = (share + z * z / (2 * n)) / (1 + z * z / n)
    half = z / (1 + z * z / n) * math.sqrt(share * (1 - share) / n + z * z / (4 * n * n))
    return max(0.0, centre - half), min(1.0, centre + half)


def point_biserial(held: Sequence[bool], quality: Sequence[float]) -> Optional[float]:
    """Pearson's r between ``held`` (0/1) and ``quality``; ``None`` when either is constant."""
    a, b = np.asarray(held, dtype=float), np.asarray(quality, dtype=float)
    if a.size < 2 or np.ptp(a) == 0 or np.ptp(b) == 0:
        return None
    return float(np.corrcoef(a, b)[0, 1])


def summarize_trials(records: Sequence[Dict[str, Any]]) -> Dict[str, Any]:
    """Success rate, its Wilson interval, the static qualities and their correlation with success."""
    held = [bool(r["held"]) for r in records]
    quality = np.array([float(r["quality"]) for r in records])
    n, k = len(records), int(sum(held))
    low, high = wilson_interval(k, n)

    def mean(mask: np.ndarray) -> Optional[float]:
        return float(quality[mask].mean()) if mask.any() else None

    mask = np.array(held, dtype=bool)
    return {"trials": n, "held": k, "success_rate": k / n, "ci95": [low, high], "ci_method": "Wilson score, 95 %",
            "failed_simulations": sum(r.get("error") is not None for r in records),
            "approach_collisions": sum(bool(r.get("collided_at_approach")) for r in records),
            "static_quality_mean": float(quality.mean()), "static_quality_held_mean": mean(mask),
            "static_quality_not_held_mean": mean(~mask),
            "force_closure": float(np.mean([bool(r["force_closure"]) for r in records])),
            "correlation": point_biserial(held, quality),
            "correlation_method": "point-biserial: Pearson r of held (0/1) and static quality",
            "seconds": float(sum(r.get("seconds", 0.0) for r in records))}


def validate_answer(validator, x: Sequence[float], noise: float, trials: int, seed: int,
                    path: Optional[PathLike] = None, tick: Tick = None, restart: bool = False,
                    pictures: bool = False, perturbation: Optional[Callable] = None) -> Dict[str, Any]:
    """:func:`run_trials` and :func:`summarize_trials` of ``x``, plus the trial of ``x`` itself.

    With ``pictures`` the noise-free trial is the pictured one: its pictures are in
    ``validator.frames`` afterwards (``simulators.dynamic.render.save_strip`` writes them).

    Returns:
        The summary, with ``x``, ``noise``, ``trial_seed`` (``seed``), ``mass_kg``, ``protocol`` and
        ``nominal`` (the noise-free outcome).
    """
    records = run_trials(validator, x, noise, trials, seed, path, tick, restart, perturbation)
    if pictures:
        from simulators.dynamic.render import render_lift_and_shake

        nominal = render_lift_and_shake(validator, validator.simulator.grasp(list(x)))
    else:
        nominal = validator.trial(list(x))
    return {**summarize_trials(records), "x": [float(v) for v in x], "noise": noise_record(noise), "trial_seed": int(seed),
            "mass_kg": validator.mass, "protocol": validator.protocol.to_dict(), "nominal": nominal.to_dict()}


def _read_json(path: Path) -> Dict[str, Any]:
    try:
        return json.loads(path.read_text())
    except (OSError, ValueError) as error:
        raise ValidationInputError(f"cannot read {path}: {error}") from None


def validate_result(result_path: PathLike, trials: int, noise: Optional[float] = None, seed: Optional[int] = None,
                    out: Optional[PathLike] = None, pictures: bool = True, tick: Tick = None, protocol=None,
                    cache_dir: Optional[PathLike] = None, engine: str = "pybullet") -> Dict[str, Any]:
    """Validate a main job's answer (``result.json``); write the trials, the summary and the strip.

    Args:
        result_path: the job's ``result.json``.
        trials: N.
        noise: σ (normalised units); ``None``: the job's ``input_noise``.
        seed: with the object's name, seeds the perturbations (``None``: the job's ``--seed``, as
            ``ubotorch grasp --validate`` does, whose trials are then reused and extended).
        out: folder of the files (``None``: the result's).
        pictures: write ``lift_and_shake.png``.
        tick: called after each trial.
        protocol, cache_dir: of the ``DynamicGraspValidator``.
        engine: ``"pybullet"`` or ``"mujoco"`` (``simulators.dynamic.engines``; MuJoCo draws no strip).

    Returns:
        The summary written to ``validation.json``.

    Raises:
        ValidationInputError: an unreadable result, an object that cannot be set up, or a
            trial file of another validation.
    """
    from simulators import PyBulletGraspSimulator, make_validator

    pictures = pictures and engine == "pybullet"
    result_path = Path(result_path)
    result = _read_json(result_path)
    job = result.get("job")
    if not isinstance(job, dict) or "x_best" not in result:
        raise ValidationInputError(f"{result_path} is not a result of ubotorch grasp (no job or x_best)")
    out = Path(out) if out is not None else result_path.parent
    sigma = float(job.get("input_noise") if noise is None else noise)
    seed = int(job.get("seed", 0)) if seed is None else int(seed)
    try:
        simulator = PyBulletGraspSimulator(job["object"], metric=job.get("metric", "simox"), dims=int(job["dims"]),
                                           facet=job.get("facet"), thumb=job.get("thumb"))
        validator = make_validator(engine, simulator, protocol, cache_dir)
    except (KeyError, ValueError, OSError) as error:
        raise ValidationInputError(f"{result_path}: cannot set up its object {job.get('object')!r}: {error}") from None
    try:
        key = derive_seed("validate", result["object"], seed)
        summary = validate_answer(validator, result["x_best"], sigma, trials, key, out / TRIALS_FILE, tick,
                                  pictures=pictures)
        summary.update(object=result["object"], method=result.get("method"), seed=int(seed), source=str(result_path),
                       engine=engine)
        out.mkdir(parents=True, exist_ok=True)
        if pictures:
            from simulators.dynamic.render import save_strip

            summary["picture"] = save_strip(validator.frames, out / STRIP_FILE, strip_title(summary))
        (out / SUMMARY_FILE).write_text(json.dumps(summary, indent=2) + "\n")
    finally:
        validator.close()
        simulator.close()
    return summary


def strip_title(summary: Dict[str, Any]) -> str:
    """The strip's title: the answer, the success rate of its noisy trials, the verdict of its own."""
    import types

    from simulators.dynamic.render import verdict

    low, high = summary["ci95"]
    noise = summary["noise"]
    head = f"{summary.get('object', '')} {str(summary.get('method') or '').upper()}".strip()
    itself = verdict(types.SimpleNamespace(**summary["nominal"]), summary["protocol"]["threshold"])
    return (f"{head + ' ' if head else ''}answer x = ({', '.join(f'{v:.3f}' for v in summary['x'])}): under "
            f"{noise if isinstance(noise, str) else f'σx = {noise:g}'}, {summary['held']}/{summary['trials']} held "
            f"({100 * low:.0f}-{100 * high:.0f} %, Wilson 95 %)\nthe answer itself: {itself}")


def _grasp_runs(folder: Path):
    """``[(problem, method, run, spec, x_best)]`` of the folder's finished runs, in file order."""
    from ubotorch.experiments.framework.runs import finished_runs

    found = []
    for problem, methods in finished_runs(folder).items():
        for method, runs in sorted(methods.items()):
            for run, finished in sorted(runs.items()):
                found.append((problem, method, run, finished.spec, list(finished.done.x_best)))
    return found


def validate_runs(folder: PathLike, trials: int, noise: Optional[float] = None, seed: Optional[int] = 0,
                  out: Optional[PathLike] = None, progress: Optional[Callable[[str, int], Callable[[], None]]] = None,
                  protocol=None, cache_dir: Optional[PathLike] = None, engine: str = "pybullet",
                  workers: int = 1) -> Dict[str, Any]:
    """Validate every finished grasp run's final answer of a reproduction folder (resumable).

    Args:
        folder: the reproduction folder (``runs/*.jsonl``).
        trials: N per answer.
        noise: σ (``None``: each run's ``input_noise_std``); a problem with a ``pose_noise`` is lifted and
            shaken under that physical noise instead (``physical_trials.PhysicalTrials``).
        seed: offsets the perturbations.
        out: where ``validation/`` and ``validation.json`` go (``None``: the folder).
        progress: ``(description, total) -> tick``.
        protocol, cache_dir: of the validators.
        engine: ``"pybullet"`` or ``"mujoco"`` (``simulators.dynamic.engines``).
        workers: processes validating answers in parallel (``answer_trials``); the trials are the same.

    Returns:
        ``validation.json``'s content: ``{"trials", "seed", "protocol", "problems": {problem:
        {"object", "methods": {method: {"runs": {run: success rate}, "mean", "ci95_pooled",
        "held", "trials", "correlation"}}, "ubo_vs_bo": {"pairs", "mean_difference", "wilcoxon_p"}}},
        "skipped": {problem: why}}``; ``ubo_vs_bo`` pairs the arms ``compared_methods`` names.

    Raises:
        ValidationInputError: no finished run, or a trial file of another validation.
    """
    from simulators import LiftAndShake

    from ubotorch.experiments.reporting.report import compared_methods, paired_tests

    from .answer_trials import answer_trials

    folder, seed = Path(folder), 0 if seed is None else int(seed)
    out = Path(out) if out is not None else folder
    answers = _grasp_runs(folder)
    if not answers:
        raise ValidationInputError(f"{folder} holds no finished run (runs/*.jsonl with a done line)")
    protocol = LiftAndShake() if protocol is None else protocol
    tick = (progress or (lambda description, total: None))("lift and shake", len(answers) * trials)
    found = answer_trials(answers, trials, noise, seed, out, protocol, cache_dir, engine, tick, workers)
    records, skipped, objects = found["records"], found["skipped"], found["objects"]
    summary: Dict[str, Any] = {"trials": trials, "seed": seed, "noise": noise, "protocol": protocol.to_dict(),
                               **({} if engine == "pybullet" else {"engine": engine}),
                               "problems": {}, "skipped": skipped,
                               "test": "two-sided Wilcoxon signed-rank test of UBO's against BO's success rate, "
                                       "paired by run (scipy.stats.wilcoxon; p = 1 when all pairs are equal)"}
    for problem, methods in records.items():
        entry: Dict[str, Any] = {"object": objects[problem], "methods": {}}
        if problem in found["noises"]:
            entry["noise"] = found["noises"][problem]
        for method, runs in methods.items():
            pooled = [r for trials_of_run in runs.values() for r in trials_of_run]
            rates = {run: float(np.mean([r["held"] for r in rs])) for run, rs in sorted(runs.items())}
            stats = summarize_trials(pooled)
            entry["methods"][method] = {"runs": rates, "mean": float(np.mean(list(rates.values()))),
                                        "ci95_pooled": stats["ci95"], "held": stats["held"], "trials": stats["trials"],
                                        "correlation": stats["correlation"],
                                        "static_quality_mean": stats["static_quality_mean"]}
        compared = compared_methods(methods)
        if compared is not None:
            base, robust = compared
            pairs = sorted(set(methods[base]) & set(methods[robust]))
            bo = [entry["methods"][base]["runs"][r] for r in pairs]
            ubo = [entry["methods"][robust]["runs"][r] for r in pairs]
            p_value = paired_tests(bo, ubo)["wilcoxon"] if pairs else math.nan
            entry["ubo_vs_bo"] = {"pairs": len(pairs),
                                  "mean_difference": float(np.mean(np.subtract(ubo, bo))) if pairs else None,
                                  "wilcoxon_p": None if math.isnan(p_value) else p_value}
        summary["problems"][problem] = entry
    out.mkdir(parents=True, exist_ok=True)
    (out / SUMMARY_FILE).write_text(json.dumps(summary, indent=2) + "\n")
    if summary["problems"]:
        from .validate_plots import plot_validation

        plot_validation(summary, out / FIGURE_FILE)
    return summary

"""One run: from its :class:`~ubotorch.experiments.framework.spec.RunSpec` to its done record.

:func:`run_one` executes one run, writing its files as it goes (see
:mod:`ubotorch.experiments.framework.runs`), under an exclusive lock on its run file; a killed run
resumes from its files without losing an evaluation. :func:`run_safely` records a failure in the
run's file and returns it instead of raising, so one failing run never takes the others down.
"""
from __future__ import annotations

import contextlib
import logging
import time
import traceback
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import torch

from ubotorch.loop.records import DoneRecord, ErrorRecord, EvaluationRecord, RobustnessRecord, SpecRecord
from ubotorch.robustness_summary import sampled_robustness
from ubotorch.loop.seeding import robustness_seed

from .runs import exclusive_lock, run_files
from .spec import Problem, RunSpec, load_problem, same_spec

__all__ = ["RunInProgressError", "failure", "run_one", "run_safely"]

logger = logging.getLogger(__name__)


#: The figures a robustness record has fields for; a problem's other numbers go to its ``metrics``.
RECORD_FIGURES = ("mean", "worst", "std", "regret")


def record_metrics(figures: Dict[str, Any]) -> Optional[Dict[str, float]]:
    """The numbers of a problem's robustness beyond :data:`RECORD_FIGURES` and ``samples`` (None: none)."""
    metrics = {name: float(value) for name, value in figures.items()
               if name not in (*RECORD_FIGURES, "samples") and isinstance(value, (int, float))}
    return metrics or None


class _Robustness:
    """Measures the incumbent of every iteration on the true objective, in normalised units."""

    def __init__(self, spec: RunSpec, problem: Problem) -> None:
        self.spec = spec
        bounds = torch.as_tensor(problem.bounds, dtype=torch.float64)
        self.lower, self.width = bounds[0], bounds[1] - bounds[0]
        true_objective = problem.true_objective or problem.objective
        # sampled_robustness perturbs in [0, 1]^d; map the samples back to user units.
        self.objective = lambda u: true_objective((self.lower + u * self.width).to(bounds.dtype))
        self.custom = problem.robustness  # may add "regret" (against the robust optimum)
        self._cache: Dict[Tuple[Tuple[float, ...], int, int], Dict[str, Any]] = {}

    def __call__(self, iteration: int, evaluations: int, incumbent: Sequence[float], seconds: float) -> RobustnessRecord:
        spec = self.spec
        final = iteration == spec.n_iter
        samples = spec.final_robustness_samples if final else spec.robustness_samples
        x = torch.as_tensor(incumbent, dtype=torch.float64)
        # Common random numbers: the same perturbations at every iteration of a run (and for BO and
        # UBO of one index), seeded by (problem, run) only; the last iteration's larger sample has
        # its own. So an incumbent that did not change keeps its figures, and is not re-simulated.
        seed = robustness_seed(spec.seed_key, spec.run, spec.base_seed, final)
        key = (tuple(float(v) for v in x), samples, seed)
        if key not in self._cache:
            u = ((x - self.lower) / self.width).clamp(0.0, 1.0)
            metrics = None
            if self.custom is not None:
                figures = self.custom(u, samples, seed)
                metrics = record_metrics(figures)
            else:
                figures = sampled_robustness(self.objective, u, spec.loop.input_noise_std, samples, seed,
                                             boundary=spec.loop.boundary)
            figures = {name: float(value) for name, value in figures.items() if name in RECORD_FIGURES}
            figures = {**figures, "metrics": metrics} if metrics else figures
            self._cache = {key: figures}  # the incumbent only ever returns to the latest one
        return RobustnessRecord(iteration, evaluations, [float(v) for v in x], samples, seconds=seconds,
                                **self._cache[key])


def _make_optimizer(spec: RunSpec, problem: Problem, log):
    from ubotorch.loop.bayesian_optimizer import BayesianOptimizer  # the loop imports the whole model stack

    from ubotorch.experiments.loops.methods import method_driver

    driver = method_driver(spec.method)  # a method another library's loop runs (BoTorch)
    if driver is not None:
        return driver(spec, problem, log)
    if log.exists():
        return BayesianOptimizer.resume(log.path, input_covariance=problem.input_covariance)
    log.path.unlink(missing_ok=True)  # an empty log from a run killed before its first tell
    return BayesianOptimizer(problem.bounds, spec.loop, log_path=log.path, input_covariance=problem.input_covariance)


class RunInProgressError(RuntimeError):
    """Another process holds the run's file: it is running (or resuming) that run right now."""


@contextlib.contextmanager
def _exclusive(path: Path):
    """Hold an exclusive advisory lock on the run file for the whole run.

    Two processes writing one run interleave its records (a worker of a killed invocation can
    outlive its parent); the lock makes the second one refuse instead. The operating system
    drops it when its holder dies, so a crashed run still resumes.
    """
    with contextlib.ExitStack() as stack:
        try:
            stack.enter_context(exclusive_lock(path, wait=False))
        except BlockingIOError:
            raise RunInProgressError(f"{path} is being written by another process; let it finish or stop it "
                                     "before resuming this run") from None
        yield


def run_one(spec: RunSpec, out_dir: Union[str, Path], progress: Optional[Callable[[int], None]] = None) -> Dict[str, Any]:
    """Run (or finish, or skip) one run, writing its files under ``out_dir/runs`` as it goes.

    A finished run is skipped; an unfinished one resumes from its loop log, and iterations whose
    robustness was not yet recorded are measured, so nothing is recomputed and nothing is lost.

    Args:
        spec: the run.
        out_dir: experiment folder.
        progress: called with the number of evaluations made (or found already made), for bars.

    Returns:
        The run's ``done`` record as a dict, with ``status`` ``"done"`` (or ``"skipped"`` if it
        was finished).

    Raises:
        ValueError: the run file was written for a different spec.
        RunInProgressError: another process is running this run.
    """
    run_file, _ = run_files(out_dir, spec)
    run_file.path.parent.mkdir(parents=True, exist_ok=True)
    with _exclusive(run_file.existing_path()):  # a compacted run's .xz: locking creates no empty plain file
        return _run_one_locked(spec, out_dir, progress or (lambda n: None))


def _run_one_locked(spec: RunSpec, out_dir: Union[str, Path], progress: Callable[[int], None]) -> Dict[str, Any]:
    run_file, log = run_files(out_dir, spec)
    records = run_file.read(repair=True)
    if records and not same_spec(records[0]["spec"], spec):
        raise ValueError(f"{run_file.path} was written for another protocol; use a fresh output folder")
    done = [r for r in records if isinstance(r, DoneRecord)]
    if done:
        progress(spec.evaluations)
        return {**done[-1].to_dict(), "status": "skipped"}
    if not records:
        run_file.append(SpecRecord(spec.to_dict()))

    started = time.perf_counter()
    previous_seconds = max((r.get("seconds", 0.0) for r in records), default=0.0)
    measured = {r.iteration for r in records if isinstance(r, RobustnessRecord)}
    final: List[RobustnessRecord] = [r for r in records if isinstance(r, RobustnessRecord) and r.iteration == spec.n_iter]
    problem = load_problem(spec.factory, spec.problem)
    measure = _Robustness(spec, problem)
    optimizer = _make_optimizer(spec, problem, log)

    def record_robustness(record: EvaluationRecord) -> None:
        iteration = record.index + 1 - spec.loop.n_init
        # Iteration 0 is the answer after the initial design, before any BO proposal.
        if iteration < 0 or iteration in measured or record.incumbent is None:
            return
        entry = measure(iteration, record.index + 1, record.incumbent, previous_seconds + time.perf_counter() - started)
        run_file.append(entry)
        measured.add(iteration)
        if iteration == spec.n_iter:
            final.append(entry)

    # Evaluations told before a kill but not yet measured (the loop's log is written first).
    for record in optimizer.history:
        record_robustness(record)
    progress(len(optimizer.history))

    def callback(_optimizer, record: EvaluationRecord) -> None:
        record_robustness(record)
        progress(1)

    result = optimizer.run(problem.objective, spec.n_iter, progress=False, callback=callback)
    record = DoneRecord(
        evaluations=len(result.history),
        failed=len(result.failures),
        iterations=spec.n_iter,
        seconds=previous_seconds + time.perf_counter() - started,
        x_best=[float(v) for v in result.x_best],
        final={**{k: final[-1][k] for k in ("mean", "worst", "std")}, **(final[-1].metrics or {})} if final else None,
    )
    run_file.append(record)
    return {**record.to_dict(), "status": "done"}


def run_safely(spec: RunSpec, out_dir: str, progress: Optional[Callable[[int], None]] = None) -> Dict[str, Any]:
    # A failing run must not take the others down: record the error in its file and move on;
    # the next invocation resumes it.
    try:
        return run_one(spec, out_dir, progress)
    except RunInProgressError as error:  # its file belongs to the other process: write nothing
        return failure(error)
    except Exception as error:  # noqa: BLE001 - any failure of one run is reported, not raised
        outcome = failure(error)
        try:
            run_files(out_dir, spec)[0].append(ErrorRecord(outcome["error"], traceback.format_exc()))
        except OSError:
            logger.exception("could not record the failure of %s", spec.stem)
        return outcome


def failure(error: BaseException) -> Dict[str, Any]:
    return {"status": "failed", "error": f"{type(error).__name__}: {error}"}

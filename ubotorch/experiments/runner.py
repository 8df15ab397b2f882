"""Problem-agnostic experiment runner: many BO / UBO runs, each resumable, locally or on Ray.

A *problem* is anything with bounds and an objective (a synthetic function, a grasp simulator).
A :class:`RunSpec` names the problem, the method (``"bo"`` or ``"ubo"``), the run index and the
protocol; :func:`run_one` executes one run and :func:`run_all` spreads many over a process pool
or a Ray cluster.

Files under ``out_dir/runs/`` (one pair per run, ``stem = problem-method-run``):

- ``stem.loop.jsonl``: the BO loop's own log (``BayesianOptimizer(log_path=...)``), from which
  :meth:`~ubotorch.loop.BayesianOptimizer.resume` continues a killed run;
- ``stem.jsonl``: the run file: a ``spec`` line, one ``robustness`` line per BO iteration (the
  incumbent's mean / worst / std under input noise, measured on the problem's true objective),
  ``error`` lines for failed attempts and a final ``done`` line.

``out_dir/experiment.json`` keeps the problems in the order they were run and the wall time of
every :func:`run_all` session, which the report sums.
"""
from __future__ import annotations

import concurrent.futures as futures
import dataclasses
import functools
import hashlib
import importlib
import json
import logging
import multiprocessing
import os
import queue as queue_module
import tempfile
import time
import traceback
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence, Tuple, Union

import torch
from torch import Tensor
from tqdm.auto import tqdm

from ubotorch.evaluation import robustness

__all__ = [
    "METHODS", "Problem", "RunSpec", "derive_seed", "load_problem", "read_jsonl", "run_files", "run_one",
    "run_all", "update_experiment",
]

logger = logging.getLogger(__name__)

# The paper's two contenders: BO = EI with the best observation as the answer; UBO = unscented EI
# with the argmax of the unscented outcome over the observed points as the answer.
METHODS: Dict[str, Dict[str, str]] = {
    "bo": {"acquisition": "ei", "incumbent": "best"},
    "ubo": {"acquisition": "uei", "incumbent": "unscented"},
}


@dataclasses.dataclass
class Problem:
    """What a run optimises.

    Attributes:
        name: short identifier used in file names and summaries (``"rkhs"``, ``"bottle"``).
        bounds: 2 x d box of the objective's inputs (user units).
        objective: what the BO loop evaluates: one point (d, user units) -> float.
        true_objective: what robustness is measured on (the noise-free function of a benchmark);
            defaults to ``objective``.
        label: display name for tables and figures; defaults to ``name``.
    """

    name: str
    bounds: Tensor
    objective: Callable[[Tensor], Any]
    true_objective: Optional[Callable[[Tensor], Any]] = None
    label: Optional[str] = None


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """One run of one method on one problem, with its protocol.

    Attributes:
        problem: problem name, passed to ``factory``.
        method: ``"bo"`` or ``"ubo"`` (see :data:`METHODS`).
        run: run index; with ``problem`` and ``base_seed`` it fixes the seed, so BO and UBO of
            the same index share their initial design and their robustness perturbations.
        factory: ``"module:function"``; ``function(problem) -> Problem`` is called in the worker
            (problems such as simulators need not be picklable).
        n_init: initial Latin-hypercube evaluations.
        n_iter: BO iterations after the initial design.
        input_noise_std: sigma_x in normalised units, for UBO and for the robustness measure.
        noise: observation noise (nugget) of the GP.
        robustness_samples: Monte Carlo samples of the robustness measure at every iteration.
        final_robustness_samples: samples at the last iteration (the table's figures).
        hyperparameters: ``"mcmc"`` (slice sampling, the paper) or whatever the loop accepts.
        base_seed: offsets every derived seed, to draw a fresh set of runs.
        loop_options: extra keyword arguments of ``BayesianOptimizer`` (JSON-serialisable),
            e.g. ``{"on_failure": "skip"}`` for a simulator that may fail.
    """

    problem: str
    method: str
    run: int
    factory: str
    n_init: int
    n_iter: int
    input_noise_std: float
    noise: float
    robustness_samples: int = 100
    final_robustness_samples: int = 100
    hyperparameters: str = "mcmc"
    base_seed: int = 0
    loop_options: Dict[str, Any] = dataclasses.field(default_factory=dict)

    def __post_init__(self) -> None:
        if self.method not in METHODS:
            raise ValueError(f"method must be one of {sorted(METHODS)}, got {self.method!r}")
        if ":" not in self.factory:
            raise ValueError(f"factory must read 'module:function', got {self.factory!r}")

    @property
    def stem(self) -> str:
        """File name stem of this run, e.g. ``rkhs-ubo-007``."""
        return f"{self.problem}-{self.method}-{self.run:03d}"

    @property
    def seed(self) -> int:
        """Seed of the BO loop: a function of (problem, run, base_seed) only, not of the method."""
        return derive_seed(self.problem, self.run, self.base_seed)

    @property
    def evaluations(self) -> int:
        """Total number of objective evaluations of the run."""
        return self.n_init + self.n_iter

    def to_dict(self) -> Dict[str, Any]:
        """JSON-serialisable form (the run file's first line); ``RunSpec(**d)`` inverts it."""
        return dataclasses.asdict(self)


def derive_seed(*parts: Any) -> int:
    """A stable 31-bit seed from any printable parts (unlike ``hash``, equal across processes)."""
    digest = hashlib.sha256(":".join(map(str, parts)).encode()).digest()
    return int.from_bytes(digest[:4], "little") & 0x7FFFFFFF


@functools.lru_cache(maxsize=None)
def load_problem(factory: str, name: str) -> Problem:
    """Build (once per process) the problem ``name`` with ``factory`` (``"module:function"``)."""
    module_name, function_name = factory.split(":", 1)
    problem = getattr(importlib.import_module(module_name), function_name)(name)
    if not isinstance(problem, Problem):
        raise TypeError(f"{factory}({name!r}) must return a Problem, got {type(problem).__name__}")
    return problem


def read_jsonl(path: Union[str, Path], repair: bool = False) -> List[Dict[str, Any]]:
    """Records of a JSON-lines file; a torn last line (process killed mid-write) is ignored.

    Args:
        path: the file; a missing file has no records.
        repair: also cut the torn line off the file, so that appending continues cleanly.

    Returns:
        The parsed records, in order.
    """
    path = Path(path)
    if not path.exists():
        return []
    data = path.read_bytes()
    complete = data[: data.rfind(b"\n") + 1]
    if repair and len(complete) != len(data):
        with open(path, "r+b") as handle:
            handle.truncate(len(complete))
    return [json.loads(line) for line in complete.decode().splitlines() if line.strip()]


def _append(path: Path, record: Dict[str, Any]) -> None:
    # One write per record, flushed on close: a SIGKILL can tear at most the line being written.
    with open(path, "a") as handle:
        handle.write(json.dumps(record) + "\n")


def run_files(out_dir: Union[str, Path], spec: RunSpec) -> Tuple[Path, Path]:
    """Paths ``(run file, loop log)`` of ``spec`` under ``out_dir``."""
    runs = Path(out_dir) / "runs"
    return runs / f"{spec.stem}.jsonl", runs / f"{spec.stem}.loop.jsonl"


class _Robustness:
    """Measures the incumbent of every iteration on the true objective, in normalised units."""

    def __init__(self, spec: RunSpec, problem: Problem) -> None:
        self.spec = spec
        bounds = torch.as_tensor(problem.bounds, dtype=torch.float64)
        self.lower, self.width = bounds[0], bounds[1] - bounds[0]
        true_objective = problem.true_objective or problem.objective
        # evaluation.robustness perturbs in [0, 1]^d; map the samples back to user units.
        self.objective = lambda u: true_objective((self.lower + u * self.width).to(bounds.dtype))

    def __call__(self, iteration: int, evaluations: int, incumbent: Sequence[float]) -> Dict[str, Any]:
        spec = self.spec
        last = iteration == spec.n_iter
        samples = spec.final_robustness_samples if last else spec.robustness_samples
        x = torch.as_tensor(incumbent, dtype=torch.float64)
        u = ((x - self.lower) / self.width).clamp(0.0, 1.0)
        # Seeded by (problem, run, iteration) only: BO and UBO face the same perturbations.
        seed = derive_seed(spec.problem, spec.run, spec.base_seed, "robustness", iteration)
        figures = robustness(self.objective, u, spec.input_noise_std, num_samples=samples, seed=seed)
        return {
            "type": "robustness",
            "iteration": iteration,
            "evaluations": evaluations,
            "incumbent": [float(v) for v in x],
            "samples": samples,
            **figures,
        }


def _make_optimizer(spec: RunSpec, problem: Problem, log_path: Path):
    from ubotorch.loop import BayesianOptimizer  # the loop imports the whole model stack

    if log_path.exists() and read_jsonl(log_path):
        return BayesianOptimizer.resume(log_path)
    log_path.unlink(missing_ok=True)  # an empty log from a run killed before its first tell
    return BayesianOptimizer(
        problem.bounds,
        input_noise_std=spec.input_noise_std,
        hyperparameters=spec.hyperparameters,
        n_init=spec.n_init,
        seed=spec.seed,
        noise=spec.noise,
        log_path=log_path,
        **METHODS[spec.method],
        **spec.loop_options,
    )


def run_one(
    spec: RunSpec,
    out_dir: Union[str, Path],
    progress: Optional[Callable[[int], None]] = None,
) -> Dict[str, Any]:
    """Run (or finish, or skip) one run, writing its files under ``out_dir/runs`` as it goes.

    A finished run is skipped; an unfinished one resumes from its loop log, and iterations whose
    robustness was not yet recorded are measured, so nothing is recomputed and nothing is lost.

    Args:
        spec: the run.
        out_dir: experiment folder.
        progress: called with the number of evaluations made (or found already made), for bars.

    Returns:
        The run's ``done`` record (``status`` ``"done"``, or ``"skipped"`` if it was finished).

    Raises:
        ValueError: the run file was written for a different spec.
    """
    progress = progress or (lambda n: None)
    run_path, log_path = run_files(out_dir, spec)
    run_path.parent.mkdir(parents=True, exist_ok=True)
    records = read_jsonl(run_path, repair=True)
    if records and records[0].get("spec") != spec.to_dict():
        raise ValueError(f"{run_path} was written for another protocol; use a fresh output folder")
    done = [r for r in records if r["type"] == "done"]
    if done:
        progress(spec.evaluations)
        return {**done[-1], "status": "skipped"}
    if not records:
        _append(run_path, {"type": "spec", "spec": spec.to_dict()})

    started = time.perf_counter()
    previous_seconds = max((r.get("seconds", 0.0) for r in records), default=0.0)
    measured = {r["iteration"] for r in records if r["type"] == "robustness"}
    problem = load_problem(spec.factory, spec.problem)
    measure = _Robustness(spec, problem)
    optimizer = _make_optimizer(spec, problem, log_path)

    def record_robustness(record: Dict[str, Any]) -> None:
        iteration = record["index"] + 1 - spec.n_init
        # Iteration 0 is the answer after the initial design, before any BO proposal.
        if iteration < 0 or iteration in measured or record.get("incumbent") is None:
            return
        entry = measure(iteration, record["index"] + 1, record["incumbent"])
        entry["seconds"] = previous_seconds + time.perf_counter() - started
        _append(run_path, entry)
        measured.add(iteration)

    # Evaluations told before a kill but not yet measured (the loop's log is written first).
    history = optimizer.history
    for record in history:
        record_robustness(record)
    progress(len(history))

    def callback(_optimizer, record: Dict[str, Any]) -> None:
        record_robustness(record)
        progress(1)

    result = optimizer.run(problem.objective, spec.n_iter, progress=False, callback=callback)
    final = [r for r in read_jsonl(run_path) if r["type"] == "robustness" and r["iteration"] == spec.n_iter]
    record = {
        "type": "done",
        "evaluations": len(result.history),
        "failed": sum(bool(r.get("failed")) for r in result.history),
        "iterations": spec.n_iter,
        "seconds": previous_seconds + time.perf_counter() - started,
        "x_best": [float(v) for v in result.x_best],
        "final": {k: final[-1][k] for k in ("mean", "worst", "std")} if final else None,
    }
    _append(run_path, record)
    return {**record, "status": "done"}


def _run_safely(spec: RunSpec, out_dir: str, progress: Optional[Callable[[int], None]] = None) -> Dict[str, Any]:
    # A failing run must not take the others down: record the error in its file and move on;
    # the next invocation resumes it.
    try:
        return run_one(spec, out_dir, progress)
    except Exception as error:  # noqa: BLE001 - any failure of one run is reported, not raised
        outcome = _failure(error)
        try:
            record = {"type": "error", "message": outcome["error"], "traceback": traceback.format_exc()}
            _append(run_files(out_dir, spec)[0], record)
        except OSError:
            logger.exception("could not record the failure of %s", spec.stem)
        return outcome


def _failure(error: BaseException) -> Dict[str, Any]:
    return {"status": "failed", "error": f"{type(error).__name__}: {error}"}


_PROGRESS_QUEUE = None


def _init_worker(progress_queue) -> None:
    # One thread per worker: the pool already uses every core, and oversubscription slows all runs.
    global _PROGRESS_QUEUE
    _PROGRESS_QUEUE = progress_queue
    torch.set_num_threads(1)


def _pool_task(spec: RunSpec, out_dir: str) -> Dict[str, Any]:
    return _run_safely(spec, out_dir, _PROGRESS_QUEUE.put)


def _ray_task(spec_dict: Dict[str, Any], files: Dict[str, bytes]) -> Tuple[Dict[str, Any], Dict[str, bytes]]:
    # Ray nodes need not share the driver's disk: ship the run's files in, run in a scratch
    # folder, ship them back for the driver to save.
    torch.set_num_threads(1)
    spec = RunSpec(**spec_dict)
    with tempfile.TemporaryDirectory() as scratch:
        runs = Path(scratch) / "runs"
        runs.mkdir()
        for name, data in files.items():
            (runs / name).write_bytes(data)
        outcome = _run_safely(spec, scratch)
        return outcome, {p.name: p.read_bytes() for p in runs.iterdir()}


def update_experiment(
    out_dir: Union[str, Path], problems: Dict[str, str], session: Optional[Dict[str, Any]] = None
) -> None:
    """Record problems (name -> label, in order) and a session in ``experiment.json``.

    A session whose ``"started"`` matches a recorded one replaces it: an invocation re-records
    itself after every finished run, so one that is killed still counts the time it spent.
    """
    path = Path(out_dir) / "experiment.json"
    data = json.loads(path.read_text()) if path.exists() else {"problems": {}, "sessions": []}
    for name, label in problems.items():
        data["problems"].setdefault(name, label)
    if session is not None:
        sessions = data["sessions"]
        started = session.get("started")
        same = next((i for i, s in enumerate(sessions) if started is not None and s.get("started") == started), None)
        if same is None:
            sessions.append(session)
        else:
            sessions[same] = session
    data["wall_seconds"] = sum(s["wall_seconds"] for s in data["sessions"])
    tmp = path.with_suffix(".tmp")
    tmp.write_text(json.dumps(data, indent=2))
    os.replace(tmp, path)  # atomic: a kill never leaves a half-written file


def _label(spec: RunSpec) -> str:
    # A problem that cannot be built fails its own runs (recorded by run_one), not the whole set.
    try:
        return load_problem(spec.factory, spec.problem).label or spec.problem
    except Exception:  # noqa: BLE001
        return spec.problem


def _run_pool(specs, out_dir, workers, on_outcome, advance) -> None:
    context = multiprocessing.get_context("spawn")  # fork after torch has started threads can hang
    progress_queue = context.Queue()

    def drain() -> None:
        while True:
            try:
                advance(progress_queue.get_nowait())
            except queue_module.Empty:
                return

    pool = futures.ProcessPoolExecutor(
        workers, mp_context=context, initializer=_init_worker, initargs=(progress_queue,)
    )
    with pool:
        pending = {pool.submit(_pool_task, spec, str(out_dir)): spec for spec in specs}
        while pending:
            finished, _ = futures.wait(pending, timeout=0.25, return_when=futures.FIRST_COMPLETED)
            drain()
            for future in finished:
                spec = pending.pop(future)
                try:
                    outcome = future.result()
                except Exception as error:  # a worker died (e.g. a crash in native code)
                    outcome = _failure(error)
                on_outcome(spec, outcome)
    drain()


def _run_ray(specs, out_dir, workers, ray_address, on_outcome) -> None:
    try:
        import ray
    except ImportError as error:
        raise ImportError("ray_address needs Ray: install it with `pip install ubotorch[ray]`") from error
    if not ray.is_initialized():
        # "local" starts a private Ray on this machine; anything else joins an existing cluster.
        if ray_address == "local":
            ray.init(num_cpus=max(workers, 1))
        else:
            ray.init(address=ray_address)
    task = ray.remote(num_cpus=1)(_ray_task)
    pending = {}
    for spec in specs:
        files = {p.name: p.read_bytes() for p in run_files(out_dir, spec) if p.exists()}
        pending[task.remote(spec.to_dict(), files)] = spec
    while pending:
        finished, _ = ray.wait(list(pending), num_returns=1)
        spec = pending.pop(finished[0])
        try:
            outcome, files = ray.get(finished[0])
        except Exception as error:  # the task or its node died
            outcome, files = _failure(error), {}
        runs = Path(out_dir) / "runs"
        for name, data in files.items():
            tmp = runs / f"{name}.tmp"
            tmp.write_bytes(data)
            os.replace(tmp, runs / name)
        on_outcome(spec, outcome)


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
    started = time.time()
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
            _run_ray(specs, out_dir, workers, ray_address, on_outcome)
        elif workers <= 1:
            # One thread, as in a pool worker, so that a run gives the same numbers either way.
            threads = torch.get_num_threads()
            torch.set_num_threads(1)
            try:
                for spec in specs:
                    on_outcome(spec, _run_safely(spec, str(out_dir), eval_bar.update))
            finally:
                torch.set_num_threads(threads)
        else:
            _run_pool(specs, out_dir, workers, on_outcome, eval_bar.update)
    finally:
        run_bar.close()
        eval_bar.close()
        record_session(ended=True)
    return [outcomes[s.stem] for s in specs]

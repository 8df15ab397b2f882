"""The files of an experiment folder, and the one reader of finished runs.

Under ``out_dir/runs/`` every run has two JSON-lines files (``stem = problem-method-run``):

- ``stem.loop.jsonl``: the BO loop's own log, from which ``BayesianOptimizer.resume`` continues;
- ``stem.jsonl``: the run file: a ``spec`` line, one ``robustness`` line per BO iteration,
  ``error`` lines for failed attempts and a final ``done`` line (``ubotorch.loop.records``).

A finished run's two files are compacted to ``stem.jsonl.xz`` and ``stem.loop.jsonl.xz``
(:func:`compact_run`); every reader takes either form.

``out_dir/experiment.json`` keeps the problems in the order they were run, and the wall time and
the library versions of every invocation: a run gives the same numbers bit for bit with the same
versions, while another SciPy or NumPy moves the last digits, which a BO loop then amplifies.
"""
from __future__ import annotations

import contextlib
import dataclasses
import json
import os
from pathlib import Path
from typing import Any, Dict, Iterator, List, Optional, Tuple, Union

import numpy as np

try:  # POSIX; elsewhere nothing is locked
    import fcntl
except ImportError:  # pragma: no cover - Windows
    fcntl = None

from ubotorch.loop.records import COMPRESSED_SUFFIX, DoneRecord, JsonLines, RobustnessRecord, write_atomically

from .spec import RunSpec

__all__ = ["FIGURES", "FinishedRun", "compact_run", "exclusive_lock", "finished_runs", "library_versions",
           "read_experiment", "run_file_paths", "run_files", "update_experiment"]

PathLike = Union[str, os.PathLike]
#: The robustness figures of every iteration.
FIGURES = ("mean", "worst", "std")


def run_files(out_dir: PathLike, spec: RunSpec) -> Tuple[JsonLines, JsonLines]:
    """``(run file, loop log)`` of ``spec`` under ``out_dir``."""
    runs = Path(out_dir) / "runs"
    return JsonLines(runs / f"{spec.stem}.jsonl"), JsonLines(runs / f"{spec.stem}.loop.jsonl")


@dataclasses.dataclass
class FinishedRun:
    """A finished run as the reports read it.

    Attributes:
        spec: the run's spec line (a dict: problem, method, run, input_noise_std, ...).
        done: its ``done`` record (final answer, final robustness, wall time).
        iterations: the iterations with a robustness record, sorted.
        figures: per figure in :data:`FIGURES`, the values aligned with ``iterations``.
        metrics: per iteration, the problem's further named figures (``RobustnessRecord.metrics``;
            empty for records without them).
    """

    spec: Dict[str, Any]
    done: DoneRecord
    iterations: np.ndarray
    figures: Dict[str, np.ndarray]
    metrics: Dict[int, Dict[str, float]] = dataclasses.field(default_factory=dict)

    def at(self, figure: str, iteration: int) -> float:
        """The value of ``figure`` at ``iteration``."""
        return float(self.figures[figure][list(self.iterations).index(iteration)])

    def metric(self, name: str, iteration: int) -> Optional[float]:
        """The problem's figure ``name`` at ``iteration``; None where the run file does not hold it."""
        value = self.metrics.get(int(iteration), {}).get(name)
        return None if value is None else float(value)


def run_file_paths(out_dir: PathLike, problem: Optional[str] = None) -> List[Path]:
    """The run files under ``out_dir/runs`` (plain or compacted, named as plain files), sorted; no loop logs.

    Args:
        out_dir: experiment folder.
        problem: only this problem's runs.
    """
    runs = Path(out_dir) / "runs"
    prefix = f"{problem}-" if problem else ""
    names = {p.name for p in runs.glob(f"{prefix}*.jsonl")}
    names |= {p.name[: -len(COMPRESSED_SUFFIX)] for p in runs.glob(f"{prefix}*.jsonl{COMPRESSED_SUFFIX}")}
    return [runs / name for name in sorted(names) if not name.endswith(".loop.jsonl")]


def compact_run(out_dir: PathLike, spec_or_stem: Union[RunSpec, str]) -> None:
    """Compact a run's file and loop log to their ``.xz`` twins (see ``JsonLines.compact``)."""
    stem = spec_or_stem.stem if isinstance(spec_or_stem, RunSpec) else spec_or_stem
    runs = Path(out_dir) / "runs"
    for name in (f"{stem}.jsonl", f"{stem}.loop.jsonl"):
        JsonLines(runs / name).compact()


def finished_runs(out_dir: PathLike, problem: Optional[str] = None) -> Dict[str, Dict[str, Dict[int, FinishedRun]]]:
    """The finished runs of a folder: ``{problem: {method: {run: FinishedRun}}}``.

    Unfinished runs are left out: their last iteration does not exist yet.

    Args:
        out_dir: experiment folder.
        problem: only this problem's runs.
    """
    found: Dict[str, Dict[str, Dict[int, FinishedRun]]] = {}
    for path in run_file_paths(out_dir, problem):
        records = JsonLines(path).read()
        done = [r for r in records if isinstance(r, DoneRecord)]
        if not records or not done:
            continue
        spec = records[0]["spec"]
        by_iteration = {r.iteration: r for r in records if isinstance(r, RobustnessRecord)}
        iterations = sorted(by_iteration)
        figures = {f: np.array([by_iteration[i][f] for i in iterations], dtype=float) for f in FIGURES}
        metrics = {i: dict(by_iteration[i].metrics) for i in iterations if by_iteration[i].metrics}
        run = FinishedRun(spec, done[-1], np.array(iterations), figures, metrics)
        found.setdefault(spec["problem"], {}).setdefault(spec["method"], {})[spec["run"]] = run
    return found


#: The libraries whose versions decide a run's last digits (those installed are recorded).
LIBRARIES = ("torch", "numpy", "scipy", "gpytorch", "botorch", "pybullet", "mujoco", "ubotorch")


def library_versions() -> Dict[str, str]:
    """``{library: version}`` of the installed :data:`LIBRARIES` and Python (nothing is imported)."""
    import platform
    from importlib import metadata

    versions = {"python": platform.python_version()}
    for name in LIBRARIES:
        with contextlib.suppress(metadata.PackageNotFoundError):
            versions[name] = metadata.version(name)
    return versions


def read_experiment(out_dir: PathLike) -> Dict[str, Any]:
    """``experiment.json`` of a folder (problems -> labels, sessions, wall time), empty if none."""
    path = Path(out_dir) / "experiment.json"
    return json.loads(path.read_text()) if path.exists() else {"problems": {}, "sessions": []}


def update_experiment(out_dir: PathLike, problems: Dict[str, str], session: Optional[Dict[str, Any]] = None) -> None:
    """Record problems (name -> label, in order) and a session in ``experiment.json``.

    A session whose ``"started"`` matches a recorded one replaces it: an invocation re-records
    itself after every finished run, so one that is killed still counts the time it spent.
    """
    path = Path(out_dir) / "experiment.json"
    # Invocations writing into one folder at once (one per method, say) read, change and replace
    # experiment.json in turn, so none loses another's session.
    with exclusive_lock(out_dir):
        data = read_experiment(out_dir)
        for name, label in problems.items():
            # A problem that could not be built was recorded under its own name; its label replaces that.
            if data["problems"].get(name, name) == name:
                data["problems"][name] = label
        if session is not None:
            sessions: List[Dict[str, Any]] = data["sessions"]
            started = session.get("started")
            same = next((i for i, s in enumerate(sessions) if started is not None and s.get("started") == started), None)
            if same is None:
                sessions.append(session)
            else:
                sessions[same] = session
        data["wall_seconds"] = sum(s["wall_seconds"] for s in data["sessions"])
        write_atomically(path, json.dumps(data, indent=2))  # a kill never leaves a half-written file


@contextlib.contextmanager
def exclusive_lock(path: PathLike, wait: bool = True) -> Iterator[None]:
    """An exclusive advisory lock (``flock``) on a file (created if missing) or a folder, for the block.

    The operating system drops it when its holder dies, so a crash never leaves it held. No-op
    where ``fcntl`` is missing.

    Args:
        path: the file or folder to lock.
        wait: wait for another holder to let go; False raises ``BlockingIOError`` instead.
    """
    if fcntl is None:
        yield
        return
    flags = os.O_RDONLY if os.path.isdir(path) else os.O_WRONLY | os.O_APPEND | os.O_CREAT
    descriptor = os.open(path, flags, 0o644)
    try:
        fcntl.flock(descriptor, fcntl.LOCK_EX if wait else fcntl.LOCK_EX | fcntl.LOCK_NB)
        try:
            yield
        finally:
            # Unlock before closing: a forked child's copy of the descriptor would keep it held.
            fcntl.flock(descriptor, fcntl.LOCK_UN)
    finally:
        os.close(descriptor)

"""Many runs at once: a process pool that survives a dying worker, or Ray tasks.

:func:`run_pool` runs specs on spawn processes and rebuilds the pool when a worker dies (out of
memory, a native crash), retrying the runs then in flight one at a time so that only the run
that kills its worker fails; :func:`run_ray` sends each run to Ray with its files.
"""
from __future__ import annotations

import collections
import concurrent.futures as futures
import logging
import multiprocessing
import queue as queue_module
import tempfile
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path
from typing import Any, Dict, Tuple

import torch

from ubotorch.loop.records import DoneRecord, ErrorRecord, write_atomically

from .run import failure, run_safely
from .runs import run_files
from .spec import RunSpec

__all__ = ["run_pool", "run_ray"]

logger = logging.getLogger(__name__)


_PROGRESS_QUEUE = None


def _init_worker(progress_queue) -> None:
    # One thread per worker: the pool already uses every core, and oversubscription slows all runs.
    global _PROGRESS_QUEUE
    _PROGRESS_QUEUE = progress_queue
    torch.set_num_threads(1)


def _pool_task(spec: RunSpec, out_dir: str) -> Dict[str, Any]:
    return run_safely(spec, out_dir, _PROGRESS_QUEUE.put)


def _ray_task(spec_dict: Dict[str, Any], files: Dict[str, bytes]) -> Tuple[Dict[str, Any], Dict[str, bytes]]:
    # Ray nodes need not share the driver's disk: ship the run's files in, run in a scratch
    # folder, ship them back for the driver to save.
    torch.set_num_threads(1)
    spec = RunSpec.from_dict(spec_dict)
    with tempfile.TemporaryDirectory() as scratch:
        runs = Path(scratch) / "runs"
        runs.mkdir()
        for name, data in files.items():
            (runs / name).write_bytes(data)
        outcome = run_safely(spec, scratch)
        return outcome, {p.name: p.read_bytes() for p in runs.iterdir()}


def run_pool(specs, out_dir, workers, on_outcome, advance) -> None:
    """Run the specs on ``workers`` spawn processes, at most ``workers`` in flight.

    A worker that dies (the OS killing it for memory, a crash in native code) breaks the pool,
    and every run then in flight fails with it, so the pool is rebuilt and those runs retried,
    each alone: a run that breaks the pool while alone is the culprit and fails (recorded in its
    file; the next invocation resumes it); the others go on.
    """
    context = multiprocessing.get_context("spawn")  # fork after torch has started threads can hang
    progress_queue = context.Queue()

    def drain() -> None:
        while True:
            try:
                advance(progress_queue.get_nowait())
            except queue_module.Empty:
                return

    # Finished runs are skipped here, so every run the pool gets was unfinished, and one whose
    # retry comes back "skipped" finished in the pool that broke before its result came back.
    waiting, alone = collections.deque(), set()
    for spec in specs:
        if _finished(spec, out_dir):
            on_outcome(spec, run_safely(spec, str(out_dir), advance))
        else:
            waiting.append(spec)
    while waiting:
        suspects = []
        pool = futures.ProcessPoolExecutor(
            workers, mp_context=context, initializer=_init_worker, initargs=(progress_queue,)
        )
        with pool:
            running: Dict[futures.Future, RunSpec] = {}
            broken = False
            while waiting or running:
                while waiting and not suspects and not broken and len(running) < workers and not (
                        running and (waiting[0].stem in alone or any(s.stem in alone for s in running.values()))):
                    spec = waiting.popleft()
                    try:
                        running[pool.submit(_pool_task, spec, str(out_dir))] = spec
                    except BrokenProcessPool:
                        # A worker died before its future said so; this run never started.
                        waiting.appendleft(spec)
                        broken = True
                if not running:
                    break
                finished, _ = futures.wait(running, timeout=0.25, return_when=futures.FIRST_COMPLETED)
                drain()
                for future in finished:
                    spec = running.pop(future)
                    try:
                        outcome = future.result()
                    except BrokenProcessPool:
                        suspects.append(spec)
                        continue
                    except Exception as error:  # noqa: BLE001 - reported as the run's failure
                        outcome = failure(error)
                    if spec.stem in alone and outcome["status"] == "skipped":
                        outcome = {**outcome, "status": "done"}
                    on_outcome(spec, outcome)
        drain()
        for spec in reversed(suspects):
            if spec.stem in alone or len(suspects) == 1:
                on_outcome(spec, _worker_died(spec, out_dir))
            else:
                alone.add(spec.stem)
                waiting.appendleft(spec)


def _finished(spec: RunSpec, out_dir) -> bool:
    # A file that cannot be read is left to the run, which reports it as its own failure.
    try:
        return any(isinstance(r, DoneRecord) for r in run_files(out_dir, spec)[0].read())
    except Exception:  # noqa: BLE001
        return False


def _worker_died(spec: RunSpec, out_dir) -> Dict[str, Any]:
    message = ("its worker process died (killed by the operating system, e.g. out of memory, or a crash in "
               "native code); rerun to resume it")
    try:
        run_files(out_dir, spec)[0].append(ErrorRecord(message, ""))
    except OSError:
        logger.exception("could not record the failure of %s", spec.stem)
    return {"status": "failed", "error": f"WorkerDied: {message}"}


def run_ray(specs, out_dir, workers, ray_address, on_outcome) -> None:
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
        files = {f.path.name: f.path.read_bytes() for f in run_files(out_dir, spec) if f.path.exists()}
        pending[task.remote(spec.to_dict(), files)] = spec
    while pending:
        finished, _ = ray.wait(list(pending), num_returns=1)
        spec = pending.pop(finished[0])
        try:
            outcome, files = ray.get(finished[0])
        except Exception as error:  # the task or its node died
            outcome, files = failure(error), {}
        runs = Path(out_dir) / "runs"
        for name, data in files.items():
            write_atomically(runs / name, data)
        on_outcome(spec, outcome)

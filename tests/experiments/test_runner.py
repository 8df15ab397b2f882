"""Runner: an interrupted run continues to the evaluations of an uninterrupted one; failures stay local."""
import concurrent.futures as futures
import json
import os
import shutil
import signal
import subprocess
import sys
import time
import types
from concurrent.futures.process import BrokenProcessPool
from pathlib import Path

import pytest
import torch

import ubotorch.experiments.framework.pool as pool_module
from ubotorch.experiments.cli import main as cli_main
from ubotorch.experiments.framework.runner import run_all, run_one
from ubotorch.experiments.framework.runs import update_experiment
from ubotorch.experiments.framework.spec import RunSpec
from ubotorch.loop.records import JsonLines
from ubotorch.loop.seeding import derive_seed


def read_jsonl(path):
    return JsonLines(path).read_raw()

ROOT = Path(__file__).resolve().parents[2]
# 3 + 12 evaluations: enough for the kill below to land mid-run although an iteration takes ~30 ms.
SMOKE = ["--function", "rkhs", "--runs", "1", "--init", "3", "--iters", "12", "--workers", "1", "--quiet", "--no-report"]
FACTORY = "ubotorch.experiments.studies.synthetic:make_problem"


def _evaluations(out, stem):
    return [(r["x"], r["y"]) for r in read_jsonl(out / "runs" / f"{stem}.loop.jsonl") if r["type"] == "evaluation"]


def _robustness(out, stem):
    records = read_jsonl(out / "runs" / f"{stem}.jsonl")
    # Wall-clock seconds differ between sessions; everything else must be identical.
    return [{k: v for k, v in r.items() if k != "seconds"} for r in records if r["type"] == "robustness"]


@pytest.fixture(scope="module")
def uninterrupted(tmp_path_factory):
    out = tmp_path_factory.mktemp("uninterrupted")
    assert cli_main(["reproduce", "synthetic", *SMOKE, "--out", str(out)]) == 0
    return out


def test_killed_run_continues_to_the_same_evaluations(uninterrupted, tmp_path):
    out = tmp_path / "killed"
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    command = [sys.executable, "-m", "ubotorch.experiments.cli", "reproduce", "synthetic", *SMOKE, "--out", str(out)]
    process = subprocess.Popen(command, env=env, cwd=ROOT, start_new_session=True)
    log = out / "runs" / "rkhs-bo-000.loop.jsonl"
    deadline = time.time() + 120
    try:
        # Kill in the middle of the BO run: after the initial design and one iteration.
        while len(read_jsonl(log)) < 5 and process.poll() is None and time.time() < deadline:
            time.sleep(0.05)
    finally:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    assert 0 < len(_evaluations(out, "rkhs-bo-000")) < 15, "the run must be killed mid-way"
    assert cli_main(["reproduce", "synthetic", *SMOKE, "--out", str(out)]) == 0
    for stem in ("rkhs-bo-000", "rkhs-ubo-000"):
        assert _evaluations(out, stem) == _evaluations(uninterrupted, stem)
        assert _robustness(out, stem) == _robustness(uninterrupted, stem)


def test_truncated_files_are_completed(uninterrupted, tmp_path):
    out = tmp_path / "truncated"
    shutil.copytree(uninterrupted, out)
    stem = "rkhs-ubo-000"
    run_file, log = out / "runs" / f"{stem}.jsonl", out / "runs" / f"{stem}.loop.jsonl"
    # As after a kill between the loop's log line and the robustness line, mid-write of both:
    # the last two robustness records and the done record lost, the log's last line torn.
    lines = run_file.read_text().splitlines(keepends=True)
    run_file.write_text("".join(lines[:-3]) + lines[-3][:10])
    data = log.read_bytes()
    log.write_bytes(data[: len(data) - 40])
    assert cli_main(["reproduce", "synthetic", *SMOKE, "--out", str(out)]) == 0
    assert _evaluations(out, stem) == _evaluations(uninterrupted, stem)
    assert _robustness(out, stem) == _robustness(uninterrupted, stem)
    assert read_jsonl(run_file)[-1]["type"] == "done"


def _spec(problem="rkhs", method="bo", **kw):
    return RunSpec.create(problem, method, 0, FACTORY, n_iter=0, robustness_samples=10, final_robustness_samples=20,
                          n_init=2, input_noise_std=0.01, noise=1e-6, **kw)


def test_a_failed_run_does_not_stop_the_others(tmp_path):
    outcomes = run_all([_spec("no-such-function"), _spec()], tmp_path, workers=1, progress=False)
    assert [o["status"] for o in outcomes] == ["failed", "done"]
    assert "no-such-function" in outcomes[0]["error"]
    errors = [r for r in read_jsonl(tmp_path / "runs" / "no-such-function-bo-000.jsonl") if r["type"] == "error"]
    assert errors and "Traceback" in errors[0]["traceback"]
    # The last iteration is measured with its own, larger sample.
    final = [r for r in read_jsonl(tmp_path / "runs" / "rkhs-bo-000.jsonl") if r["type"] == "robustness"]
    assert [(r["iteration"], r["samples"]) for r in final] == [(0, 20)]
    session = json.loads((tmp_path / "experiment.json").read_text())["sessions"][-1]
    assert session["failed"] == 1
    # The versions that decide the last digits are recorded with the session.
    import scipy
    import torch

    assert session["libraries"]["scipy"] == scipy.__version__ and session["libraries"]["torch"] == torch.__version__


def test_a_dying_worker_fails_its_own_run_only(tmp_path):
    # The OOM killer took one worker of the robust study and, with it, the pool: every other
    # run of the invocation failed with BrokenProcessPool. Now the pool is rebuilt, the runs that
    # were in flight are retried alone, and only the one that kills its worker fails.
    factory = "dying_worker_problems:make_problem"
    specs = [RunSpec.create(name, "bo", 0, factory, n_iter=1, robustness_samples=10, final_robustness_samples=20,
                            n_init=2, input_noise_std=0.01, noise=1e-6) for name in ("first", "dies", "third")]
    outcomes = run_all(specs, tmp_path, workers=2, progress=False)
    assert [o["status"] for o in outcomes] == ["done", "failed", "done"]
    assert "worker process died" in outcomes[1]["error"]
    errors = [r for r in read_jsonl(tmp_path / "runs" / "dies-bo-000.jsonl") if r["type"] == "error"]
    assert len(errors) == 1 and "out of memory" in errors[0]["message"]
    again = run_all(specs[:1], tmp_path, workers=2, progress=False)
    assert again[0]["status"] == "skipped"


def test_an_invocation_records_its_time_as_it_goes(tmp_path):
    # Re-recording the same session replaces it, so a killed invocation keeps the time of
    # its finished runs and the total counts each invocation once.
    update_experiment(tmp_path, {}, {"started": 1.0, "wall_seconds": 60.0, "ended": True})
    update_experiment(tmp_path, {}, {"started": 2.0, "wall_seconds": 10.0, "ended": False})
    update_experiment(tmp_path, {}, {"started": 2.0, "wall_seconds": 30.0, "ended": False})
    data = json.loads((tmp_path / "experiment.json").read_text())
    assert [s["wall_seconds"] for s in data["sessions"]] == [60.0, 30.0]
    assert data["wall_seconds"] == 90.0
    run_all([_spec(), _spec(method="ubo")], tmp_path, workers=1, progress=False)
    last = json.loads((tmp_path / "experiment.json").read_text())["sessions"]
    assert len(last) == 3 and last[-1]["ended"] and last[-1]["done"] == 2


def test_a_problem_first_recorded_under_its_name_gets_its_label_later(tmp_path):
    # An invocation whose problem could not be built records its name; the next one's label wins,
    # and a real label is never replaced.
    update_experiment(tmp_path, {"a": "a", "b": "Problem B"})
    update_experiment(tmp_path, {"a": "Problem A", "b": "Other B", "c": "Problem C"})
    problems = json.loads((tmp_path / "experiment.json").read_text())["problems"]
    assert problems == {"a": "Problem A", "b": "Problem B", "c": "Problem C"}
    assert list(problems) == ["a", "b", "c"]


def _record_sessions(out_dir, first, count):
    for started in range(first, first + count):
        update_experiment(out_dir, {f"problem{first}": "label"}, {"started": float(started), "wall_seconds": 1.0})


def test_invocations_writing_into_one_folder_at_once_keep_every_session(tmp_path):
    # One invocation per method into the same folder: each read-change-replace of
    # experiment.json waits for the others, so no write fails and no session is lost.
    with futures.ProcessPoolExecutor(4) as pool:
        for done in [pool.submit(_record_sessions, tmp_path, 100 * k, 25) for k in range(4)]:
            done.result()
    data = json.loads((tmp_path / "experiment.json").read_text())
    assert sorted(s["started"] for s in data["sessions"]) == [float(100 * k + i) for k in range(4) for i in range(25)]
    assert data["wall_seconds"] == 100.0 and sorted(data["problems"]) == [f"problem{100 * k}" for k in range(4)]
    assert list(tmp_path.iterdir()) == [tmp_path / "experiment.json"]


def test_another_protocol_in_the_same_folder_is_refused(tmp_path):
    run_file = tmp_path / "runs" / "rkhs-bo-000.jsonl"
    run_file.parent.mkdir()
    run_file.write_text(json.dumps({"type": "spec", "spec": _spec().to_dict()}) + "\n")
    other = RunSpec.create("rkhs", "bo", 0, FACTORY, n_iter=0, n_init=3, input_noise_std=0.01, noise=1e-6)
    with pytest.raises(ValueError, match="another protocol"):
        run_one(other, tmp_path)


def test_seeds_depend_on_problem_and_run_only():
    assert _spec(method="bo").seed == _spec(method="ubo").seed == derive_seed("rkhs", 0, 0)
    assert _spec(base_seed=1).seed != _spec().seed
    with pytest.raises(ValueError, match="method"):
        _spec(method="random")


def test_ray_missing_says_what_to_install(tmp_path, monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)  # makes `import ray` fail
    with pytest.raises(ImportError, match=r"ubotorch\[ray\]"):
        run_all([_spec()], tmp_path, ray_address="local", progress=False)


class _Ref:
    def __init__(self, value):
        self.value = value


class _InlineRay:
    """Stand-in for the ``ray`` module that runs each task at ``.remote()`` (Ray is optional)."""

    def __init__(self):
        self.initialised_with = None

    def is_initialized(self):
        return self.initialised_with is not None

    def init(self, **kwargs):
        self.initialised_with = kwargs

    def remote(self, **_options):
        return lambda function: types.SimpleNamespace(remote=lambda *args: _Ref(function(*args)))

    def wait(self, refs, num_returns):
        return refs[:num_returns], refs[num_returns:]

    def get(self, ref):
        return ref.value


def test_ray_path_ships_files_both_ways(tmp_path, monkeypatch):
    fake = _InlineRay()
    monkeypatch.setitem(sys.modules, "ray", fake)
    # The task sets one thread for its (normally separate) worker process; undo that here.
    monkeypatch.setattr(torch, "set_num_threads", lambda n: None)
    outcomes = run_all([_spec()], tmp_path, workers=2, ray_address="local", progress=False)
    assert fake.initialised_with == {"num_cpus": 2}
    assert outcomes[0]["status"] == "done" and outcomes[0]["evaluations"] == 2
    assert read_jsonl(tmp_path / "runs" / "rkhs-bo-000.jsonl")[-1]["type"] == "done"
    assert len(read_jsonl(tmp_path / "runs" / "rkhs-bo-000.loop.jsonl")) == 3  # config + 2 evaluations
    assert run_all([_spec()], tmp_path, ray_address="auto", progress=False)[0]["status"] == "skipped"
    assert fake.initialised_with == {"num_cpus": 2}  # an initialised Ray is used as it is


@pytest.mark.slow  # a real Ray cluster; test_ray_path_ships_files_both_ways covers the path quickly
def test_ray_backend(tmp_path):
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False)
    try:
        outcomes = run_all([_spec(), _spec(method="ubo")], tmp_path, workers=2, ray_address="local", progress=False)
        assert [o["status"] for o in outcomes] == ["done", "done"]
        # Files are shipped back by the driver; a second pass finds them finished.
        again = run_all([_spec(), _spec(method="ubo")], tmp_path, workers=2, ray_address="local", progress=False)
        assert [o["status"] for o in again] == ["skipped", "skipped"]
    finally:
        ray.shutdown()


def test_a_run_another_process_holds_is_refused_and_left_alone(tmp_path):
    # Two writers would interleave a run's records (a pool worker of a killed invocation can outlive
    # it); while one process holds the run file, another must neither run nor annotate the run.
    import fcntl

    from ubotorch.experiments.framework.run import RunInProgressError, run_one, run_safely
    from ubotorch.experiments.framework.runs import run_files

    spec = _spec()
    run_file, _ = run_files(tmp_path, spec)
    run_file.path.parent.mkdir(parents=True)
    with open(run_file.path, "a") as holder:
        fcntl.flock(holder.fileno(), fcntl.LOCK_EX)
        with pytest.raises(RunInProgressError, match="another process"):
            run_one(spec, tmp_path)
        assert run_safely(spec, str(tmp_path))["status"] == "failed"
        assert run_file.path.read_text() == ""
    assert run_one(spec, tmp_path)["status"] == "done"  # released: the run goes ahead


def test_a_run_submitted_to_a_pool_that_just_broke_waits_for_the_next(tmp_path, monkeypatch):
    # A worker can die after its run's future was last polled: the next submit then raises
    # BrokenProcessPool. That run never started, so it goes to the rebuilt pool, not to the error.
    refused = []

    class JustBroke(futures.ProcessPoolExecutor):
        def submit(self, fn, spec, *args, **kwargs):
            if spec.problem == "gmix" and not refused:
                refused.append(spec.problem)
                raise BrokenProcessPool("a child process terminated abruptly")
            return super().submit(fn, spec, *args, **kwargs)

    monkeypatch.setattr(pool_module.futures, "ProcessPoolExecutor", JustBroke)
    specs = [RunSpec.create(name, "bo", 0, FACTORY, n_iter=1, robustness_samples=10, final_robustness_samples=20,
                            n_init=2, input_noise_std=0.01, noise=1e-6) for name in ("rkhs", "gmix")]
    outcomes = run_all(specs, tmp_path, workers=2, progress=False)
    assert refused == ["gmix"]
    assert [o["status"] for o in outcomes] == ["done", "done"]


def test_a_run_that_finished_before_its_pool_broke_counts_as_done(tmp_path, monkeypatch):
    # A worker can die after another one wrote its run's last record but before that run's result
    # came back: the retry finds the run finished. It finished in this invocation: "done", not "skipped".
    pools = []

    class LosesResults(futures.ProcessPoolExecutor):
        def __init__(self, *args, **kwargs):
            super().__init__(*args, **kwargs)
            pools.append(self)

        def submit(self, fn, *args, **kwargs):
            future = super().submit(fn, *args, **kwargs)
            if len(pools) > 1:
                return future
            lost = futures.Future()
            future.add_done_callback(lambda _: lost.set_exception(BrokenProcessPool("a child process terminated abruptly")))
            return lost

    monkeypatch.setattr(pool_module.futures, "ProcessPoolExecutor", LosesResults)
    specs = [RunSpec.create(name, "bo", 0, FACTORY, n_iter=1, robustness_samples=10, final_robustness_samples=20,
                            n_init=2, input_noise_std=0.01, noise=1e-6) for name in ("rkhs", "gmix")]
    outcomes = run_all(specs, tmp_path, workers=2, progress=False)
    assert len(pools) == 2
    assert [o["status"] for o in outcomes] == ["done", "done"]
    for spec in specs:
        assert [r["type"] for r in read_jsonl(tmp_path / "runs" / f"{spec.stem}.jsonl")].count("done") == 1
    assert [o["status"] for o in run_all(specs, tmp_path, workers=2, progress=False)] == ["skipped", "skipped"]
    assert len(pools) == 2  # finished runs are skipped without a pool


def test_a_compacted_folder_reports_and_resumes_the_same(uninterrupted, tmp_path):
    plain, compact = tmp_path / "plain", tmp_path / "compact"
    for out in (plain, compact):
        shutil.copytree(uninterrupted, out)
    stem = "rkhs-ubo-000"
    for out in (plain, compact):  # both unfinished: the last robustness and done records lost
        run_file = out / "runs" / f"{stem}.jsonl"
        run_file.write_text("".join(run_file.read_text().splitlines(keepends=True)[:-3]))
    assert cli_main(["reproduce", "compress", str(compact)]) == 0
    assert sorted(p.name for p in (compact / "runs").iterdir()) == sorted(
        p.name + ".xz" for p in (plain / "runs").iterdir())
    assert read_jsonl(compact / "runs" / f"{stem}.jsonl") == read_jsonl(plain / "runs" / f"{stem}.jsonl")
    for out in (plain, compact):
        assert cli_main(["reproduce", "synthetic", *SMOKE, "--out", str(out)]) == 0
    assert _evaluations(compact, stem) == _evaluations(uninterrupted, stem)
    assert _robustness(compact, stem) == _robustness(uninterrupted, stem)
    assert not (compact / "runs" / f"{stem}.jsonl.xz").exists()  # the resumed run was inflated back
    assert (compact / "runs" / "rkhs-bo-000.jsonl.xz").exists()  # the finished one was left compacted
    for out in (plain, compact):
        assert cli_main(["reproduce", "report", str(out)]) == 0
    assert _untimed(json.loads((compact / "summary.json").read_text())) == _untimed(
        json.loads((plain / "summary.json").read_text()))


def _untimed(value):
    """A summary without its wall-clock entries (the resumed runs took their own time)."""
    if isinstance(value, dict):
        return {k: _untimed(v) for k, v in value.items() if k not in ("seconds_per_run", "wall_seconds")}
    return value

"""Run records carry a problem's further robustness figures (``metrics``); old records still read."""
import json

import torch

from ubotorch.experiments.framework.run import record_metrics, run_one
from ubotorch.experiments.framework.runs import finished_runs
from ubotorch.experiments.framework.spec import Problem, RunSpec
from ubotorch.loop.records import RobustnessRecord, parse_record


def make_problem(name: str) -> Problem:
    """A 1-d problem whose robustness adds a share and a count to mean / worst / std."""

    def objective(x):
        return float(-(x[0] - 0.3) ** 2)

    def robustness(u, num_samples, seed):
        value = objective(u)
        return {"mean": value, "worst": value - 0.1, "std": 0.05, "q10": value - 0.08,
                "force_closure": float(u[0] > 0.5), "samples": num_samples, "failed": 0, "note": "words stay out"}

    return Problem(name=name, bounds=torch.tensor([[0.0], [1.0]], dtype=torch.float64), objective=objective,
                   label=name, robustness=robustness)


def test_record_metrics_keeps_the_numbers_the_fields_do_not_hold():
    assert record_metrics({"mean": 1.0, "worst": 0.0, "std": 0.1, "regret": 0.2, "samples": 5}) is None
    assert record_metrics({"mean": 1.0, "q10": 0.5, "failed": 2, "note": "x"}) == {"q10": 0.5, "failed": 2.0}


def test_a_run_file_holds_the_metrics_and_the_reports_read_them(tmp_path):
    spec = RunSpec.create("toy", "bo", 0, f"{__name__}:make_problem", n_iter=2, robustness_samples=3,
                          final_robustness_samples=4, n_init=2, input_noise_std=0.05)
    run_one(spec, tmp_path)
    lines = [json.loads(line) for line in next((tmp_path / "runs").glob("toy-*[0-9].jsonl")).read_text().splitlines()]
    robust = [line for line in lines if line["type"] == "robustness"]
    done = lines[-1]
    assert len(robust) == 3 and all(set(line["metrics"]) == {"q10", "force_closure", "failed"} for line in robust)
    assert set(done["final"]) == {"mean", "worst", "std", "q10", "force_closure", "failed"}
    found = finished_runs(tmp_path)["toy"]["bo"][0]
    x = found.done.x_best[0]
    assert found.metric("force_closure", 2) == float(x > 0.5) == found.done.final["force_closure"]
    assert found.metric("hold_margin", 2) is None


def test_a_record_without_metrics_reads_and_writes_as_before():
    old = {"type": "robustness", "iteration": 1, "evaluations": 3, "incumbent": [0.2], "samples": 3,
           "mean": 0.5, "worst": 0.1, "std": 0.2, "seconds": 1.0}
    record = parse_record(old)
    assert isinstance(record, RobustnessRecord) and record.metrics is None and record.to_dict() == old

"""The report's statistics against scipy, on hand-made run files (no BO involved)."""
import json

import numpy as np
import pytest
from scipy import stats

from ubotorch.experiments.cli import main as cli_main
from ubotorch.experiments.reporting.report import compared_methods, confidence_interval, paired_tests
from ubotorch.experiments.framework.runs import update_experiment
from ubotorch.experiments.framework.spec import RunSpec
from ubotorch.experiments.studies.synthetic import figure_functions

PNG = b"\x89PNG\r\n\x1a\n"
N_ITER = 3


def _write_run(runs_dir, problem, method, run, values, done=True):
    """values: (N_ITER + 1) x 3 array of mean / worst / std per iteration."""
    spec = RunSpec.create(problem, method, run, "ubotorch.experiments.studies.synthetic:make_problem", N_ITER, n_init=2,
                          input_noise_std=0.01, noise=1e-6)
    lines = [{"type": "spec", "spec": spec.to_dict()}]
    for iteration, (mean, worst, std) in enumerate(values):
        lines.append({"type": "robustness", "iteration": iteration, "evaluations": 2 + iteration,
                      "incumbent": [0.5], "samples": 100, "mean": mean, "worst": worst, "std": std,
                      "seconds": 1.0 + iteration})
    if done:
        lines.append({"type": "done", "evaluations": 2 + N_ITER, "failed": 0, "iterations": N_ITER,
                      "seconds": 10.0 + run, "x_best": [0.5], "final": None})
    (runs_dir / f"{spec.stem}.jsonl").write_text("".join(json.dumps(line) + "\n" for line in lines))


@pytest.fixture(scope="module")
def folder(tmp_path_factory):
    out = tmp_path_factory.mktemp("report")
    runs_dir = out / "runs"
    runs_dir.mkdir()
    rng = np.random.default_rng(0)
    data = {}
    for method, shift in (("bo", 0.0), ("ubo", 0.3)):
        data[method] = rng.normal(size=(6, N_ITER + 1, 3)) + shift
        for run in range(6):
            _write_run(runs_dir, "toy", method, run, data[method][run])
    # An unfinished run is left out of every figure.
    _write_run(runs_dir, "toy", "ubo", 6, np.full((2, 3), 1e6), done=False)
    update_experiment(out, {"toy": "Toy problem"}, {"wall_seconds": 126.0})
    assert cli_main(["reproduce", "report", str(out)]) == 0
    return out, data


def test_summary_matches_scipy(folder):
    out, data = folder
    summary = json.loads((out / "summary.json").read_text())
    assert set(summary) == {"toy", "p_values", "tests", "wall_seconds"}
    assert summary["wall_seconds"] == 126.0
    for method in ("bo", "ubo"):
        entry = summary["toy"][method]
        assert entry["runs"] == 6 and entry["iterations"] == N_ITER
        assert entry["seconds_per_run"] == pytest.approx(np.mean(10.0 + np.arange(6)))
        for k, figure in enumerate(("mean", "worst", "std")):
            last = data[method][:, -1, k]
            assert entry[figure] == pytest.approx(last.mean())
            expected = stats.t.interval(0.95, 5, loc=last.mean(), scale=stats.sem(last))
            assert entry["ci95"][figure] == pytest.approx(list(expected))
    for k, figure in enumerate(("mean", "worst", "std")):
        bo, ubo = data["bo"][:, -1, k], data["ubo"][:, -1, k]
        assert summary["p_values"]["toy"][figure] == pytest.approx(stats.wilcoxon(ubo, bo).pvalue)
        assert summary["tests"]["toy"]["ttest"][figure] == pytest.approx(stats.ttest_rel(ubo, bo).pvalue)
    assert summary["tests"]["toy"]["pairs"] == 6


def test_table_and_figure(folder):
    out, data = folder
    table = (out / "table.md").read_text()
    row = next(line for line in table.splitlines() if line.startswith("| Toy problem"))
    assert f"{data['ubo'][:, -1, 0].mean():.4g}" in row and "6 / 6" in row
    assert "Wilcoxon" in table and "2.1 min" in table
    assert (out / "toy_iterations.png").read_bytes()[:8] == PNG


def test_edge_cases():
    assert confidence_interval([2.0, 2.0, 2.0]) == (2.0, 2.0)
    assert all(np.isnan(confidence_interval([1.0])))
    assert paired_tests([1.0, 2.0], [1.0, 2.0]) == {"wilcoxon": 1.0, "ttest": 1.0}
    assert all(np.isnan(list(paired_tests([1.0], [2.0]).values())))


def test_compared_methods_names_plain_bo_then_ubo():
    assert compared_methods(["ubo", "bo", "bo-mcmc"]) == ("bo", "ubo")
    assert compared_methods({"ubo-auto-cont-floor-mcmc": 1, "bo-mcmc": 2}) == ("bo-mcmc", "ubo-auto-cont-floor-mcmc")
    assert compared_methods(["bo-map", "bo-mcmc", "ubo-mcmc"]) is None  # which BO is ambiguous
    assert compared_methods(["bo"]) is None
    assert compared_methods(["botorch-exp-32", "bo-mcmc", "ubo-auto-mcmc"]) == ("bo-mcmc", "ubo-auto-mcmc")


def test_single_run_gives_null_intervals(tmp_path):
    (tmp_path / "runs").mkdir()
    for method in ("bo", "ubo"):
        _write_run(tmp_path / "runs", "toy", method, 0, np.ones((N_ITER + 1, 3)))
    assert cli_main(["reproduce", "report", str(tmp_path)]) == 0
    summary = json.loads((tmp_path / "summary.json").read_text())
    assert summary["toy"]["ubo"]["ci95"]["mean"] == [None, None]
    assert summary["p_values"]["toy"]["mean"] is None
    assert summary["wall_seconds"] is None


def test_empty_folder_fails(tmp_path):
    (tmp_path / "runs").mkdir()
    assert cli_main(["reproduce", "report", str(tmp_path)]) == 1


def test_figure_functions(tmp_path):
    path = figure_functions(tmp_path)
    assert path == tmp_path / "functions.png" and path.read_bytes()[:8] == PNG

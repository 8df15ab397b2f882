"""`ubotorch reproduce synthetic` end to end at smoke size: runs, report, skip on re-invocation."""
import json

import pytest

from ubotorch.experiments.cli import main as cli_main
from ubotorch.experiments.studies.protocols import STUDIES, SYNTHETIC
from ubotorch.experiments.framework.spec import make_specs
from ubotorch.loop.records import JsonLines


def read_jsonl(path):
    return JsonLines(path).read_raw()

PNG = b"\x89PNG\r\n\x1a\n"
SMOKE = ["--runs", "2", "--init", "3", "--iters", "2", "--quiet"]


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("synthetic")
    # Two workers: the process-pool path, as the full reproduction uses it.
    assert cli_main(["reproduce", "synthetic", "--function", "all", "--workers", "2", "--out", str(out), *SMOKE]) == 0
    return out


def test_report_written(results):
    summary = json.loads((results / "summary.json").read_text())
    assert {"rkhs", "gmix", "p_values", "wall_seconds"} <= set(summary)
    for function in ("rkhs", "gmix"):
        assert set(summary["p_values"][function]) == {"mean", "worst", "std"}
        for method in ("bo", "ubo"):
            entry = summary[function][method]
            assert {"mean", "worst", "std", "ci95", "runs", "iterations"} <= set(entry)
            assert entry["runs"] == 2 and entry["iterations"] == 2
            assert set(entry["ci95"]) == {"mean", "worst", "std"}
    assert summary["wall_seconds"] > 0
    table = (results / "table.md").read_text()
    assert "| RKHS |" in table and "| G-Mix |" in table
    for name in ("rkhs_iterations.png", "gmix_iterations.png", "functions.png"):
        assert (results / name).read_bytes()[:8] == PNG


def test_runs_are_paired_and_complete(results):
    for function in ("rkhs", "gmix"):
        for run in range(2):
            logs = {m: read_jsonl(results / "runs" / f"{function}-{m}-{run:03d}.loop.jsonl") for m in ("bo", "ubo")}
            evaluations = {m: [r for r in log if r["type"] == "evaluation"] for m, log in logs.items()}
            assert all(len(e) == 5 for e in evaluations.values())
            # Same seed for BO and UBO: the same initial design, so the paired test is paired.
            assert [r["x"] for r in evaluations["bo"][:3]] == [r["x"] for r in evaluations["ubo"][:3]]
            records = read_jsonl(results / "runs" / f"{function}-ubo-{run:03d}.jsonl")
            assert [r["iteration"] for r in records if r["type"] == "robustness"] == [0, 1, 2]
            assert records[-1]["type"] == "done"


def test_reinvocation_skips_finished_runs(results):
    files = sorted((results / "runs").iterdir())
    before = {p: p.stat().st_mtime_ns for p in files}
    command = ["reproduce", "synthetic", "--function", "all", "--workers", "1", "--out", str(results), *SMOKE]
    assert cli_main([*command, "--no-report"]) == 0
    assert {p: p.stat().st_mtime_ns for p in sorted((results / "runs").iterdir())} == before
    sessions = json.loads((results / "experiment.json").read_text())["sessions"]
    assert sessions[-1]["skipped"] == 8 and sessions[-1]["done"] == 0


def test_protocol_is_the_papers():
    study = STUDIES["synthetic"]
    specs = {(s.problem, s.method): s for s in make_specs(study.protocols, study.factory, ["rkhs", "gmix"], runs=1)}
    rkhs, gmix = specs["rkhs", "ubo"].loop, specs["gmix", "bo"].loop
    assert (rkhs.n_init, specs["rkhs", "ubo"].n_iter, rkhs.input_noise_std, rkhs.noise) == (5, 45, 0.01, 1e-6)
    assert (gmix.n_init, specs["gmix", "bo"].n_iter, gmix.input_noise_std, gmix.noise) == (30, 90, 0.1, 1e-10)
    # The authors' fixed signal variance sigma_s per function (REFERENCE section 2): decisive for
    # BO's exploration, so pinned here for both methods.
    for method in ("bo", "ubo"):
        assert specs["rkhs", method].loop.signal_variance == 3.93
        assert specs["gmix", method].loop.signal_variance == 0.0642
    assert all(s.robustness_samples == s.final_robustness_samples == 100 for s in specs.values())
    assert all(s.loop.hyperparameters == "mcmc" for s in specs.values())
    assert {(m, specs["rkhs", m].loop.acquisition, specs["rkhs", m].loop.incumbent) for m in ("bo", "ubo")} == {
        ("bo", "ei", "best"), ("ubo", "uei", "unscented")}
    assert specs["rkhs", "bo"].seed == specs["rkhs", "ubo"].seed != specs["gmix", "ubo"].seed
    assert set(SYNTHETIC) == {"rkhs", "gmix"}

"""``ubotorch reproduce grasp`` through the CLI at smoke size: protocol, report, pictures, Ray."""
import json

import numpy as np
import pytest

from ubotorch.experiments.cli import main as cli_main
from ubotorch.experiments.studies.protocols import GRASP_OBJECTS, STUDIES
from ubotorch.experiments.framework.spec import make_specs
from ubotorch.loop.records import JsonLines


def read_jsonl(path):
    return JsonLines(path).read_raw()

# The drill's wrench space builds fastest of the four objects.
SMOKE = ["--objects", "drill", "--runs", "2", "--init", "3", "--iters", "1", "--quiet"]


def test_specs_follow_the_paper_protocol():
    study = STUDIES["grasp"]
    specs = make_specs(study.protocols, study.factory, GRASP_OBJECTS, runs=30)
    assert len(specs) == 4 * 30 * 2
    assert {s.problem for s in specs} == set(GRASP_OBJECTS) and {s.method for s in specs} == {"bo", "ubo"}
    for spec in specs:
        loop = spec.loop
        assert (loop.n_init, spec.n_iter, loop.input_noise_std, loop.noise) == (40, 60, 0.03, 1e-4)
        # The paper's protocol: 20 noisy grasps per iteration. The last iteration's 100 are ours
        # (a departure, FAITHFULNESS.md): its minimum is not comparable to the paper's worst.
        assert spec.robustness_samples == 20
        assert spec.final_robustness_samples == 100
        assert loop.hyperparameters == "mcmc" and loop.on_failure == 0.0
        assert spec.to_dict()["loop_options"] == {"on_failure": 0.0}
    # BO and UBO of one run index share their seed, hence their initial design.
    assert specs[0].seed == specs[1].seed and specs[0].seed != specs[2].seed


@pytest.fixture(scope="module")
def reproduced(tmp_path_factory):
    out = tmp_path_factory.mktemp("grasp")
    assert cli_main(["reproduce", "grasp", *SMOKE, "--workers", "1", "--out", str(out)]) == 0
    return out


def test_report_layout(reproduced):
    summary = json.loads((reproduced / "summary.json").read_text())
    assert set(summary) == {"drill", "p_values", "tests", "wall_seconds"}
    for method in ("bo", "ubo"):
        entry = summary["drill"][method]
        assert {"mean", "worst", "std", "ci95", "runs", "iterations"} <= set(entry)
        assert entry["runs"] == 2 and entry["iterations"] == 1
    assert set(summary["p_values"]["drill"]) == {"mean", "worst", "std"}
    assert summary["wall_seconds"] > 0
    assert "Drill" in (reproduced / "table.md").read_text()
    for name in ("drill_iterations.png", "drill_grasps.png"):
        data = (reproduced / name).read_bytes()
        assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 5000


def test_robustness_protocol_in_the_run_files(reproduced):
    records = read_jsonl(reproduced / "runs" / "drill-ubo-000.jsonl")
    robustness = {r["iteration"]: r["samples"] for r in records if r["type"] == "robustness"}
    assert robustness == {0: 20, 1: 100}
    assert records[-1]["type"] == "done" and records[-1]["evaluations"] == 4


def test_rerun_skips_finished_runs(reproduced):
    before = {p.name: p.read_bytes() for p in (reproduced / "runs").iterdir()}
    assert cli_main(["reproduce", "grasp", *SMOKE, "--workers", "1", "--no-report", "--out", str(reproduced)]) == 0
    assert {p.name: p.read_bytes() for p in (reproduced / "runs").iterdir()} == before


@pytest.mark.slow  # a real Ray cluster; test_runner's inline Ray covers the path in the quick tests
def test_ray_path(tmp_path):
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False)
    try:
        args = ["reproduce", "grasp", *SMOKE, "--runs", "1", "--no-report", "--ray", "local", "--out", str(tmp_path)]
        assert cli_main(args) == 0
    finally:
        ray.shutdown()
    for method in ("bo", "ubo"):
        records = read_jsonl(tmp_path / "runs" / f"drill-{method}-000.jsonl")
        assert records[-1]["type"] == "done" and np.isfinite(records[-1]["final"]["mean"])

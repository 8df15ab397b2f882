"""`ubotorch reproduce robust --suite smoke` end to end (the CI smoke), resume, and the study's table."""
import importlib.util
import json
import shutil

import pytest
import torch

from ubotorch import PRESETS, BayesianOptimizer
from ubotorch.experiments.cli import main as cli_main
from ubotorch.experiments.loops.methods import METHODS, method_preset
from ubotorch.experiments.studies.protocols import ROBUST, ROBUST_SMOKE, STUDIES
from ubotorch.experiments.reporting.robust_report import read_curves, summarize, write_table
from ubotorch.experiments.framework.spec import RunSpec, make_specs
from ubotorch.loop.records import JsonLines, RobustnessRecord, parse_record
from ubotorch.unscented import UnscentedTransform

PNG = b"\x89PNG\r\n\x1a\n"
SMOKE = ["reproduce", "robust", "--suite", "smoke", "--runs", "2", "--workers", "1", "--quiet"]
HAS_BOTORCH = importlib.util.find_spec("botorch") is not None


def read(path):
    return JsonLines(path).read_raw()


@pytest.fixture(scope="module")
def results(tmp_path_factory):
    out = tmp_path_factory.mktemp("robust")
    assert cli_main([*SMOKE, "--out", str(out)]) == 0
    return out


def test_report(results):
    summary = json.loads((results / "summary.json").read_text())
    assert set(summary["problems"]) == {"peak1", "branin"}
    for data in summary["problems"].values():
        assert set(data["methods"]) == set(ROBUST_SMOKE["peak1"].methods)
        assert data["tested"] == "regret" and data["reference"] == "ubo-map"
        for entry in data["methods"].values():
            assert entry["runs"] == 2 and entry["regret"] >= -1e-9 and entry["seconds_per_iteration"] > 0
            assert set(entry["ci95"]) == {"mean", "worst", "std", "regret"}
    assert set(summary["ranking"]) == set(ROBUST_SMOKE["peak1"].methods)
    curves = read_curves(results)
    assert set(summary["pooled"]) == {"all", "d <= 3", "d >= 4"} and not summary["pooled"]["d >= 4"]["methods"]
    assert summary["pooled"]["d <= 3"] == summary["pooled"]["all"]  # peak1 and branin: d = 1, 2
    assert [summary["problems"][p]["dim"] for p in ("peak1", "branin")] == [1, 2]
    pooled = summary["pooled"]["all"]
    assert pooled["reference"] == "ubo-map" and set(pooled["methods"]) == set(ROBUST_SMOKE["peak1"].methods) - {"ubo-map"}
    for method, counts in pooled["methods"].items():
        gains = [curves[p]["ubo-map"][i]["regret"][-1] - curves[p][method][i]["regret"][-1]
                 for p in ("peak1", "branin") for i in range(2)]
        assert (counts["wins"], counts["losses"], counts["ties"]) == (sum(g > 0 for g in gains), sum(g < 0 for g in gains),
                                                                      sum(g == 0 for g in gains))
        assert counts["pairs"] == 4 and counts["problems"] == 2
    table = (results / "table.md").read_text()
    assert "pooled over every (problem, run) pair of every problem" in table
    assert "## Narrow peak 1-D" in table and "| ubo-qmc-map |" in table and "Mean rank" in table
    for problem in ("peak1", "branin"):
        assert (results / f"{problem}_iterations.png").read_bytes()[:8] == PNG


def _table_rows(markdown, heading):
    """``{first cell: other cells}`` of the table under the ``## heading...`` section."""
    section = next(part for part in markdown.split("\n## ") if part.startswith(heading))
    return {cells[0]: cells[1:] for cells in ([c.strip() for c in line.strip("|").split("|")]
                                              for line in section.splitlines() if line.startswith("| "))}


def test_overview_tables_repeat_the_summary(results):
    summary = json.loads((results / "summary.json").read_text())
    table = (results / "table.md").read_text()
    rows = _table_rows(table, "Overview: the final answer's regret")
    header = rows["problem"][1:]
    assert header == [m for m in ("bo-map", "ubo-map", "ubo-qmc-map", "ubo-incqmc-map", "botorch-exp-2d1")
                      if m in ROBUST_SMOKE["peak1"].methods]  # MAP where no MCMC ran
    for data in summary["problems"].values():
        assert rows[data["label"]][0] == "2"
        best = min(header, key=lambda m: data["methods"][m]["regret"])
        for method, cell in zip(header, rows[data["label"]][1:]):
            entry = data["methods"][method]
            low, high = entry["ci95"]["regret"]
            expected = f"{entry['regret']:.3g} ± {(high - low) / 2:.2g}"
            assert cell == (f"**{expected}**" if method == best else expected)
    rows = _table_rows(table, "Overview: pooled wins and losses")
    # no problem with d >= 4 in the smoke suite: no column for it
    assert rows["against ubo-map"] == ["all: wins–losses (ties), p", "d <= 3: wins–losses (ties), p"]
    for method, counts in summary["pooled"]["all"]["methods"].items():
        ties = f" ({counts['ties']})" if counts["ties"] else ""
        assert rows[method] == [f"{counts['wins']}–{counts['losses']}{ties}, {counts['p_sign']:.2g}"] * 2


def test_head_to_head_counts_each_pair_on_the_shared_runs(results, tmp_path):
    pairs = [("bo-map", "ubo-qmc-map"), ("ubo-qmc-map", "bo-map"), ("bo-map", "not-run")]
    summary = summarize(results, head_to_head=pairs)
    curves = read_curves(results)
    gains = [curves[p]["ubo-qmc-map"][i]["regret"][-1] - curves[p]["bo-map"][i]["regret"][-1]
             for p in ("peak1", "branin") for i in range(2)]
    forward, backward = (summary["head_to_head"]["all"][f"{m} vs {a}"] for m, a in pairs[:2])
    assert (forward["wins"], forward["losses"], forward["ties"]) == (sum(g > 0 for g in gains), sum(g < 0 for g in gains),
                                                                     sum(g == 0 for g in gains))
    assert (backward["wins"], backward["losses"]) == (forward["losses"], forward["wins"])
    assert forward["pairs"] == 4 and forward["problems"] == 2 and forward["p_sign"] == pytest.approx(backward["p_sign"])
    assert "bo-map vs not-run" not in summary["head_to_head"]["all"] and not summary["head_to_head"]["d >= 4"]
    write_table(summary, tmp_path / "table.md")
    rows = _table_rows((tmp_path / "table.md").read_text(), "Head to head")
    ties = f" ({forward['ties']})" if forward["ties"] else ""
    assert rows["bo-map vs ubo-qmc-map"][0] == f"{forward['wins']}–{forward['losses']}{ties}, {forward['p_sign']:.2g}"
    assert rows["bo-map vs ubo-qmc-map"][2] == "—"  # no d >= 4 problem in the smoke suite


def test_reproduce_report_writes_the_study_report(results, tmp_path, capsys):
    # `ubotorch reproduce report DIR` on a robust folder rewrites its regret tables, not the paper's
    # BO / UBO table (which has no rows for the robust methods)
    out = tmp_path / "copy"
    shutil.copytree(results / "runs", out / "runs")
    shutil.copy(results / "experiment.json", out)
    assert cli_main(["reproduce", "report", str(out)]) == 0
    for name in ("table.md", "summary.json"):
        assert (out / name).read_text() == (results / name).read_text()
    assert "Overview: the final answer's regret" in capsys.readouterr().out


def test_a_study_of_boundary_problems_is_compared_with_plain_bo(results, tmp_path):
    # Every problem of the folder names its boundary model ("<name>~extend"): plain BO is the
    # reference of the paired tests and of the pooled counts.
    from ubotorch.experiments.reporting.robust_report import make_report

    out = tmp_path / "extend"
    shutil.copytree(results / "runs", out / "runs")
    experiment = json.loads((results / "experiment.json").read_text())
    experiment["problems"] = {f"{name}~extend": label for name, label in experiment["problems"].items()}
    (out / "experiment.json").write_text(json.dumps(experiment))
    summary = make_report(out)
    assert {data["reference"] for data in summary["problems"].values()} == {"bo-map"}
    assert summary["pooled"]["all"]["reference"] == "bo-map"
    assert "| against bo-map |" in (out / "table.md").read_text()


def test_same_initial_designs_and_regret_every_iteration(results):
    protocol = ROBUST_SMOKE["branin"]
    n_init = protocol.loop["n_init"]
    for run in range(2):
        designs = []
        for method in protocol.methods:
            log = read(results / "runs" / f"branin-{method}-{run:03d}.loop.jsonl")
            evaluations = [r for r in log if r["type"] == "evaluation"]
            assert len(evaluations) == n_init + protocol.n_iter
            designs.append([r["x"] for r in evaluations[:n_init]])
            records = read(results / "runs" / f"branin-{method}-{run:03d}.jsonl")
            robustness = [r for r in records if r["type"] == "robustness"]
            assert [r["iteration"] for r in robustness] == list(range(protocol.n_iter + 1))
            assert all(r["regret"] >= -1e-9 for r in robustness)
        assert all(design == designs[0] for design in designs)


def test_truncated_runs_resume_to_the_same_evaluations(results, tmp_path):
    out = tmp_path / "resumed"
    shutil.copytree(results, out)
    stems = ["peak1-ubo-incqmc-map-001", *(["peak1-botorch-exp-2d1-001"] if HAS_BOTORCH else [])]
    for stem in stems:
        run_file, log = out / "runs" / f"{stem}.jsonl", out / "runs" / f"{stem}.loop.jsonl"
        lines = run_file.read_text().splitlines(keepends=True)
        run_file.write_text("".join(lines[:-3]))  # two robustness records and the done record lost
        lines = log.read_text().splitlines(keepends=True)
        log.write_text("".join(lines[:-2]) + lines[-2][:15])  # the last evaluation lost, one line torn
    assert cli_main([*SMOKE, "--out", str(out), "--no-report"]) == 0
    for stem in stems:
        def evaluations(folder):
            return [(r["x"], r["y"]) for r in read(folder / "runs" / f"{stem}.loop.jsonl") if r["type"] == "evaluation"]

        def robustness(folder):
            return [{k: v for k, v in r.items() if k != "seconds"} for r in read(folder / "runs" / f"{stem}.jsonl")
                    if r["type"] == "robustness"]

        if "botorch" in stem:
            # BoTorch's fits and optimiser agree to ~1e-8 only between process histories (the
            # uninterrupted run ran after other runs in its process): the same points to 1e-6.
            for (x, y), (x0, y0) in zip(evaluations(out), evaluations(results), strict=True):
                assert x == pytest.approx(x0, abs=1e-6) and y == pytest.approx(y0, abs=1e-6)
            continue
        assert evaluations(out) == evaluations(results)
        assert robustness(out) == robustness(results)


def test_standard_suite_table():
    assert len(ROBUST) >= 8 and STUDIES["robust"].suites["standard"] is ROBUST
    for name in ("rkhs", "gmix", "peak1", "peak2", "peak4", "bertsimas", "branin", "hartmann3", "hartmann6", "bottle"):
        assert name in ROBUST
    methods = ROBUST["peak2"].methods
    for name in ("bo-map", "bo-mcmc", "ubo-map", "ubo-mcmc", "ubo-sc-mcmc", "ubo-gh-map", "ubo-qmc-mcmc",
                 "ubo-incqmc-map", "botorch-exp-32", "botorch-exp-2d1", "botorch-var-32", "botorch-var-2d1",
                 "botorch-exp-2d1-mcmc", "botorch-var-2d1-mcmc", "botorch-exp-32-mcmc", "botorch-var-32-mcmc"):
        assert name in methods
    assert "ubo-gh-map" not in ROBUST["hartmann6"].methods  # 5^6 points: Gauss-Hermite only for d <= 3
    specs = make_specs(ROBUST, STUDIES["robust"].factory, ["peak1"], 1)
    assert {s.seed for s in specs} == {specs[0].seed}  # one seed per (problem, run): same initial design
    for spec in specs:
        assert RunSpec.from_dict(json.loads(json.dumps(spec.to_dict()))) == spec


def test_method_subset_pairs_with_the_full_set(results, tmp_path):
    subset = ["bo-map", "ubo-qmc-map"]
    specs = make_specs(ROBUST_SMOKE, STUDIES["robust"].factory, ["branin"], 2, methods=subset)
    full = {(s.method, s.run): s for s in make_specs(ROBUST_SMOKE, STUDIES["robust"].factory, ["branin"], 2)}
    assert [(s.method, s.run) for s in specs] == [(m, r) for r in range(2) for m in subset]
    assert all(spec == full[spec.method, spec.run] for spec in specs)
    out = tmp_path / "subset"
    assert cli_main([*SMOKE, "--out", str(out), "--problems", "branin", "--methods", "ubo-qmc-map", "--runs", "1",
                     "--no-report"]) == 0
    stem = "branin-ubo-qmc-map-000"
    assert sorted(p.name for p in (out / "runs").glob("*.jsonl")) == [f"{stem}.jsonl", f"{stem}.loop.jsonl"]
    evaluations = [[(r["x"], r["y"]) for r in read(folder / "runs" / f"{stem}.loop.jsonl") if r["type"] == "evaluation"]
                   for folder in (out, results)]
    assert evaluations[0] == evaluations[1]
    with pytest.raises(SystemExit, match="--methods.*ubo-gh-map"):
        cli_main([*SMOKE, "--out", str(tmp_path / "never"), "--methods", "ubo-gh-map"])
    assert not (tmp_path / "never").exists()


def test_missing_optional_packages_stop_before_anything_is_written(tmp_path, monkeypatch):
    import importlib.util

    find_spec = importlib.util.find_spec
    monkeypatch.setattr(importlib.util, "find_spec", lambda name, *args: None if name == "numpyro" else find_spec(name, *args))
    out = tmp_path / "never"
    with pytest.raises(SystemExit, match=r"botorch-exp-2d1-mcmc needs numpyro \(pip install 'ubotorch\[botorch-mcmc\]'\)"):
        cli_main(["reproduce", "robust", "--problems", "peak1", "--runs", "1", "--out", str(out)])
    assert not out.exists()
    assert METHODS["botorch-exp-2d1-mcmc"].preset.hyperparameters == "mcmc"
    assert METHODS["botorch-exp-2d1"].preset.hyperparameters == "map"


def test_methods_keep_the_presets():
    assert METHODS["ubo-mcmc"].preset == PRESETS["ubo"]
    assert METHODS["bo-mcmc"].preset == PRESETS["bo"]
    assert method_preset("ubo") is PRESETS["ubo"]
    assert METHODS["ubo-qmc-map"].preset.rule == "qmc-32" and METHODS["ubo-incqmc-map"].preset.rule == "ut"
    with pytest.raises(ValueError, match="method must be one of"):
        method_preset("nope")


def test_incumbent_rule_changes_only_the_answer():
    bounds = torch.tensor([[0.0, 0.0], [1.0, 1.0]], dtype=torch.float64)
    default = BayesianOptimizer(bounds, PRESETS["ubo"], n_init=3, hyperparameters="map", input_noise_std=0.05)
    assert isinstance(default.transform, UnscentedTransform) and default.incumbent_transform is default.transform
    richer = BayesianOptimizer(bounds, PRESETS["ubo"], n_init=3, hyperparameters="map", input_noise_std=0.05,
                               incumbent_rule="qmc-256")
    assert richer.incumbent_transform.num_points == 256 and richer.transform.num_points == 5
    f = lambda x: float(torch.exp(-((x - 0.4) ** 2).sum() / 0.02))  # noqa: E731
    a, b = default.run(f, 2, progress=False), richer.run(f, 2, progress=False)
    assert torch.equal(a.X, b.X)  # the same proposals: the acquisition's rule is the same
    assert not torch.allclose(a.unscented_outcomes, b.unscented_outcomes)


def test_old_robustness_records_still_read():
    old = {"type": "robustness", "iteration": 0, "evaluations": 3, "incumbent": [0.1], "samples": 10, "mean": 1.0,
           "worst": 0.5, "std": 0.1, "seconds": 1.0}
    record = parse_record(old)
    assert isinstance(record, RobustnessRecord) and record.regret is None
    assert record.to_dict() == old  # and a record without regret writes the old layout

"""``ubotorch reproduce ablation`` at smoke size: variants pair with their base run by run."""
import json

from ubotorch.experiments.cli import main as cli_main
from ubotorch.experiments.studies.protocols import ABLATIONS, SYNTHETIC
from ubotorch.loop.records import JsonLines

SMOKE = ["--runs", "2", "--init", "3", "--iters", "1", "--workers", "1", "--quiet"]


def _evaluations(path):
    return [(r["x"], r["y"]) for r in JsonLines(path).read_raw() if r["type"] == "evaluation"]


def test_variants_are_their_base_with_one_switch():
    for name, protocol in ABLATIONS.items():
        base, _ = name.split("~")
        assert protocol.seed_problem == base
        if base in SYNTHETIC:
            changed = {k for k in protocol.loop if protocol.loop[k] != SYNTHETIC[base].loop.get(k)}
            assert changed <= {"sigma_point_boundary", "prior_mean", "lengthscale_prior_loc", "kappa", "ei_bias",
                               "optimizer", "burn_in"}, (name, changed)
    assert ABLATIONS["rkhs~no-reset"].loop["sigma_point_boundary"] == "none"
    assert ABLATIONS["rkhs~ours"].loop == SYNTHETIC["rkhs"].loop


def test_smoke_ablation_through_the_cli(tmp_path):
    out, reference = tmp_path / "ablation", tmp_path / "synthetic"
    args = ["reproduce", "ablation", "--problems", "rkhs~ours", "rkhs~no-reset", "rkhs~zero-mean", *SMOKE]
    assert cli_main([*args, "--out", str(out)]) == 0
    assert cli_main(["reproduce", "synthetic", "--function", "rkhs", *SMOKE, "--no-report", "--out", str(reference)]) == 0
    # The "ours" variant is the reproduction itself: same seeds, same evaluations.
    for method in ("bo", "ubo"):
        for run in range(2):
            stem = f"-{method}-{run:03d}.loop.jsonl"
            assert _evaluations(out / "runs" / f"rkhs~ours{stem}") == _evaluations(reference / "runs" / f"rkhs{stem}")
    # A UBO-only variant runs no BO; its initial design is the base's.
    assert not (out / "runs" / "rkhs~no-reset-bo-000.jsonl").exists()
    no_reset = _evaluations(out / "runs" / "rkhs~no-reset-ubo-000.loop.jsonl")
    assert no_reset[:3] == _evaluations(out / "runs" / "rkhs~ours-ubo-000.loop.jsonl")[:3]
    config = JsonLines(out / "runs" / "rkhs~no-reset-ubo-000.loop.jsonl").read_raw()[0]
    assert config["sigma_point_boundary"] == "none"
    report = json.loads((out / "ablations.json").read_text())
    assert set(report) == {"rkhs~no-reset", "rkhs~zero-mean"}
    assert set(report["rkhs~zero-mean"]) == {"bo", "ubo"} and set(report["rkhs~no-reset"]) == {"ubo"}
    assert report["rkhs~zero-mean"]["ubo"]["pairs"] == 2
    assert "GP prior mean 0" in (out / "ablations.md").read_text()

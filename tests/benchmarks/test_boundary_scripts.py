"""The boundary pilot and the re-score scripts: exact regrets, on tiny inputs."""
import json

import pytest
import torch

from ubotorch.experiments.studies import robust



def test_rescore_scores_the_final_answer_under_extend(script, tmp_path):
    # A fabricated finished run of Branin at the reset optimum: its extend regret is J*_extend - J_extend(x).
    u = torch.tensor(robust.robust_optimum("branin")[0], dtype=torch.float64)
    bounds = robust.FUNCTIONS["branin"][0].bounds
    x = (bounds[0] + u * (bounds[1] - bounds[0])).tolist()
    lines = [{"type": "spec"}, {"type": "robustness", "iteration": 1, "incumbent": x, "regret": 0.0},
             {"type": "done", "x_best": x}]
    (tmp_path / "branin-bo-map-000.jsonl").write_text("\n".join(map(json.dumps, lines)) + "\n")
    (tmp_path / "branin-bo-map-001.jsonl").write_text(json.dumps({"type": "spec"}) + "\n")  # unfinished: left out
    table = script("rescore_extend").rescore(tmp_path, ["bo-map"], "extend")
    row = table["branin"]["bo-map"]
    function = robust.FUNCTIONS["branin"][0]()
    exact = robust.robust_optimum("branin", "extend")[1] - float(function.expected(u.unsqueeze(0), 0.05, "extend")[0])
    assert row["runs"] == 1 and row["median_regret"] == pytest.approx(exact, rel=1e-12)
    assert row["median_regret"] > 0.5 and row["median_regret_reset"] == 0.0  # the edge answer is poor under extend


def test_pilot_runs_score_every_iteration(script):
    run = script("boundary_pilot").run_one("peak1", "ubo-continuous", 0, 2)
    assert len(run["regret"]) == 3 and run["final_regret"] == run["regret"][-1]
    assert all(value > -1e-5 for value in run["regret"])  # J* is the maximum (to its 6 stored digits)

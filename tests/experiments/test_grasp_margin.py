"""The main job's hold margin: ``ubotorch grasp --metric hold-margin`` records and prints it."""
import json

import pytest

from simulators.quality.hold_margin import HoldMarginScorer, HoldSettings
from ubotorch.experiments.cli import main as cli_main
from ubotorch.experiments.job.grasp_margin import cannot_hold_line, dropped_line, hold_record, margin_line

SMOKE = ["--init", "3", "--iters", "1", "--robustness-samples", "2", "--map-resolution", "0", "--validate", "0",
         "--quiet"]


@pytest.fixture(scope="module")
def glass_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("glass") / "out"
    assert cli_main(["grasp", "--object", "glass", "--metric", "hold-margin", *SMOKE, "--out", str(out)]) == 0
    return out


def test_result_records_the_margin_of_both_grasps(glass_run, capsys):
    result = json.loads((glass_run / "result.json").read_text())
    assert result["job"]["metric"] == "hold-margin"
    for record, quality in ((result["hold_margin"], result["quality"]),
                            (result["best_observed"]["hold_margin"], result["best_observed"]["quality"])):
        keys = {"alpha", "binding_load", "binding_joint", "capped", "holds", "mass_kg", "joint_torque_Nm"}
        assert keys <= set(record)
        # The job optimised the margin itself, so the nominal re-grasp gives the observed value.
        assert record["alpha"] == pytest.approx(quality, rel=1e-9, abs=1e-12)
        assert record["holds"] == (record["alpha"] >= 1.0)
        assert record["mass_kg"] == pytest.approx(0.0863, abs=5e-4)  # the glass at 850 kg/m^3


def test_printed_table_shows_the_margin(tmp_path, capsys):
    out = tmp_path / "out"
    assert cli_main(["grasp", "--object", "glass", "--metric", "hold-margin", *SMOKE, "--out", str(out)]) == 0
    printed = capsys.readouterr().out
    result = json.loads((out / "result.json").read_text())
    assert "hold margin (binding load, joint)" in printed
    assert margin_line(result["hold_margin"]) in printed
    # One line before the tables says when the answer cannot hold, and when no grasp tried can.
    answer_below, best_below = result["hold_margin"]["alpha"] < 1.0, result["best_observed"]["hold_margin"]["alpha"] < 1.0
    line = ("No grasp of this hand can hold the 86 g glass here" if best_below
            else "The answer cannot hold the 86 g glass")
    assert (line in printed) == answer_below
    if answer_below:
        assert printed.index(line) < printed.index("hold margin (binding load, joint)")


def test_a_simox_job_records_the_margin_too():
    from ubotorch.experiments.job.grasp_job import build_objective
    from ubotorch.experiments.job.grasp_options import GraspJobOptions

    objective = build_objective(GraspJobOptions(object="glass"))
    x = [0.432, 0.411]
    record = hold_record(objective, x)
    simulator = objective.simulator
    result = simulator.grasp(x)
    scorer = HoldMarginScorer(simulator.hand, simulator.mesh, HoldSettings())
    expected = scorer([c.link for c in result.contacts], [c.point for c in result.contacts],
                      [c.normal for c in result.contacts], result.joint_angles, simulator.link_pose(result.hand_pose)).hold
    assert record["alpha"] == pytest.approx(expected.alpha, rel=1e-9)
    assert record["binding_joint"] == expected.binding_joint


def test_cannot_hold_line():
    record = {"alpha": 0.4, "capped": False, "binding_load": "shake +z", "binding_joint": "l_hand_thumb_proximal_joint",
              "mass_kg": 0.592, "joint_torque_Nm": 0.2}
    line = cannot_hold_line(record, "bottle")
    assert line.startswith("The answer cannot hold the 592 g bottle") and "0.4 (shake +z, thumb_proximal)" in line
    assert cannot_hold_line({**record, "alpha": 1.2}, "bottle") is None
    assert cannot_hold_line({"error": "no volume"}, "mesh") is None and cannot_hold_line(None, "mesh") is None
    # A hold-margin job whose best grasp tried is below 1 too: no grasp tried holds, said as such.
    best = {**record, "alpha": 0.7, "binding_load": "weight"}
    line = cannot_hold_line(record, "drill", best, tried=100)
    assert line.startswith("No grasp of this hand can hold the 592 g drill here: the best of the 100 grasps tried")
    assert "0.7 (weight, thumb_proximal)" in line and "not a safe one" in line
    assert cannot_hold_line(record, "drill", {**best, "alpha": 1.5}, 100).startswith("The answer cannot hold")
    # The trials decide: an answer below 1 that held in most of them is not called unholdable.
    held = {"success_rate": 1.0, "held": 50, "trials": 50, "ci95": [0.93, 1.0]}
    line = cannot_hold_line(record, "bottle", best, 100, held)
    assert "held the 592 g bottle in 50 of 50" in line and "conservative" in line and "No grasp" not in line
    dropped = {**held, "success_rate": 0.2, "held": 10}
    assert cannot_hold_line(record, "bottle", best, 100, dropped).startswith("No grasp of this hand can hold")
    assert cannot_hold_line(record, "bottle", best, 100, {"error": "failed"}).startswith("No grasp")


def test_margin_line():
    base = {"capped": False, "binding_load": "shake +z", "binding_joint": "l_hand_thumb_distal_joint"}
    assert margin_line({**base, "alpha": 1.372}) == "1.37 (shake +z, thumb_distal)"
    assert margin_line({**base, "alpha": 0.0, "binding_joint": None}).startswith("0 (friction cannot resist shake +z")
    assert margin_line({**base, "alpha": 100.0, "capped": True}).startswith(">= 100")
    assert margin_line({"error": "no volume"}) == "not computed" and margin_line(None) == "n/a"


def test_dropped_line_says_when_most_trials_drop_the_answer_whatever_its_margin():
    record = {"alpha": 15.2, "capped": False, "binding_load": "shake +x", "binding_joint": "l_hand_medium_proximal_joint",
              "mass_kg": 0.206, "joint_torque_Nm": 0.2}
    dropped = {"success_rate": 0.0, "held": 0, "trials": 50, "ci95": [0.0, 0.0713]}
    line = dropped_line(dropped, record, "carton")
    assert line.startswith("The answer does not hold the carton") and "0 of 50" in line and "0-7 %" in line
    assert "hold margin is 15.2 (shake +x, medium_proximal)" in line
    assert "although" not in dropped_line(dropped, None, "carton")
    assert dropped_line({**dropped, "success_rate": 0.5, "held": 25}, record, "carton") is None
    assert dropped_line(None, record, "carton") is None and dropped_line({"error": "no volume"}, record, "c") is None

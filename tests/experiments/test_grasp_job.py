"""``ubotorch grasp`` end to end through the CLI, at smoke size: files, resume after a kill, failures."""
import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import trimesh

from ubotorch.evaluation import expected_under_noise
from ubotorch.experiments.cli import main as cli_main
from ubotorch.loop.records import JsonLines


def read_jsonl(path):
    return JsonLines(path).read_raw()

ROOT = Path(__file__).resolve().parents[2]
# Small enough for seconds per run; the drill's wrench space builds fastest of the four objects.
SMOKE = ["--init", "4", "--iters", "2", "--robustness-samples", "5", "--map-resolution", "6", "--quiet"]
# The lift-and-shake check of the answer is tested on drill_run; the other jobs leave it out.
NO_VALIDATION = ["--validate", "0"]
RESULT_KEYS = {"object", "method", "x_best", "hand_pose", "quality", "robustness", "best_observed", "evaluations",
               "seconds"}


def assert_real_png(path):
    import matplotlib.image

    data = Path(path).read_bytes()
    assert data[:8] == b"\x89PNG\r\n\x1a\n" and len(data) > 2000, path
    pixels = matplotlib.image.imread(path)
    assert np.unique(pixels.reshape(-1, pixels.shape[-1]), axis=0).shape[0] > 20, f"{path} is (nearly) uniform"


def evaluations(out):
    return [(r["x"], r["y"]) for r in read_jsonl(out / "history.jsonl") if r["type"] == "evaluation"]


@pytest.fixture(scope="module")
def mesh_file(tmp_path_factory):
    # A 6 x 4 x 10 cm box, about the size of the objects the iCub hand grasps.
    path = tmp_path_factory.mktemp("mesh") / "box.stl"
    trimesh.creation.box(extents=(0.06, 0.04, 0.10)).export(path)
    return path


@pytest.fixture(scope="module")
def drill_run(tmp_path_factory):
    out = tmp_path_factory.mktemp("drill") / "out"
    assert cli_main(["grasp", "--object", "drill", "--method", "ubo", *SMOKE, "--validate", "10", "--out", str(out)]) == 0
    return out


def test_builtin_object_writes_every_file(drill_run):
    result = json.loads((drill_run / "result.json").read_text())
    assert RESULT_KEYS <= set(result)
    assert result["object"] == "drill" and result["method"] == "ubo" and result["evaluations"] == 6
    assert set(result["robustness"]) >= {"mean", "worst", "std"} and result["robustness"]["samples"] == 5
    assert set(result["best_observed"]) >= {"x", "hand_pose", "quality", "robustness", "predicted_uo"}
    assert np.array(result["hand_pose"]).shape == (4, 4)
    assert len(evaluations(drill_run)) == 6
    for name in ("convergence.png", "grasp.png", "quality_map.png"):
        assert_real_png(drill_run / name)


def usage_error(args, capsys):
    """The one-line error (argparse's exit status 2) of a command that must be refused."""
    with pytest.raises(SystemExit) as exit_info:
        cli_main(args)
    assert exit_info.value.code == 2
    lines = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    assert len(lines) == 1, lines
    return lines[0]


def test_existing_history_needs_resume(drill_run, capsys):
    assert "--resume" in usage_error(["grasp", "--object", "drill", *SMOKE, "--out", str(drill_run)], capsys)


def test_resume_with_other_options_is_refused(drill_run, capsys):
    args = ["grasp", "--object", "drill", "--method", "bo", *SMOKE, "--out", str(drill_run), "--resume"]
    assert "--method 'ubo' -> 'bo'" in usage_error(args, capsys)


def test_result_reports_low_quantiles_and_force_closure(drill_run):
    result = json.loads((drill_run / "result.json").read_text())
    for grasp in (result, result["best_observed"]):
        figures = grasp["robustness"]
        assert figures["worst"] <= figures["cvar10"] <= figures["q10"] <= figures["mean"] + 1e-12
        assert 0.0 <= figures["force_closure"] <= 1.0
    assert result["robust_optimum"]["resolution"] == 6


@pytest.mark.parametrize("options, flag", [
    (["--input-noise", "-0.1"], "--input-noise"),
    (["--iters", "-3"], "--iters"),
    (["--facet", "7"], "--facet"),
    (["--object", "teapot"], "--object"),
    (["--acquisition", "no-such-acquisition"], "--acquisition"),
    (["--plugin", "missing_plugin.py"], "--plugin"),
    (["--placement", "around"], "--placement"),
    (["--approach", "slam"], "--approach"),
])
def test_bad_option_is_one_line_naming_it_and_writes_nothing(options, flag, tmp_path, capsys):
    out = tmp_path / "out"
    line = usage_error(["grasp", *SMOKE, *options, "--out", str(out)], capsys)
    assert flag in line
    others = {"--input-noise", "--iters", "--facet", "--object", "--acquisition", "--plugin", "--placement",
              "--approach"} - {flag}
    assert not any(other in line for other in others), "only the broken option is named"
    assert not out.exists()


def test_the_side_wrap_placement_is_the_rules(mesh_file):
    from simulators.objects.resolve import resolve_object
    from simulators.objects.placement_rules import side_wrap_placement
    from ubotorch.experiments.job.grasp_job import build_objective
    from ubotorch.experiments.job.grasp_options import GraspJobOptions

    rule = side_wrap_placement(resolve_object(str(mesh_file))[2])
    simulator = build_objective(GraspJobOptions(object=str(mesh_file), placement="side-wrap")).simulator
    assert (simulator.facet, simulator.thumb) == (rule.facet, rule.thumb) != (0, 0)


def test_the_guarded_approach_reaches_the_simulator(mesh_file):
    from ubotorch.experiments.job.grasp_job import build_objective
    from ubotorch.experiments.job.grasp_options import GraspJobOptions

    assert build_objective(GraspJobOptions(object=str(mesh_file))).simulator.placement.approach == "fixed"
    guarded = build_objective(GraspJobOptions(object="bottle", approach="contact")).simulator.placement
    assert guarded == build_objective(GraspJobOptions(object="bottle")).simulator.placement.override(approach="contact")


@pytest.mark.parametrize("flag, value", [("--placement", "side-wrap"), ("--approach", "contact")])
def test_a_placement_option_is_recorded_and_kept_on_resume(flag, value, mesh_file, tmp_path, capsys):
    out = tmp_path / "job"
    args = ["grasp", "--object", str(mesh_file), flag, value, *SMOKE, *NO_VALIDATION, "--out", str(out)]
    assert cli_main(args) == 0
    assert json.loads((out / "job.json").read_text())[flag[2:]] == value
    assert f"{flag} {value!r} -> None" in usage_error(
        ["grasp", "--object", str(mesh_file), *SMOKE, *NO_VALIDATION, "--out", str(out), "--resume"], capsys)
    assert cli_main([*args, "--resume"]) == 0


def test_out_that_cannot_be_a_folder_is_refused(tmp_path, capsys):
    a_file = tmp_path / "taken"
    a_file.write_text("")
    for out in (a_file, a_file / "below"):
        assert "--out" in usage_error(["grasp", *SMOKE, "--out", str(out)], capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["taken"]


def test_mesh_file_in_three_dimensions(mesh_file, tmp_path, capsys):
    out = tmp_path / "box"
    args = ["grasp", "--object", str(mesh_file), "--method", "bo", "--dims", "3", *SMOKE, *NO_VALIDATION,
            "--out", str(out)]
    assert cli_main(args) == 0
    result = json.loads((out / "result.json").read_text())
    assert result["object"] == "box" and len(result["x_best"]) == 3
    # BO's answer is its best observation.
    assert result["x_best"] == result["best_observed"]["x"]
    assert_real_png(out / "grasp.png")
    assert not (out / "quality_map.png").exists(), "the map is for 2 dimensions only"
    printed = capsys.readouterr().out
    assert "best single observation" in printed and "worst over 5 grasps" in printed


def test_bad_object_fails_before_any_simulation(tmp_path, monkeypatch, capsys):
    from simulators.grasp.pybullet_sim import PyBulletGraspSimulator

    def no_grasp(*args, **kwargs):
        raise AssertionError("a grasp was simulated")

    monkeypatch.setattr(PyBulletGraspSimulator, "grasp", no_grasp)
    broken = tmp_path / "broken.stl"
    broken.write_text("not a mesh")
    open_surface = tmp_path / "open.stl"
    box = trimesh.creation.box(extents=(0.05, 0.05, 0.05))
    trimesh.Trimesh(box.vertices, box.faces[:-2]).export(open_surface)  # one side missing
    for bad, message in ((tmp_path / "missing.stl", "not found"), (broken, "mesh"), (open_surface, "watertight")):
        out = tmp_path / f"out-{bad.stem}"
        with pytest.raises(SystemExit) as exit_info:
            cli_main(["grasp", "--object", str(bad), *SMOKE, "--out", str(out)])
        assert exit_info.value.code == 2 and message in capsys.readouterr().err
        assert not out.exists(), "nothing is written before the options and the mesh are checked"


def test_killed_run_resumes_to_the_same_evaluations(mesh_file, tmp_path):
    args = ["grasp", "--object", str(mesh_file), "--init", "4", "--iters", "4", "--robustness-samples", "3",
            "--map-resolution", "0", "--quiet", *NO_VALIDATION]
    reference = tmp_path / "reference"
    assert cli_main([*args, "--out", str(reference)]) == 0

    killed = tmp_path / "killed"
    env = {**os.environ, "PYTHONPATH": f"{ROOT}{os.pathsep}{os.environ.get('PYTHONPATH', '')}"}
    process = subprocess.Popen([sys.executable, "-m", "ubotorch.experiments.cli", *args, "--out", str(killed)], env=env,
                               cwd=ROOT, start_new_session=True, stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL)
    deadline = time.time() + 120
    try:
        # Kill during the BO iterations: after the initial design and one iteration.
        while process.poll() is None and time.time() < deadline:
            if (killed / "history.jsonl").exists() and len(evaluations(killed)) >= 5:
                break
            time.sleep(0.05)
    finally:
        os.killpg(process.pid, signal.SIGKILL)
        process.wait()
    assert 5 <= len(evaluations(killed)) < 8, "the run must be killed mid-way"
    assert not (killed / "result.json").exists()
    assert cli_main([*args, "--out", str(killed), "--resume"]) == 0
    assert evaluations(killed) == evaluations(reference)
    result, expected = (json.loads((d / "result.json").read_text()) for d in (killed, reference))
    assert result["x_best"] == expected["x_best"] and result["robustness"] == expected["robustness"]


def test_failed_simulation_is_recorded_and_the_run_goes_on(tmp_path, monkeypatch):
    from simulators.grasp.pybullet_sim import PyBulletGraspSimulator

    grasp, calls = PyBulletGraspSimulator.grasp, []

    def flaky(self, params):
        calls.append(1)
        if len(calls) == 2:  # the second evaluation of the initial design
            raise RuntimeError("injected simulator failure")
        return grasp(self, params)

    monkeypatch.setattr(PyBulletGraspSimulator, "grasp", flaky)
    out = tmp_path / "flaky"
    assert cli_main(["grasp", "--object", "drill", *SMOKE, "--map-resolution", "0", *NO_VALIDATION,
                     "--out", str(out)]) == 0
    records = [r for r in read_jsonl(out / "history.jsonl") if r["type"] == "evaluation"]
    assert len(records) == 6
    failed = [r for r in records if r["failed"]]
    assert len(failed) == 1 and failed[0]["index"] == 1 and "injected" in failed[0]["error"]
    result = json.loads((out / "result.json").read_text())
    assert result["evaluations"] == 6 and result["failed"] == [{"index": 1, "error": failed[0]["error"]}]


def _monte_carlo_on_cells(values, row, column, std, rule, rng, samples=400_000):
    """E q(x + eps) at a cell centre by sampling, with the boundary ``rule`` ("reset" or "clamp")."""
    n = values.shape[0]
    centre = np.array([(column + 0.5) / n, (row + 0.5) / n])
    points = centre + std * rng.standard_normal((samples, 2))
    if rule == "reset":  # the protocol: a coordinate leaving [0, 1] is reset to the query's
        points = np.where((points < 0) | (points > 1), centre, points)
    else:
        points = np.clip(points, 0.0, 1.0)
    cells = np.minimum((points * n).astype(int), n - 1)
    return values[cells[:, 1], cells[:, 0]].mean()


def test_expected_under_noise_matches_monte_carlo_at_edges_and_corners():
    # Edge and corner cells are where the boundary rule matters (these values feed the "% of
    # robust optimum" figures): a clamp-style kernel must fail here, the protocol's rule pass.
    rng = np.random.default_rng(0)
    n, std = 8, 0.1
    values = rng.random((n, n))
    values[0, :] += 2.0  # a bright bottom row and left column tell reset from clamp apart
    values[:, 0] += 2.0
    expected = expected_under_noise(values, std)
    cells = [(0, 0), (0, 7), (7, 0), (7, 7), (0, 3), (4, 0), (7, 4), (3, 7), (1, 1), (1, 4), (5, 1), (5, 2)]
    for row, column in cells:
        reset = _monte_carlo_on_cells(values, row, column, std, "reset", rng)
        assert expected[row, column] == pytest.approx(reset, abs=6e-3), (row, column)
    # The check has teeth: next to the bright edges (where clamping lands on the edge cell and the
    # reset stays put) the clamp rule differs by far more than the tolerance.
    for row, column in ((1, 1), (1, 4), (5, 1)):
        clamp = _monte_carlo_on_cells(values, row, column, std, "clamp", rng)
        assert abs(clamp - expected[row, column]) > 0.03, (row, column)
    assert np.allclose(expected_under_noise(values, 0.0), values)
    assert np.allclose(expected_under_noise(np.ones((5, 7)), 0.2), 1.0)  # probabilities sum to one


PLUGIN = '''
from torch import nn
from ubotorch.acquisition import Unscented, register_acquisition


@register_acquisition("test-plugin-lcb")
class LowerBound(nn.Module):
    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, X):
        mean, variance = self.model.posterior(X.squeeze(-2))
        return (mean - 2.0 * variance.clamp_min(1e-12).sqrt()).mean(0)
'''


def test_plugin_acquisition_runs_from_the_cli(tmp_path):
    from ubotorch.acquisition import available_acquisitions, unregister_acquisition

    plugin = tmp_path / "my_acquisition.py"
    plugin.write_text(PLUGIN)
    out = tmp_path / "plugin-run"
    args = ["grasp", "--object", "drill", *SMOKE, "--map-resolution", "0", *NO_VALIDATION, "--plugin", str(plugin),
            "--acquisition", "test-plugin-lcb", "--out", str(out)]
    try:
        assert cli_main(args) == 0
        assert "test-plugin-lcb" in available_acquisitions()
    finally:
        unregister_acquisition("test-plugin-lcb")
    config = read_jsonl(out / "history.jsonl")[0]
    assert config["acquisition"] == "test-plugin-lcb" and config["incumbent"] == "unscented"
    assert json.loads((out / "result.json").read_text())["acquisition"] == "test-plugin-lcb"


def test_the_job_lifts_and_shakes_its_answer_and_validate_extends_those_trials(drill_run, capsys):
    result = json.loads((drill_run / "result.json").read_text())
    validation = result["validation"]
    assert validation["trials"] == 10 and validation["x"] == result["x_best"]
    assert validation["noise"] == result["job"]["input_noise"] and validation["seed"] == result["job"]["seed"]
    assert validation["ci95"][0] <= validation["success_rate"] <= validation["ci95"][1]
    assert set(validation["nominal"]) >= {"held", "displacement", "quality"}
    assert_real_png(drill_run / "lift_and_shake.png")
    trials = read_jsonl(drill_run / "validation.jsonl")
    assert len(trials) == 11 and trials[0]["type"] == "validation"
    # ubotorch validate on the job's folder reuses the job's ten trials and adds two.
    assert cli_main(["validate", str(drill_run), "--trials", "12", "--no-pictures", "--quiet"]) == 0
    assert read_jsonl(drill_run / "validation.jsonl")[:11] == trials
    assert json.loads((drill_run / "validation.json").read_text())["trials"] == 12
    assert "held" in capsys.readouterr().out


def test_validate_zero_turns_the_lift_and_shake_off_and_a_negative_count_is_refused(mesh_file, tmp_path, capsys):
    assert "--validate must be >= 0" in usage_error(["grasp", *SMOKE, "--validate", "-1", "--out",
                                                     str(tmp_path / "refused")], capsys)
    assert not (tmp_path / "refused").exists()
    out = tmp_path / "off"
    assert cli_main(["grasp", "--object", str(mesh_file), *SMOKE, "--map-resolution", "0", "--validate", "0",
                     "--out", str(out)]) == 0
    assert json.loads((out / "result.json").read_text())["validation"] is None
    assert not (out / "lift_and_shake.png").exists() and not (out / "validation.jsonl").exists()
    assert "lift and shake" not in capsys.readouterr().out

"""``ubotorch validate``: the Wilson interval and the correlation in closed form, trials that resume
like the reproductions, the run-folder mode's per-object BO vs UBO rates and paired Wilcoxon test,
and one-line errors before anything is written."""
import json

import numpy as np
import pytest
import trimesh
from scipy import stats

import ubotorch.experiments.framework.spec as spec_module
from simulators.dynamic import DynamicOutcome, LiftAndShake
from ubotorch.experiments.validation import validate
from ubotorch.experiments.cli import main as cli_main
from ubotorch.experiments.validation.validate import (ValidationInputError, point_biserial, run_trials, trial_params,
                                           validate_runs, wilson_interval)
from ubotorch.loop.records import JsonLines


class FakeValidator:
    """A validator without PyBullet: held when the first parameter is above 0.5; counts its trials."""

    def __init__(self, simulator=None, protocol=None, cache_dir=None):
        self.simulator = simulator
        self.protocol = protocol or LiftAndShake()
        self.mass, self.frames, self.calls = 0.1, [], 0

    def trial(self, params):
        self.calls += 1
        x = float(params[0])
        return DynamicOutcome(x > 0.5, 0.001, 1.0, 0.01, x > 0.5, 0.1, quality=x, force_closure=True, num_contacts=5)

    def close(self):
        pass


def test_wilson_interval_closed_forms():
    z = 1.959963984540054
    assert wilson_interval(0, 10) == pytest.approx((0.0, z * z / (10 + z * z)))
    assert wilson_interval(10, 10) == pytest.approx((10 / (10 + z * z), 1.0))
    low, high = wilson_interval(4, 10)
    assert low < 0.4 < high and (low, high) == pytest.approx((0.16818, 0.68733), abs=1e-5)
    assert wilson_interval(3, 10) == pytest.approx(tuple(1 - v for v in reversed(wilson_interval(7, 10))))
    with pytest.raises(ValueError, match="successes"):
        wilson_interval(11, 10)


def test_point_biserial_is_scipys_and_none_when_constant():
    held = [True, False, True, True, False, False]
    quality = [0.4, 0.1, 0.35, 0.2, 0.15, 0.3]
    assert point_biserial(held, quality) == pytest.approx(stats.pointbiserialr(held, quality).statistic)
    assert point_biserial([True] * 3, [0.1, 0.2, 0.3]) is None and point_biserial(held, [0.2] * 6) is None


def test_each_trial_has_its_own_draw_and_follows_the_reset_rule():
    x = [0.5, 0.99]
    first = [trial_params(x, 0.03, 7, i) for i in range(4)]
    assert all(np.array_equal(trial_params(x, 0.03, 7, i), first[i]) for i in range(4))
    assert not np.array_equal(first[0], first[1])
    assert np.array_equal(trial_params(x, 0.0, 7, 3), np.array(x))
    near_edge = np.array([trial_params(x, 0.5, 7, i).numpy() for i in range(50)])
    assert np.all((near_edge >= 0) & (near_edge <= 1)) and np.any(near_edge[:, 1] == 0.99)  # reset, not clipped
    landed = np.array([trial_params(x, 0.5, 7, i, boundary="extend").numpy() for i in range(50)])
    assert np.any(landed[:, 1] > 1) and np.any(landed < 0)  # where the noise lands


def test_trials_resume_from_their_file_and_another_validation_is_refused(tmp_path):
    path, validator = tmp_path / "trials.jsonl", FakeValidator()
    first = run_trials(validator, [0.5, 0.5], 0.2, 3, 11, path)
    assert validator.calls == 3 and len(JsonLines(path).read_raw()) == 4
    with open(path, "a") as handle:
        handle.write('{"type": "trial", "ind')  # a kill tore the last line
    more = run_trials(validator, [0.5, 0.5], 0.2, 5, 11, path)
    assert validator.calls == 5 and more[:3] == first and [r["index"] for r in more] == list(range(5))
    assert run_trials(validator, [0.5, 0.5], 0.2, 2, 11, path) == first[:2] and validator.calls == 5
    before = path.read_text()
    with pytest.raises(ValidationInputError, match="noise"):
        run_trials(validator, [0.5, 0.5], 0.1, 5, 11, path)
    assert path.read_text() == before
    fresh = run_trials(validator, [0.5, 0.5], 0.1, 2, 11, path, restart=True)
    assert len(fresh) == 2 and JsonLines(path).read_raw()[0]["noise"] == 0.1


def _reproduction(folder, rates, loop_options=None):
    """A reproduction folder whose run ``r`` of ``method`` answers x = (rates[method][r], 0.5)."""
    runs = folder / "runs"
    runs.mkdir(parents=True)
    for method, answers in rates.items():
        for run, x0 in enumerate(answers):
            log = JsonLines(runs / f"glass-{method}-{run:03d}.jsonl")
            spec = {"problem": "glass", "method": method, "run": run, "factory": "fake:make_problem",
                    "input_noise_std": 0.2, "base_seed": 0, **({} if loop_options is None else
                                                               {"loop_options": loop_options})}
            log.append({"type": "spec", "spec": spec})
            log.append({"type": "done", "evaluations": 10, "failed": 0, "iterations": 5, "seconds": 1.0,
                        "x_best": [x0, 0.5], "final": {"mean": 0.3, "worst": 0.1, "std": 0.1}})


@pytest.fixture
def fake_problems(monkeypatch):
    import simulators

    class Objective:
        simulator = type("Simulator", (), {"object_name": "glass"})()

    made = []
    monkeypatch.setattr(spec_module, "load_problem", lambda factory, name: made.append(name) or
                        type("Problem", (), {"objective": Objective()})())
    validators = []

    def make(engine, *args, **kwargs):
        assert engine == "pybullet"
        validators.append(FakeValidator(*args, **kwargs))
        return validators[-1]

    monkeypatch.setattr(simulators, "make_validator", make)
    return validators


def test_run_folder_mode_pairs_bo_and_ubo_by_run_and_resumes(tmp_path, fake_problems):
    rates = {"bo": [0.45, 0.5, 0.52, 0.3, 0.48, 0.55], "ubo": [0.7, 0.6, 0.65, 0.8, 0.62, 0.58]}
    _reproduction(tmp_path, rates)
    summary = validate_runs(tmp_path, trials=8, seed=3)
    methods = summary["problems"]["glass"]["methods"]
    assert set(methods) == {"bo", "ubo"} and len(methods["ubo"]["runs"]) == 6
    bo = [methods["bo"]["runs"][r] for r in range(6)]
    ubo = [methods["ubo"]["runs"][r] for r in range(6)]
    assert all(0 <= v <= 1 for v in bo + ubo) and np.mean(ubo) > np.mean(bo)
    test = summary["problems"]["glass"]["ubo_vs_bo"]
    assert test["pairs"] == 6 and test["wilcoxon_p"] == pytest.approx(stats.wilcoxon(ubo, bo).pvalue)
    assert json.loads((tmp_path / "validation.json").read_text())["problems"]["glass"]["ubo_vs_bo"] == test
    assert len(list((tmp_path / "validation").glob("glass-*.jsonl"))) == 12
    assert (tmp_path / "validation.png").stat().st_size > 5000  # the figure of the rates
    # The same perturbations for BO and UBO of one run: their trial parameters differ only by the answers.
    bo0 = JsonLines(tmp_path / "validation" / "glass-bo-000.jsonl").read_raw()[1:]
    ubo0 = JsonLines(tmp_path / "validation" / "glass-ubo-000.jsonl").read_raw()[1:]
    assert [r["params"][1] for r in bo0] == [r["params"][1] for r in ubo0]
    again = validate_runs(tmp_path, trials=8, seed=3)
    assert sum(v.calls for v in fake_problems[1:]) == 0 and again["problems"] == summary["problems"]


def test_arms_named_otherwise_are_paired_and_tabled_by_name(tmp_path, fake_problems):
    from ubotorch.experiments.reporting.study_tables import validation_table

    rates = {"bo-mcmc": [0.45, 0.5, 0.52, 0.3], "ubo-auto-mcmc": [0.7, 0.6, 0.65, 0.8]}
    _reproduction(tmp_path, rates)
    summary = validate_runs(tmp_path, trials=6, seed=1)
    entry = summary["problems"]["glass"]
    bo = [entry["methods"]["bo-mcmc"]["runs"][r] for r in range(4)]
    ubo = [entry["methods"]["ubo-auto-mcmc"]["runs"][r] for r in range(4)]
    assert entry["ubo_vs_bo"]["pairs"] == 4
    assert entry["ubo_vs_bo"]["mean_difference"] == pytest.approx(np.mean(np.subtract(ubo, bo)))
    table = "\n".join(validation_table(summary, {}))
    assert "BO is the arm `bo-mcmc`, UBO the arm `ubo-auto-mcmc`." in table
    assert f"{100 * np.mean(ubo):.1f} %" in table


def test_the_trials_follow_each_runs_boundary_model(tmp_path, fake_problems):
    rates = {"bo-mcmc": [0.95, 0.9], "ubo-auto-mcmc": [0.97, 0.92]}
    _reproduction(tmp_path / "extend", rates, {"boundary": "extend"})
    _reproduction(tmp_path / "reset", rates)
    validate_runs(tmp_path / "extend", trials=30, seed=1)
    validate_runs(tmp_path / "reset", trials=30, seed=1)
    extend = JsonLines(tmp_path / "extend" / "validation" / "glass-bo-mcmc-000.jsonl").read_raw()
    reset = JsonLines(tmp_path / "reset" / "validation" / "glass-bo-mcmc-000.jsonl").read_raw()
    assert extend[0]["boundary"] == "extend" and "boundary" not in reset[0]  # older files keep their header
    landed = np.array([r["params"] for r in extend[1:]])
    kept = np.array([r["params"] for r in reset[1:]])
    assert np.any(landed > 1) and np.all((kept >= 0) & (kept <= 1))
    inside = np.all((landed >= 0) & (landed <= 1), axis=1)
    assert np.array_equal(landed[inside], kept[inside])  # the same draws where no coordinate left the box


def test_run_folder_without_finished_runs_is_refused(tmp_path):
    (tmp_path / "runs").mkdir()
    JsonLines(tmp_path / "runs" / "glass-bo-000.jsonl").append({"type": "spec", "spec": {"problem": "glass"}})
    with pytest.raises(ValidationInputError, match="no finished run"):
        validate_runs(tmp_path, trials=2)


@pytest.fixture(scope="module")
def box_job(tmp_path_factory):
    """A main job's folder, as ``ubotorch grasp`` leaves it, on a 6 x 4 x 10 cm box (quick to set up)."""
    folder = tmp_path_factory.mktemp("job")
    mesh = folder / "box.stl"
    trimesh.creation.box(extents=(0.06, 0.04, 0.10)).export(mesh)
    job = {"object": str(mesh), "method": "ubo", "dims": 2, "facet": None, "thumb": None, "init": 4,
           "input_noise": 0.03, "metric": "simox", "seed": 5, "noise": None}
    (folder / "result.json").write_text(json.dumps({"object": "box", "method": "ubo", "job": job,
                                                    "x_best": [0.5, 0.5]}))
    return folder


def usage_error(args, capsys):
    """The one error line of a refused command (argparse's exit status 2)."""
    with pytest.raises(SystemExit, match="^2$"):
        cli_main(args)
    (line,) = [line for line in capsys.readouterr().err.splitlines() if "error:" in line]
    return line


def test_validate_a_job_writes_its_files_and_extends_its_trials(box_job, monkeypatch, tmp_path):
    monkeypatch.setenv("UBOTORCH_VHACD_CACHE", str(tmp_path))
    assert cli_main(["validate", str(box_job), "--trials", "3", "--quiet"]) == 0
    summary = json.loads((box_job / "validation.json").read_text())
    assert summary["trials"] == 3 and summary["noise"] == 0.03 and summary["seed"] == 5
    assert 0 <= summary["ci95"][0] <= summary["success_rate"] <= summary["ci95"][1] <= 1
    assert (box_job / "lift_and_shake.png").stat().st_size > 2000
    lines = JsonLines(box_job / "validation.jsonl").read_raw()
    assert len(lines) == 4
    calls = []
    real = validate.run_trials

    def counting(validator, *args, **kwargs):
        trial = validator.trial
        validator.trial = lambda params: calls.append(1) or trial(params)
        return real(validator, *args, **kwargs)

    monkeypatch.setattr(validate, "run_trials", counting)
    assert cli_main(["validate", str(box_job / "result.json"), "--trials", "4", "--no-pictures", "--quiet"]) == 0
    assert len(calls) == 2  # one new noisy trial, and the answer's own
    assert JsonLines(box_job / "validation.jsonl").read_raw()[:4] == lines
    # A changed protocol constant is another validation: written elsewhere, recorded in its header.
    other = tmp_path / "stronger"
    assert cli_main(["validate", str(box_job), "--trials", "1", "--no-pictures", "--quiet", "--out", str(other),
                     "--protocol", "joint_torque=0.4", "--protocol", "shake_axes=x,y"]) == 0
    protocol = json.loads((other / "validation.json").read_text())["protocol"]
    assert protocol["joint_torque"] == 0.4 and protocol["shake_axes"] == ["x", "y"]


@pytest.mark.parametrize("args, message", [
    (["--trials", "0"], "--trials must be >= 1"),
    (["--noise", "nan"], "--noise must be a finite number >= 0"),
    (["--noise", "-0.1"], "--noise must be a finite number >= 0"),
    (["--protocol", "grip=3"], "expected FIELD=VALUE with FIELD one of density"),
    (["--protocol", "joint_torque=strong"], "joint_torque must be a number"),
    (["--protocol", "joint_torque=-1"], "joint_torque must be a positive finite number"),
])
def test_bad_options_are_one_line_and_write_nothing(box_job, args, message, capsys, tmp_path):
    out = tmp_path / "out"
    assert message in usage_error(["validate", str(box_job), *args, "--out", str(out)], capsys)
    assert not out.exists()


def test_a_path_that_is_no_result_nor_reproduction_is_refused(tmp_path, capsys):
    assert "does not exist" in usage_error(["validate", str(tmp_path / "missing")], capsys)
    assert "neither a ubotorch grasp output" in usage_error(["validate", str(tmp_path)], capsys)
    (tmp_path / "result.json").write_text("{not json")
    assert "cannot read" in usage_error(["validate", str(tmp_path)], capsys)
    assert list(tmp_path.iterdir()) == [tmp_path / "result.json"]


def test_trials_of_another_validation_are_refused_and_kept(box_job, tmp_path, capsys, monkeypatch):
    monkeypatch.setenv("UBOTORCH_VHACD_CACHE", str(tmp_path / "cache"))
    out = tmp_path / "other"
    out.mkdir()
    other = json.dumps({"type": "validation", "x": [0.1, 0.1]}) + "\n"
    (out / "validation.jsonl").write_text(other)
    assert "holds another validation" in usage_error(
        ["validate", str(box_job), "--trials", "2", "--out", str(out), "--quiet"], capsys)
    assert [p.name for p in out.iterdir()] == ["validation.jsonl"] and (out / "validation.jsonl").read_text() == other


def test_a_problem_with_a_pose_noise_is_validated_under_it(tmp_path, fake_problems, monkeypatch):
    """A problem's ``pose_noise`` replaces the isotropic draws: its trials come from the physical perturbation."""

    class Perturbation:
        noise = "--noise joints:0.5deg (6-DoF palm errors)"

        def __init__(self):
            self.indices = []

        def __call__(self, validator, x, seed, index):
            self.indices.append(index)
            return {"params": list(x), "hand_pose": [[1.0]]}, validator.trial(x)

    drawn = []
    from ubotorch.experiments.validation import physical_trials

    monkeypatch.setattr(physical_trials, "of_problem", lambda simulator, noise: drawn.append(noise) or Perturbation())
    made = spec_module.load_problem
    monkeypatch.setattr(spec_module, "load_problem", lambda factory, name: type(
        "Problem", (), {"objective": made(factory, name).objective, "pose_noise": "joints:0.5deg"})())
    _reproduction(tmp_path, {"bo": [0.3, 0.4], "ubo": [0.7, 0.8]})
    summary = validate_runs(tmp_path, trials=3, seed=1)
    assert drawn == ["joints:0.5deg"]  # one perturbation per problem
    assert summary["problems"]["glass"]["noise"] == Perturbation.noise
    header, *trials = JsonLines(tmp_path / "validation" / "glass-ubo-001.jsonl").read_raw()
    assert header["noise"] == Perturbation.noise and [t["index"] for t in trials] == [0, 1, 2]
    assert all(t["hand_pose"] == [[1.0]] for t in trials)
    assert summary["problems"]["glass"]["methods"]["ubo"]["mean"] == 1.0  # the answer itself, x0 > 0.5


def test_workers_give_the_same_trials_and_summary(tmp_path, monkeypatch):
    """Answers validated by a pool of processes: the same trial files and validation.json as in one process."""
    from ubotorch.experiments.validation import answer_trials

    monkeypatch.setattr(answer_trials, "CHUNK", 1)  # one task per answer, finishing in any order
    folders = [tmp_path / "single", tmp_path / "pooled"]
    for folder in folders:
        runs = folder / "runs"
        runs.mkdir(parents=True)
        for method, x in (("bo", [0.4, 0.5]), ("ubo", [0.45, 0.55])):
            log = JsonLines(runs / f"glass-{method}-000.jsonl")
            log.append({"type": "spec", "spec": {"problem": "glass", "method": method, "run": 0, "base_seed": 0,
                                                 "factory": "ubotorch.experiments.studies.grasp:make_problem",
                                                 "input_noise_std": 0.03}})
            log.append({"type": "done", "evaluations": 1, "failed": 0, "iterations": 0, "seconds": 0.0, "x_best": x,
                        "final": {"mean": 0.0, "worst": 0.0, "std": 0.0}})
    one = validate_runs(folders[0], trials=2, seed=1)
    pooled = validate_runs(folders[1], trials=2, seed=1, workers=2)
    assert pooled == one
    for name in ("glass-bo-000.jsonl", "glass-ubo-000.jsonl"):
        strip = lambda lines: [{k: v for k, v in r.items() if k != "seconds"} for r in lines]  # noqa: E731
        assert strip(JsonLines(folders[1] / "validation" / name).read_raw()) == \
            strip(JsonLines(folders[0] / "validation" / name).read_raw())

import json
import os
import signal
import subprocess
import sys
import textwrap

import pytest
import torch

from ubotorch import BayesianOptimizer, RKHS, GaussianMixture
from ubotorch.loop.config import PRESETS
from ubotorch.acquisition import ExpectedImprovement

FAST = dict(num_samples=4, burn_in=10, num_restarts=4, raw_samples=64)


def test_user_bounds_are_normalised_and_respected():
    bounds = torch.tensor([[10.0, -5.0], [20.0, 5.0]])
    f = GaussianMixture()

    def objective(x):  # the user's units -> the unit cube of the test function
        return f((x - bounds[0]) / (bounds[1] - bounds[0]))

    for incumbent in ("unscented", "continuous"):
        opt = BayesianOptimizer(bounds, n_init=4, seed=0, input_noise_std=0.1, hyperparameters="map",
                                incumbent=incumbent, **FAST)
        result = opt.run(objective, 3, progress=False)
        assert result.X.shape == (7, 2) and result.Y.shape == (7,)
        assert torch.all(result.X >= bounds[0]) and torch.all(result.X <= bounds[1])
        assert result.x_best.shape == (2,)
        assert torch.all(result.x_best >= bounds[0]) and torch.all(result.x_best <= bounds[1])
    assert not any(torch.equal(result.x_best, x) for x in result.X)  # the continuous answer: not a point tried
    opt = BayesianOptimizer(bounds, n_init=4, seed=0, input_noise_std=0.1, hyperparameters="map",
                            incumbent="unscented", **FAST)
    assert any(torch.equal(opt.run(objective, 3, progress=False).x_best, x) for x in result.X)  # an observed point
    record = result.history[-1]
    for key in ("x", "y", "incumbent", "incumbent_uo", "fit_seconds", "acq_seconds", "phase"):
        assert key in record
    assert record["phase"] == "bo" and record["incumbent_uo"] is not None


def test_ask_tell_and_minimisation():
    f = RKHS()
    opt = BayesianOptimizer(f.bounds, acquisition="ei", incumbent="best", maximize=False, n_init=3, seed=1, **FAST)
    for _ in range(6):
        x = opt.ask()
        opt.tell(x, f(x))
    result = opt.result()
    assert result.Y.min().item() == pytest.approx(f(result.x_best).item())


def test_constant_observations_explore_instead_of_drifting_to_corners():
    # Zero everywhere but a disc the initial design misses (as when no grasp touches the
    # object): EI on a flat GP would sit in the corners; the loop spreads its points instead.
    centre = torch.tensor([0.72, 0.68])

    def disc(x):
        return float(torch.linalg.norm(x - centre) < 0.12)

    opt = BayesianOptimizer(torch.tensor([[0.0, 0.0], [1.0, 1.0]]), n_init=4, seed=0, **FAST)
    assert all(disc(x) == 0.0 for x in opt._init_design)
    result = opt.run(disc, 16, progress=False)
    phases = [r["phase"] for r in result.history[4:]]
    first_hit = next(i for i, r in enumerate(result.history) if r["y"] == 1.0)
    assert 4 <= first_hit < 20, "space-filling points must find the disc"
    assert set(phases[: first_hit - 4 + 1]) == {"explore"} and set(phases[first_hit - 4 + 1:]) == {"bo"}
    explored = torch.tensor([r["x_unit"] for r in result.history[: first_hit + 1]])
    gaps = torch.pdist(explored)
    assert gaps.min() > 0.1, "no point repeats or crowds another while exploring"
    corners = sum(bool(((x == 0) | (x == 1)).all()) for x in explored)
    assert corners <= 1


def test_custom_acquisition_class():
    opt = BayesianOptimizer(RKHS.bounds, acquisition=ExpectedImprovement, n_init=3, seed=0, **FAST)
    result = opt.run(RKHS(), 2, progress=False)
    assert len(result.history) == 5


@pytest.mark.parametrize("policy", ["skip", 0.0])
def test_failures_are_recorded_not_lost(policy, tmp_path):
    f = RKHS()
    calls = {"n": 0}

    def flaky(x):
        calls["n"] += 1
        if calls["n"] == 2:
            raise RuntimeError("simulator crashed")
        if calls["n"] == 5:
            return float("nan")
        return f(x)

    log = tmp_path / "log.jsonl"
    opt = BayesianOptimizer(f.bounds, n_init=3, seed=0, on_failure=policy, log_path=log, **FAST)
    result = opt.run(flaky, 4, progress=False)
    assert len(result.history) == 7
    failures = result.failures
    assert [h["index"] for h in failures] == [1, 4]
    assert "simulator crashed" in failures[0]["error"] and "nan" in failures[1]["error"]
    assert result.X.shape[0] == (5 if policy == "skip" else 7)
    lines = log.read_text().splitlines()
    assert len(lines) == 8 and json.loads(lines[2])["failed"]


def test_on_failure_raise_records_then_raises(tmp_path):
    log = tmp_path / "log.jsonl"
    opt = BayesianOptimizer(RKHS.bounds, n_init=3, seed=0, log_path=log, **FAST)

    def broken(x):
        raise ValueError("boom")

    with pytest.raises(RuntimeError, match="boom"):
        opt.run(broken, 1, progress=False)
    assert json.loads(log.read_text().splitlines()[-1])["failed"]


_SCRIPT = textwrap.dedent(
    """
    import os, signal, sys
    from ubotorch import BayesianOptimizer, RKHS
    log, kill_at = sys.argv[1], int(sys.argv[2])
    f = RKHS()
    count = {"n": 0}
    def objective(x):
        count["n"] += 1
        if count["n"] == kill_at:
            os.kill(os.getpid(), signal.SIGKILL)
        return f(x)
    if os.path.exists(log):
        opt = BayesianOptimizer.resume(log)
    else:
        opt = BayesianOptimizer(f.bounds, n_init=3, seed=7, log_path=log, num_samples=4, burn_in=10,
                                num_restarts=4, raw_samples=64)
    opt.run(objective, 7, progress=False)
    """
)


def _evaluations(log):
    entries = [json.loads(line) for line in open(log)][1:]
    return [(e["x_unit"], e["y"]) for e in entries]


def test_resume_after_sigkill_equals_uninterrupted_run(tmp_path):
    script = tmp_path / "run.py"
    script.write_text(_SCRIPT)
    env = dict(os.environ, PYTHONPATH=os.pathsep.join(sys.path))
    reference, killed = tmp_path / "reference.jsonl", tmp_path / "killed.jsonl"
    subprocess.run([sys.executable, str(script), str(reference), "0"], check=True, env=env)
    first = subprocess.run([sys.executable, str(script), str(killed), "6"], env=env)
    assert first.returncode == -signal.SIGKILL
    assert len(_evaluations(killed)) == 5  # killed while evaluating the 6th point
    with open(killed, "a") as handle:  # a torn write from the kill must not break the resume
        handle.write('{"type": "evaluation", "ind')
    subprocess.run([sys.executable, str(script), str(killed), "0"], check=True, env=env)
    assert _evaluations(killed) == _evaluations(reference)
    assert len(_evaluations(reference)) == 10


def test_bad_input_names_the_argument():
    with pytest.raises(ValueError, match="bounds.*lower < upper"):
        BayesianOptimizer(torch.tensor([[1.0], [0.0]]))
    with pytest.raises(ValueError, match="acquisition: unknown acquisition 'nope'"):
        BayesianOptimizer(RKHS.bounds, acquisition="nope")
    with pytest.raises(ValueError, match="incumbent"):
        BayesianOptimizer(RKHS.bounds, incumbent="median")
    with pytest.raises(ValueError, match="input_noise_std"):
        BayesianOptimizer(RKHS.bounds, input_noise_std=float("nan"))
    with pytest.raises(ValueError, match="on_failure"):
        BayesianOptimizer(RKHS.bounds, on_failure="ignore")
    opt = BayesianOptimizer(RKHS.bounds, n_init=2)
    with pytest.raises(ValueError, match="x must have shape"):
        opt.tell(torch.tensor([0.1, 0.2]), 1.0)
    with pytest.raises(ValueError, match="outside bounds"):
        opt.tell(torch.tensor([1.5]), 1.0)
    with pytest.raises(ValueError, match="y must be"):
        opt.tell(torch.tensor([0.5]), torch.ones(3))
    with pytest.raises(FileNotFoundError, match="log_path"):
        BayesianOptimizer.resume("/nonexistent/log.jsonl")


def test_ablation_switches_reach_the_model_and_the_acquisition():
    seen = {}

    def spy(model, best_f, transform):
        seen.update(best_f=float(best_f), bounds=transform.bounds, prior_mean=model.prior_mean,
                    prior=model.lengthscale_prior)
        return ExpectedImprovement(model, best_f)

    f = RKHS()
    opt = BayesianOptimizer(f.bounds, acquisition=spy, n_init=3, seed=0, hyperparameters="fixed",
                            sigma_point_boundary="none", prior_mean="zero", lengthscale_prior_loc=1.0, ei_bias=0.25,
                            optimizer="direct")
    result = opt.run(f, 1, progress=False)
    assert seen["best_f"] == pytest.approx(float(result.Y[:3].max()) + 0.25)
    assert seen["bounds"] is None and seen["prior_mean"] == "zero" and seen["prior"] == (1.0, 10.0)
    default = BayesianOptimizer(f.bounds, n_init=3)
    assert default.transform.bounds is None  # the library's default: the noise lands beyond the box
    preset = BayesianOptimizer(f.bounds, PRESETS["ubo"], n_init=3)
    assert preset.transform.bounds is not None and preset.transform.boundary == "reset"  # the committed runs'
    clip = BayesianOptimizer(f.bounds, n_init=3, boundary="clip")
    assert clip.transform.boundary == clip.incumbent_transform.boundary == "clip"

"""The options for higher dimensions: the continuous answer and the dimension-scaled prior."""
import math

import pytest
import torch

from ubotorch import BayesianOptimizer
from ubotorch.acquisition import UnscentedOutcome
from ubotorch.loop.config import PRESETS, LoopConfig


def bowl(x):
    """A smooth 2-D maximum at (0.63, 0.37), away from every Latin-hypercube point."""
    return float(-((x[0] - 0.63) ** 2 + 2 * (x[1] - 0.37) ** 2))


def _run(tmp_path, n_iter, **options):
    optimizer = BayesianOptimizer(torch.tensor([[0.0, 0.0], [1.0, 1.0]], dtype=torch.float64), acquisition="uei",
                                  hyperparameters="map", n_init=6, seed=3, num_restarts=3, raw_samples=64,
                                  input_noise_std=0.05, log_path=tmp_path / "log.jsonl", **options)
    optimizer.run(bowl, n_iter, progress=False)
    return optimizer


def test_the_continuous_answer_is_the_outcomes_argmax_over_the_box(tmp_path):
    optimizer = _run(tmp_path, 2, incumbent="continuous")
    x = optimizer.incumbent()
    # Brute force: the unscented outcome on a 201 x 201 grid; the answer is at least as good as
    # the grid's best (up to the grid's resolution) and beats every observed point.
    axis = torch.linspace(0, 1, 201, dtype=torch.float64)
    grid = torch.stack(torch.meshgrid(axis, axis, indexing="ij"), -1).reshape(-1, 2)
    with torch.no_grad():
        outcome = UnscentedOutcome(optimizer.model, optimizer.incumbent_transform)
        on_grid = outcome(grid.unsqueeze(-2))
        at_answer = float(outcome(x.reshape(1, 1, 2))[0])
        observed = outcome(torch.stack(optimizer._X).unsqueeze(-2))
    assert at_answer >= float(on_grid.max()) - 1e-6
    assert at_answer > float(observed.max())
    assert not any(torch.equal(x, point) for point in optimizer.result().X)
    assert torch.equal(optimizer.result().x_best, x)
    assert optimizer.history[-1].incumbent == x.tolist()


def test_the_continuous_answer_resumes_exactly(tmp_path):
    (tmp_path / "a").mkdir(), (tmp_path / "b").mkdir()
    whole = _run(tmp_path / "a", 3, incumbent="continuous")
    _run(tmp_path / "b", 1, incumbent="continuous")
    resumed = BayesianOptimizer.resume(tmp_path / "b" / "log.jsonl")
    resumed.run(bowl, 3, progress=False)
    assert [r.incumbent for r in resumed.history] == [r.incumbent for r in whole.history]
    assert resumed.incumbent().tolist() == whole.incumbent().tolist()


def test_the_dimension_scaled_prior():
    # Hvarfner et al. 2024: log-lengthscale ~ Normal(sqrt(2) + log(d) / 2, sqrt(3)).
    for dim in (1, 4, 6):
        config = LoopConfig(lengthscale_prior="dim-scaled")
        assert config.lengthscale_prior_params(dim) == pytest.approx((math.sqrt(2) + 0.5 * math.log(dim), math.sqrt(3)))
    assert LoopConfig().lengthscale_prior_params(6) == (1.0, 10.0)
    optimizer = BayesianOptimizer(torch.tensor([[0.0] * 4, [1.0] * 4]), lengthscale_prior="dim-scaled",
                                  hyperparameters="map", n_init=4)
    while optimizer.num_evaluations < 4:  # the initial design; the model is fitted after it
        x = optimizer.ask()
        optimizer.tell(x, float(x.sum()))
    assert optimizer.model.lengthscale_prior == pytest.approx((math.sqrt(2) + 0.5 * math.log(4), math.sqrt(3)))
    with pytest.raises(ValueError, match="lengthscale_prior must be one of"):
        LoopConfig(lengthscale_prior="gamma")
    with pytest.raises(ValueError, match="incumbent must be"):
        LoopConfig(incumbent="grid")


def test_the_noise_floor_follows_the_input_noise_and_resumes(tmp_path):
    box = torch.tensor([[0.0, 0.0], [1.0, 1.0]], dtype=torch.float64)
    optimizer = BayesianOptimizer(box, acquisition="uei", hyperparameters="map", n_init=6, seed=3, num_restarts=3,
                                  raw_samples=64, input_noise_std=(0.05, 0.1), lengthscale_floor="noise",
                                  log_path=tmp_path / "log.jsonl")
    optimizer.run(bowl, 1, progress=False)
    assert optimizer.model.lengthscale_floor == pytest.approx((0.05, 0.1))
    assert (optimizer.model.kernel.lengthscale[0] >= torch.tensor([0.05, 0.1]) * (1 - 1e-9)).all()
    resumed = BayesianOptimizer.resume(tmp_path / "log.jsonl")
    resumed.run(bowl, 1, progress=False)
    assert resumed.model.lengthscale_floor == pytest.approx((0.05, 0.1))
    covariance = torch.tensor([[0.0004, 0.0001], [0.0001, 0.0009]], dtype=torch.float64)
    matrix = BayesianOptimizer(box, lengthscale_floor="noise", input_covariance=covariance)
    assert matrix._noise_floor(covariance) == pytest.approx([0.02, 0.03])
    assert BayesianOptimizer(box)._noise_floor(None) == [0.01, 0.01]  # "noise", the default
    assert BayesianOptimizer(box, PRESETS["ubo"])._noise_floor(None) is None  # the presets: "none"

    def per_point(X):  # std 0.02 + 0.1 x on the first axis, 0.05 on the second
        return torch.diag_embed(torch.stack([(0.02 + 0.1 * X[..., 0]) ** 2, torch.full_like(X[..., 0], 0.0025)], -1))

    floor = BayesianOptimizer(box, input_covariance=per_point)._noise_floor(per_point)
    assert floor == pytest.approx([0.02, 0.05])  # the smallest std per axis (the Sobol sample starts at 0)
    with pytest.raises(ValueError, match="must return n x 2 x 2"):
        BayesianOptimizer(box, input_covariance=lambda X: X)
    with pytest.raises(ValueError, match="lengthscale_floor must be one of"):
        LoopConfig(lengthscale_floor="data")


def test_uei_can_measure_its_improvement_from_the_best_unscented_outcome(tmp_path, monkeypatch):
    import ubotorch.loop.bayesian_optimizer as loop_module

    seen = []
    build = loop_module.build_acquisition

    def spy(*args, **kwargs):
        seen.append(kwargs["best_f"])
        return build(*args, **kwargs)

    monkeypatch.setattr(loop_module, "build_acquisition", spy)
    for best_f in ("observed", "unscented"):
        (tmp_path / best_f).mkdir()
        optimizer = _run(tmp_path / best_f, 0, best_f=best_f)
        optimizer.ask()
        outcomes = optimizer._observed_outcomes()
        expected = max(optimizer._Y) if best_f == "observed" else float(outcomes.max())
        assert seen[-1] == expected
    # The two differ here: the unscented outcome smooths the best observation away.
    assert seen[-1] < seen[-2]
    with pytest.raises(ValueError, match="best_f must be 'observed' or 'unscented'"):
        LoopConfig(best_f="robust")
    # The option is logged and restored.
    resumed = BayesianOptimizer.resume(tmp_path / "unscented" / "log.jsonl")
    assert resumed.config.best_f == "unscented"

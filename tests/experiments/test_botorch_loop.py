"""BoTorch's risk-averse loop behind the runner's interface: what it hands to optimize_acqf."""
import pytest
import torch

pytest.importorskip("botorch")

from ubotorch import PRESETS  # noqa: E402
from ubotorch.experiments.botorch_loop import (  # noqa: E402
    GRADIENT_BATCH_LIMIT,
    INIT_BATCH_LIMIT,
    BoTorchRobustLoop,
)


def test_the_raw_candidates_and_the_restarts_are_taken_in_chunks(monkeypatch):
    # qNEI over all 512 raw candidates at once held a joint posterior of n_w perturbations of every
    # baseline point per candidate: 16 GB at n = 45 (RKHS, n_w = 32). The chunks bound it.
    import botorch.optim

    from ubotorch.botorch import BatchwiseAcquisition

    seen = {}

    def fake_optimize_acqf(acquisition, bounds, q, num_restarts, raw_samples, options=None, gen_candidates=None,
                           **kwargs):
        seen.update(options or {}, num_restarts=num_restarts, raw_samples=raw_samples)
        # the optimiser's generator sees the acquisition wrapped, one restart at a time
        starts = torch.rand(3, 1, bounds.shape[1], dtype=torch.float64)
        wrapped = {}

        def fake_scipy(initial_conditions, acquisition_function, **options):
            wrapped["acquisition"] = acquisition_function
            return initial_conditions, acquisition_function(initial_conditions)

        monkeypatch.setattr("botorch.generation.gen.gen_candidates_scipy", fake_scipy)
        gen_candidates(starts, acquisition, lower_bounds=bounds[0], upper_bounds=bounds[1])
        seen["wrapped"] = wrapped["acquisition"]
        return torch.full((1, bounds.shape[1]), 0.5, dtype=torch.float64), torch.zeros(())

    monkeypatch.setattr(botorch.optim, "optimize_acqf", fake_optimize_acqf)
    config = PRESETS["bo"].replace(n_init=4, input_noise_std=0.05, hyperparameters="map", seed=3)
    loop = BoTorchRobustLoop(torch.tensor([[0.0, 0.0], [2.0, 1.0]], dtype=torch.float64), config, n_w=4)
    for _ in range(4):
        x = loop.ask()
        loop.tell(x, float(-(x**2).sum()))
    assert loop.ask().tolist() == [1.0, 0.5]  # the fake's unit-cube 0.5, in user units
    assert seen["init_batch_limit"] == INIT_BATCH_LIMIT < config.raw_samples
    assert isinstance(seen["wrapped"], BatchwiseAcquisition)
    assert seen["wrapped"].batch_limit == GRADIENT_BATCH_LIMIT < config.num_restarts
    assert (seen["num_restarts"], seen["raw_samples"]) == (config.num_restarts, config.raw_samples)


def test_fully_bayesian_answer_is_the_risk_measure_of_the_models_mean(monkeypatch):
    # "-mcmc": BoTorch's FullyBayesianSingleTaskGP sampled by NUTS; the answer is the evaluated
    # point whose perturbations have the best Expectation of the mean over the sampled models.
    pytest.importorskip("numpyro")
    from botorch.models.fully_bayesian import FullyBayesianSingleTaskGP

    from ubotorch.experiments import botorch_loop

    monkeypatch.setattr(botorch_loop, "NUTS_SETTINGS", {"warmup_steps": 32, "num_samples": 16, "thinning": 4})
    config = PRESETS["bo"].replace(n_init=6, input_noise_std=0.05, hyperparameters="mcmc", seed=5, num_restarts=2,
                                   raw_samples=32)
    loop = BoTorchRobustLoop(torch.tensor([[0.0, 0.0], [1.0, 1.0]], dtype=torch.float64), config, n_w=5)
    for _ in range(7):
        x = loop.ask()
        loop.tell(x, float(torch.sin(5 * x).sum()))
    model, record = loop._fitted(7), loop.history[-1]
    assert isinstance(model, FullyBayesianSingleTaskGP) and model.batch_shape == torch.Size([4])
    assert len(record.lengthscales) == 4 and {len(row) for row in record.lengthscales} == {2}
    X = torch.stack(loop._X)
    with torch.no_grad():
        means = model.posterior(X).mean  # 4 models x (n n_w) x 1: each x, then its 5 perturbations
    expected = means.mean(0).reshape(len(X), 5).mean(-1)
    assert record.incumbent == X[int(expected.argmax())].tolist()
    assert record.incumbent_uo == pytest.approx(float(expected.max()), rel=1e-9)


def test_hyperparameters_are_checked():
    config = PRESETS["bo"].replace(hyperparameters="fixed")
    with pytest.raises(ValueError, match="config.hyperparameters must be 'map' or 'mcmc'"):
        BoTorchRobustLoop(torch.tensor([[0.0], [1.0]], dtype=torch.float64), config)

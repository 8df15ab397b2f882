"""Slice sampler: moments of known targets within Monte Carlo error, GP posterior, chains."""

import math

import pytest
import torch
from scipy import special

from ubotorch.models import GP, LOG_LENGTHSCALE_BOUNDS, Matern52Kernel, sample_hyperparameters, slice_sample

DT = torch.float64


def _batch_means_se(values, num_batches=40):
    """Standard error of the mean of a correlated chain from batch means (ESS-aware)."""
    batches = values[: len(values) // num_batches * num_batches].reshape(num_batches, -1).mean(1)
    return batches.std(ddof=1) / math.sqrt(num_batches)


def _check_moment(values, expected):
    se = _batch_means_se(values)
    assert abs(values.mean() - expected) < 4 * se, (values.mean(), expected, se)
    return se


def test_correlated_gaussian_2d():
    mu = torch.tensor([1.0, -2.0], dtype=DT)
    cov = torch.tensor([[1.0, 0.8], [0.8, 2.0]], dtype=DT)
    prec = torch.linalg.inv(cov)

    def log_prob(x):
        z = x - mu
        return -0.5 * ((z @ prec) * z).sum(-1)

    x = slice_sample(log_prob, torch.zeros(2, dtype=DT), 4000, burn_in=100,
                     generator=torch.Generator().manual_seed(0)).numpy()
    for j in range(2):
        se = _check_moment(x[:, j], mu[j].item())
        assert se < 0.1  # the test has power: the chain mixes
        _check_moment((x[:, j] - mu[j].item()) ** 2, cov[j, j].item())
    _check_moment((x[:, 0] - 1.0) * (x[:, 1] + 2.0), 0.8)


def test_log_gamma_1d():
    # θ = log g, g ~ Gamma(a, rate b): p(θ) ∝ exp(aθ − b e^θ), skewed;
    # E θ = ψ(a) − log b, Var θ = ψ'(a).
    a, b = 2.0, 3.0

    def log_prob(x):
        return a * x[:, 0] - b * torch.exp(x[:, 0])

    x = slice_sample(log_prob, torch.zeros(1, dtype=DT), 4000, burn_in=50, step_size=0.5,
                     generator=torch.Generator().manual_seed(1))[:, 0].numpy()
    mean = special.digamma(a) - math.log(b)
    _check_moment(x, mean)
    _check_moment((x - mean) ** 2, special.polygamma(1, a))


def test_bounds_truncate_the_target():
    # Standard normal truncated to [0, 1]: mean (φ(0) − φ(1)) / (Φ(1) − 1/2).
    x = slice_sample(lambda t: -0.5 * t[:, 0] ** 2, torch.tensor([0.5], dtype=DT), 3000,
                     bounds=(0.0, 1.0), generator=torch.Generator().manual_seed(2))[:, 0].numpy()
    assert x.min() >= 0.0 and x.max() <= 1.0
    phi = lambda z: math.exp(-0.5 * z * z) / math.sqrt(2 * math.pi)  # noqa: E731
    _check_moment(x, (phi(0.0) - phi(1.0)) / (0.5 * math.erf(1 / math.sqrt(2))))


def test_reproducible_with_generator_and_thinning():
    def log_prob(x):
        return -0.5 * (x**2).sum(-1)

    run = lambda seed, **kw: slice_sample(  # noqa: E731
        log_prob, torch.zeros(3, dtype=DT), 20, burn_in=5, generator=torch.Generator().manual_seed(seed), **kw
    )
    assert torch.equal(run(3), run(3))
    assert not torch.equal(run(3), run(4))
    thinned, full = run(5, thin=3, tune=False), slice_sample(
        log_prob, torch.zeros(3, dtype=DT), 60, burn_in=5, generator=torch.Generator().manual_seed(5), tune=False
    )
    torch.testing.assert_close(thinned, full[2::3])


def test_bad_start_and_arguments():
    with pytest.raises(ValueError, match="x0"):
        slice_sample(lambda x: torch.full(x.shape[:1], -math.inf, dtype=DT), torch.zeros(1, dtype=DT), 5)
    with pytest.raises(ValueError, match="bounds"):
        slice_sample(lambda x: -x[:, 0], torch.tensor([2.0], dtype=DT), 5, bounds=(0.0, 1.0))
    with pytest.raises(ValueError, match="step_size"):
        slice_sample(lambda x: -x[:, 0] ** 2, torch.zeros(2, dtype=DT), 5, step_size=[1.0])


def _gp(n=20, seed=0, d=1):
    g = torch.Generator().manual_seed(seed)
    X = torch.rand(n, d, generator=g, dtype=DT)
    Y = torch.sin(8 * X).sum(-1) + 0.1 * torch.randn(n, generator=g, dtype=DT)
    return GP(X, Y, noise=1e-2)


def test_gp_hyperparameter_posterior_matches_quadrature():
    gp = _gp()
    lo, hi = LOG_LENGTHSCALE_BOUNDS
    grid = torch.linspace(lo, hi, 4001, dtype=DT).unsqueeze(-1)
    with torch.no_grad():
        logp = gp.log_posterior_of(grid)
    w = torch.softmax(logp, 0).numpy()
    g = grid[:, 0].numpy()
    mean = (w * g).sum()
    var = (w * (g - mean) ** 2).sum()
    theta = sample_hyperparameters(gp, num_samples=3000, burn_in=100, seed=0).log()[:, 0].numpy()
    _check_moment(theta, mean)
    _check_moment((theta - mean) ** 2, var)


def test_sample_hyperparameters_writes_samples_and_continues_chain():
    gp = _gp(n=15, d=2)
    samples = sample_hyperparameters(gp, num_samples=5, burn_in=10, seed=1)
    assert samples.shape == (5, 2) and gp.num_samples == 5
    torch.testing.assert_close(gp.kernel.lengthscale.detach(), samples)
    lo, hi = LOG_LENGTHSCALE_BOUNDS
    assert (samples.log() >= lo).all() and (samples.log() <= hi).all()
    assert gp.posterior(torch.rand(4, 2, dtype=DT))[0].shape == (5, 4)
    # The next call continues from the last sample: same as a fresh chain started there.
    second = sample_hyperparameters(gp, num_samples=4, burn_in=3, seed=2)
    restart = _gp(n=15, d=2)
    restart.kernel.lengthscale = samples[-1]
    torch.testing.assert_close(sample_hyperparameters(restart, num_samples=4, burn_in=3, seed=2), second)
    # Reproducible with a seed.
    again = _gp(n=15, d=2)
    torch.testing.assert_close(sample_hyperparameters(again, num_samples=5, burn_in=10, seed=1), samples)


def test_start_outside_box_is_clamped_and_float32_model():
    gp = _gp(n=10)
    gp.kernel.lengthscale = torch.tensor([1e4], dtype=DT)
    samples = sample_hyperparameters(gp, num_samples=3, burn_in=5, seed=0)
    assert (samples <= math.exp(LOG_LENGTHSCALE_BOUNDS[1]) * (1 + 1e-9)).all()
    gp32 = _gp(n=10).to(torch.float32)
    assert sample_hyperparameters(gp32, num_samples=3, burn_in=5, seed=0).dtype == torch.float32
    assert isinstance(gp32.kernel, Matern52Kernel)

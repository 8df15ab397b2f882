"""fit_map: recovers a known lengthscale, never decreases the log posterior, stays in the box."""

import math

import pytest
import torch

from ubotorch.models import GP, LOG_LENGTHSCALE_BOUNDS, Matern52Kernel, RBFKernel, fit_map

DT = torch.float64


def _gp_draw(n, lengthscale, seed):
    """n points and one Matérn-5/2 GP sample path with the given ARD lengthscales."""
    g = torch.Generator().manual_seed(seed)
    lengthscale = torch.as_tensor(lengthscale, dtype=DT)
    X = torch.rand(n, lengthscale.numel(), generator=g, dtype=DT)
    K = Matern52Kernel(lengthscale.numel(), lengthscale=lengthscale).to(DT)(X, X)[0].detach()
    L = torch.linalg.cholesky(K + 1e-8 * torch.eye(n, dtype=DT))
    Y = L @ torch.randn(n, generator=g, dtype=DT)
    return X, Y


def test_recovers_lengthscale_1d():
    X, Y = _gp_draw(60, [0.2], seed=0)
    gp = GP(X, Y)
    fit_map(gp, seed=0)
    assert gp.num_samples == 1
    assert 0.1 < gp.kernel.lengthscale.item() < 0.4


def test_recovers_ard_lengthscales_2d():
    X, Y = _gp_draw(80, [0.15, 1.0], seed=1)
    gp = GP(X, Y)
    fit_map(gp, seed=0)
    ls = gp.kernel.lengthscale[0].detach()
    assert 0.075 < ls[0] < 0.3
    assert ls[1] > 0.5  # the flat direction gets the long lengthscale


def test_improves_log_posterior_from_bad_start_and_sets_m_to_1():
    X, Y = _gp_draw(30, [0.2], seed=2)
    gp = GP(X, Y, kernel=Matern52Kernel(1, lengthscale=torch.tensor([[5.0], [20.0], [0.002]])))
    start = gp.log_posterior().max().item()
    fit_map(gp, num_restarts=1, seed=0)
    assert gp.num_samples == 1
    assert gp.log_posterior().item() > start + 1.0


def test_warm_start_is_kept_when_already_optimal():
    X, Y = _gp_draw(30, [0.3], seed=3)
    gp = GP(X, Y)
    fit_map(gp, seed=0)
    best = gp.log_posterior().item()
    fit_map(gp, num_restarts=2, seed=1)
    assert gp.log_posterior().item() >= best - 1e-9


def test_box_constraint_and_seed_reproducibility():
    # White noise: every lengthscale below the point spacing fits equally well,
    # and the warm start lies far outside the box; the result must be in it.
    X = torch.linspace(0, 1, 10, dtype=DT).unsqueeze(-1)
    Y = torch.randn(10, generator=torch.Generator().manual_seed(0), dtype=DT)
    gp = GP(X, Y, lengthscale_prior=None, kernel=Matern52Kernel(1, lengthscale=1e4))
    fit_map(gp, seed=0)
    lo, hi = LOG_LENGTHSCALE_BOUNDS
    assert math.exp(lo) * (1 - 1e-9) <= gp.kernel.lengthscale.item() < 0.05
    a = fit_map(GP(*_gp_draw(20, [0.2], seed=4)), seed=7).kernel.lengthscale
    b = fit_map(GP(*_gp_draw(20, [0.2], seed=4)), seed=7).kernel.lengthscale
    assert torch.equal(a, b)


def test_float32_model_is_fitted():
    X, Y = _gp_draw(40, [0.2], seed=5)
    gp = GP(X, Y).to(torch.float32)
    fit_map(gp, seed=0)
    assert gp.kernel.raw_lengthscale.dtype == torch.float32
    assert 0.1 < gp.kernel.lengthscale.item() < 0.4


def test_bad_arguments():
    gp = GP(*_gp_draw(5, [0.2], seed=6))
    with pytest.raises(ValueError, match="num_restarts"):
        fit_map(gp, num_restarts=0)
    with pytest.raises(ValueError, match="max_iter"):
        fit_map(gp, max_iter=0)


@pytest.mark.parametrize("kernel", [Matern52Kernel, RBFKernel])
@pytest.mark.parametrize("signal_variance", [None, 2.0])
def test_analytic_evidence_gradient_matches_autograd(kernel, signal_variance):
    torch.manual_seed(1)
    X = torch.rand(30, 3, dtype=torch.float64)
    gp = GP(X, torch.sin(5 * X).sum(-1), kernel=kernel(3), signal_variance=signal_variance,
            lengthscale_prior=(1.0, 10.0))
    theta = torch.tensor([-1.5, -0.7, 0.2], dtype=torch.float64)
    value, gradient = gp.log_posterior_with_gradient()(theta.numpy())
    tracked = theta.clone().unsqueeze(0).requires_grad_(True)
    (reference,) = torch.autograd.grad(gp.log_posterior_of(tracked).sum(), tracked)
    assert value == pytest.approx(float(gp.log_posterior_of(theta.unsqueeze(0))), rel=1e-10)
    torch.testing.assert_close(torch.from_numpy(gradient), reference[0], rtol=1e-8, atol=1e-8)


def test_lengthscale_floor_binds_per_axis_in_the_fit_and_the_sampler():
    # White noise drives every lengthscale to the bottom of the box; a floor per axis holds
    # the fit and every sample at or above it.
    from ubotorch.models import sample_hyperparameters

    X = torch.rand(25, 2, generator=torch.Generator().manual_seed(1), dtype=DT)
    Y = torch.randn(25, generator=torch.Generator().manual_seed(2), dtype=DT)
    free = fit_map(GP(X, Y, lengthscale_prior=None), seed=0).kernel.lengthscale[0].detach()
    assert float(free.min()) < 0.05  # without a floor the fit goes below it
    floor = torch.tensor([0.05, 0.2], dtype=DT)
    held = GP(X, Y, lengthscale_prior=None, lengthscale_floor=floor.tolist())
    assert held.log_lengthscale_bounds[0] == pytest.approx(floor.log().tolist())
    fitted = fit_map(held, seed=0).kernel.lengthscale[0].detach()
    assert (fitted >= floor * (1 - 1e-9)).all()
    samples = sample_hyperparameters(GP(X, Y, lengthscale_floor=floor.tolist()), num_samples=5, burn_in=5, seed=0)
    assert (samples >= floor * (1 - 1e-9)).all()


def test_lengthscale_floor_is_checked():
    X, Y = _gp_draw(10, [0.2, 0.3], seed=6)
    assert GP(X, Y, lengthscale_floor=0.1).lengthscale_floor == (0.1, 0.1)
    assert GP(X, Y).log_lengthscale_bounds == ([LOG_LENGTHSCALE_BOUNDS[0]] * 2, [LOG_LENGTHSCALE_BOUNDS[1]] * 2)
    for bad in ([0.1], [0.1, float("nan")], -0.1, 500.0):
        with pytest.raises(ValueError, match="lengthscale_floor must be"):
            GP(X, Y, lengthscale_floor=bad)

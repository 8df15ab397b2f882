import math

import pytest
import torch

from ubotorch.unscented import MonteCarloTransform, SphericalCubatureTransform, UnscentedTransform


def _quadratic(d, seed=0):
    g = torch.Generator().manual_seed(seed)
    A = torch.randn(d, d, generator=g)
    A = A + A.T
    b = torch.randn(d, generator=g)
    c = torch.randn((), generator=g)

    def f(X):  # ... x d -> ...
        return torch.einsum("...i,ij,...j->...", X, A, X) + X @ b + c

    def expectation(mean, cov):  # E f(x), x ~ N(mean, cov): m^T A m + tr(A cov) + b^T m + c
        return mean @ A @ mean + torch.trace(A @ cov) + b @ mean + c

    return f, expectation


def _random_covariance(d, seed=1):
    g = torch.Generator().manual_seed(seed)
    M = torch.randn(d, d, generator=g)
    return 0.05 * (M @ M.T) + 0.01 * torch.eye(d)


@pytest.mark.parametrize("d", [1, 2, 3, 5])
@pytest.mark.parametrize("kappa", [None, 0.0, 1.0, -0.5])
def test_weights_sum_to_one(d, kappa):
    if kappa is not None and d + kappa <= 0:
        pytest.skip("invalid kappa")
    ut = UnscentedTransform(d, std=0.1, kappa=kappa)
    assert ut.weights.shape == (2 * d + 1,)
    assert ut.weights.sum().item() == pytest.approx(1.0, abs=1e-14)


@pytest.mark.parametrize("d", [1, 2, 4])
@pytest.mark.parametrize("kappa", [None, 0.0, 2.0, -0.5])
@pytest.mark.parametrize("full", [False, True])
def test_mean_of_quadratic_is_exact(d, kappa, full):
    f, expectation = _quadratic(d)
    mean = torch.linspace(-0.3, 0.4, d)
    if full:
        cov = _random_covariance(d)
        ut = UnscentedTransform(d, covariance=cov, kappa=kappa)
    else:
        std = torch.linspace(0.05, 0.2, d)
        cov = torch.diag(std**2)
        ut = UnscentedTransform(d, std=std, kappa=kappa)
    values = f(ut.sigma_points(mean))
    ut_mean, _ = ut.mean_and_variance(values)
    assert ut_mean.item() == pytest.approx(expectation(mean, cov).item(), rel=1e-12, abs=1e-12)


def test_spherical_cubature_mean_of_quadratic_is_exact():
    d = 3
    f, expectation = _quadratic(d, seed=4)
    cov = _random_covariance(d, seed=5)
    rule = SphericalCubatureTransform(d, covariance=cov)
    mean = torch.tensor([0.1, -0.2, 0.3])
    assert rule.num_points == 2 * d
    got = rule.mean_and_variance(f(rule.sigma_points(mean)))[0]
    assert got.item() == pytest.approx(expectation(mean, cov).item(), rel=1e-12)


def test_monte_carlo_converges_and_is_seeded():
    d = 2
    f, expectation = _quadratic(d, seed=6)
    cov = _random_covariance(d, seed=7)
    mean = torch.tensor([0.2, 0.1])
    rule = MonteCarloTransform(d, covariance=cov, num_samples=200_000, seed=3)
    values = f(rule.sigma_points(mean))
    estimate = rule.mean_and_variance(values)[0]
    standard_error = values.std() / math.sqrt(values.numel())
    assert abs(estimate - expectation(mean, cov)) < 4 * standard_error
    again = MonteCarloTransform(d, covariance=cov, num_samples=10, seed=3)
    assert torch.equal(again.offsets, MonteCarloTransform(d, covariance=cov, num_samples=10, seed=3).offsets)


def test_sigma_points_match_hand_computation():
    # d = 2, std = (0.1, 0.2), kappa = 1: d + kappa = 3, offsets +-sqrt(3) * std_i e_i,
    # weights 1/3 (centre) and 1/6 (the others).
    ut = UnscentedTransform(2, std=torch.tensor([0.1, 0.2]), kappa=1.0)
    x = torch.tensor([0.5, 0.25])
    s3 = math.sqrt(3.0)
    expected = torch.tensor(
        [
            [0.5, 0.25],
            [0.5 + 0.1 * s3, 0.25],
            [0.5, 0.25 + 0.2 * s3],
            [0.5 - 0.1 * s3, 0.25],
            [0.5, 0.25 - 0.2 * s3],
        ]
    )
    torch.testing.assert_close(ut.sigma_points(x), expected, rtol=0, atol=1e-15)
    torch.testing.assert_close(ut.weights, torch.tensor([1 / 3, 1 / 6, 1 / 6, 1 / 6, 1 / 6]), rtol=0, atol=1e-15)


def test_full_covariance_uses_cholesky_columns():
    cov = torch.tensor([[0.04, 0.01], [0.01, 0.09]])
    ut = UnscentedTransform(2, covariance=cov)  # kappa = 1
    L = torch.linalg.cholesky(cov)
    points = ut.sigma_points(torch.zeros(2))
    torch.testing.assert_close(points[1], math.sqrt(3.0) * L[:, 0])
    torch.testing.assert_close(points[4], -math.sqrt(3.0) * L[:, 1])


def test_variance_of_linear_function_is_exact():
    d = 3
    cov = _random_covariance(d, seed=9)
    ut = UnscentedTransform(d, covariance=cov, kappa=0.5)
    a = torch.tensor([1.0, -2.0, 0.5])
    _, variance = ut.mean_and_variance(ut.sigma_points(torch.zeros(d)) @ a)
    assert variance.item() == pytest.approx((a @ cov @ a).item(), rel=1e-12)


def test_batched_inputs_and_dtype_moves():
    ut = UnscentedTransform(2, std=0.1)
    X = torch.rand(4, 3, 2)
    assert ut.sigma_points(X).shape == (4, 3, 5, 2)
    ut32 = ut.to(torch.float32)
    assert ut32.weights.dtype == torch.float32 and ut32.offsets.dtype == torch.float32


def test_bad_arguments_raise_clear_errors():
    with pytest.raises(ValueError, match="kappa"):
        UnscentedTransform(3, std=0.1, kappa=-3.0)
    with pytest.raises(ValueError, match="positive definite"):
        UnscentedTransform(2, covariance=torch.tensor([[1.0, 2.0], [2.0, 1.0]]))
    with pytest.raises(ValueError, match="exactly one"):
        UnscentedTransform(2)
    with pytest.raises(ValueError, match="std"):
        UnscentedTransform(2, std=torch.tensor([0.1, 0.2, 0.3]))
    with pytest.raises(ValueError, match="std"):
        UnscentedTransform(2, std=float("nan"))
    with pytest.raises(ValueError, match="X must have shape"):
        UnscentedTransform(2, std=0.1).sigma_points(torch.zeros(3))
    with pytest.raises(ValueError, match="values"):
        UnscentedTransform(2, std=0.1).mean_and_variance(torch.zeros(4))


def test_bounds_reset_coordinates_to_the_input():
    box = torch.tensor([[0.0, 0.0], [1.0, 1.0]])
    ut = UnscentedTransform(2, std=0.1, bounds=box)
    x = torch.tensor([0.95, 0.5])
    points = ut.sigma_points(x)
    # +x0 point leaves the box (0.95 + 0.1 sqrt(3) > 1): its x0 is reset to 0.95, x1 untouched.
    torch.testing.assert_close(points[1], torch.tensor([0.95, 0.5]))
    torch.testing.assert_close(points[3], torch.tensor([0.95 - 0.1 * math.sqrt(3.0), 0.5]))
    torch.testing.assert_close(points[2], torch.tensor([0.95, 0.5 + 0.1 * math.sqrt(3.0)]))
    with pytest.raises(ValueError, match="bounds"):
        UnscentedTransform(2, std=0.1, bounds=torch.tensor([[0.0, 1.0], [1.0, 0.0]]))


def _assert_julier_default(ut, d, std):
    """Weights and offsets of kappa = 3 - d written from the formula: d + kappa = 3 for every d."""
    kappa, spread = 3.0 - d, math.sqrt(3.0)
    side = 1.0 / (2.0 * 3.0)  # 1 / (2 (d + kappa)) = 1/6
    expected_weights = torch.tensor([kappa / 3.0] + [side] * (2 * d))
    torch.testing.assert_close(ut.weights, expected_weights, rtol=0, atol=1e-15)
    eye = torch.eye(d)
    expected_offsets = torch.cat([torch.zeros(1, d), spread * std * eye, -spread * std * eye])
    torch.testing.assert_close(ut.offsets, expected_offsets, rtol=0, atol=1e-15)


@pytest.mark.parametrize("d, centre_weight", [(1, 2 / 3), (2, 1 / 3), (3, 0.0), (6, -1.0)])
def test_default_kappa_is_three_minus_d(d, centre_weight):
    # d = 1 is the RKHS case (kappa = 2, the 3-point Gauss-Hermite rule); d = 6 has w0 = -1.
    std = torch.linspace(0.05, 0.1, d)
    ut = UnscentedTransform(d, std=std)
    assert ut.kappa == 3.0 - d and ut.weights[0].item() == pytest.approx(centre_weight, abs=1e-15)
    _assert_julier_default(ut, d, std)
    # The check rejects a constant kappa (1, or 0) wherever it differs from 3 - d.
    for constant in (1.0, 0.0):
        if constant != 3.0 - d:
            with pytest.raises(AssertionError):
                _assert_julier_default(UnscentedTransform(d, std=std, kappa=constant), d, std)

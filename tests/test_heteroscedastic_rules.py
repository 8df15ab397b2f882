"""Per-input covariance in the integration rules: each candidate's sigma points from its own factor."""

import pytest
import torch

from ubotorch.acquisition import UnscentedOutcome
from ubotorch.loop.bayesian_optimizer import BayesianOptimizer
from ubotorch.unscented import (MonteCarloTransform, SphericalCubatureTransform, UnscentedTransform,
                                batched_cholesky)

COV = torch.tensor([[0.04, 0.01, 0.0], [0.01, 0.02, -0.005], [0.0, -0.005, 0.03]], dtype=torch.float64)


def _rules(**kwargs):
    return [UnscentedTransform(3, **kwargs), UnscentedTransform(3, kappa=0.5, **kwargs),
            SphericalCubatureTransform(3, **kwargs), MonteCarloTransform(3, num_samples=16, seed=2, **kwargs)]


def test_a_per_call_covariance_equal_to_the_fixed_one_gives_the_fixed_points():
    X = torch.rand(5, 4, 3, dtype=torch.float64)
    for fixed, free in zip(_rules(covariance=COV), _rules(covariance_fn=lambda x: COV.expand(*x.shape[:-1], 3, 3))):
        torch.testing.assert_close(free.sigma_points(X), fixed.sigma_points(X), atol=1e-15, rtol=0)
        torch.testing.assert_close(fixed.sigma_points(X, covariance=COV), fixed.sigma_points(X), atol=1e-15, rtol=0)
        assert torch.equal(free.weights, fixed.weights)
        assert free.heteroscedastic and not fixed.heteroscedastic


def test_each_candidate_gets_its_own_factor_and_the_mean_of_a_quadratic_is_exact():
    A = torch.tensor([[2.0, 0.3, 0.0], [0.3, 1.0, 0.2], [0.0, 0.2, 0.5]], dtype=torch.float64)

    def covariance(x):  # grows with the first coordinate
        scale = (0.01 + x[..., 0] ** 2)[..., None, None]
        return scale * COV / 0.04

    rule = UnscentedTransform(3, covariance_fn=covariance)
    X = torch.rand(7, 3, dtype=torch.float64)
    points = rule.sigma_points(X)  # 7 x 7 x 3
    factor = torch.linalg.cholesky(covariance(X))
    torch.testing.assert_close(points[:, 1:4] - X[:, None], (3 ** 0.5 * factor).transpose(-1, -2), atol=1e-15, rtol=0)
    values = torch.einsum("bpi,ij,bpj->bp", points, A, points)
    mean, _ = rule.mean_and_variance(values)
    expected = torch.einsum("bi,ij,bj->b", X, A, X) + (A * covariance(X)).sum((-1, -2))
    torch.testing.assert_close(mean, expected, atol=1e-12, rtol=0)


def test_bounds_still_reset_per_point_sigma_points():
    box = torch.tensor([[0.0] * 3, [1.0] * 3], dtype=torch.float64)
    rule = UnscentedTransform(3, covariance_fn=lambda x: (COV * 4).expand(*x.shape[:-1], 3, 3), bounds=box)
    X = torch.tensor([[0.01, 0.5, 0.99]], dtype=torch.float64)
    points = rule.sigma_points(X)
    assert ((points >= 0) & (points <= 1)).all()


def test_the_unscented_outcome_and_the_loop_take_a_per_point_covariance():
    class Mean(torch.nn.Module):
        def posterior(self, X):
            return (X ** 2).sum(-1).unsqueeze(0), torch.ones_like(X[..., 0]).unsqueeze(0)

    rule = UnscentedTransform(3, covariance_fn=lambda x: COV.expand(*x.shape[:-1], 3, 3))
    X = torch.rand(4, 1, 3, dtype=torch.float64)
    torch.testing.assert_close(UnscentedOutcome(Mean(), rule)(X), (X[:, 0] ** 2).sum(-1) + COV.trace(), atol=1e-12,
                               rtol=0)
    bounds = torch.tensor([[0.0] * 3, [1.0] * 3], dtype=torch.float64)
    isotropic = BayesianOptimizer(bounds, input_noise_std=0.05)
    fixed = BayesianOptimizer(bounds, input_covariance=0.05 ** 2 * torch.eye(3, dtype=torch.float64))
    torch.testing.assert_close(fixed.transform.offsets, isotropic.transform.offsets, atol=1e-16, rtol=0)
    per_point = BayesianOptimizer(bounds, input_covariance=lambda x: COV.expand(*x.shape[:-1], 3, 3))
    assert per_point.transform.heteroscedastic


def test_bad_covariances_give_clear_errors():
    rule = UnscentedTransform(3, covariance_fn=lambda x: COV.expand(*x.shape[:-1], 3, 3))
    X = torch.rand(2, 3, dtype=torch.float64)
    with pytest.raises(ValueError, match=r"shape \.\.\. x 3 x 3"):
        rule.sigma_points(X, covariance=torch.eye(2))
    bad = torch.stack([COV, -COV])
    with pytest.raises(ValueError, match="positive definite.*batch index 1"):
        rule.sigma_points(X, covariance=bad)
    with pytest.raises(ValueError, match="symmetric"):
        batched_cholesky(torch.triu(torch.ones(3, 3)), 3)
    with pytest.raises(ValueError, match="not both"):
        UnscentedTransform(3, std=0.1, covariance_fn=lambda x: x)
    with pytest.raises(TypeError, match="callable"):
        UnscentedTransform(3, covariance_fn=COV)


def test_botorch_perturbation_refuses_a_per_input_rule():
    pytest.importorskip("botorch")
    from ubotorch.botorch.transforms import SigmaPointPerturbation

    with pytest.raises(ValueError, match="per-input covariance"):
        SigmaPointPerturbation(UnscentedTransform(3, covariance_fn=lambda x: COV.expand(*x.shape[:-1], 3, 3)))

import pytest
import torch
from torch import nn

from ubotorch.acquisition import ExpectedImprovement, Unscented, UnscentedExpectedImprovement, UnscentedOutcome
from ubotorch.unscented import MonteCarloTransform, SphericalCubatureTransform, UnscentedTransform

from .helpers import ToyModel


def test_unscented_ei_equals_weighted_sum_one_at_a_time():
    model = ToyModel()
    transform = UnscentedTransform(2, std=torch.tensor([0.05, 0.1]), kappa=0.5)
    ei = ExpectedImprovement(model, 0.3)
    uei = UnscentedExpectedImprovement(model, 0.3, transform)
    X = torch.rand(5, 1, 2, generator=torch.Generator().manual_seed(0))
    got = uei(X)
    for b in range(X.shape[0]):
        points = transform.sigma_points(X[b, 0])
        expected = sum(w * ei(p.view(1, 1, 2))[0] for w, p in zip(transform.weights, points))
        assert got[b].item() == pytest.approx(expected.item(), rel=1e-12)


def test_all_sigma_points_in_one_model_call():
    model = ToyModel()
    uei = Unscented(ExpectedImprovement(model, 0.0), UnscentedTransform(2, std=0.1))
    uei(torch.rand(64, 1, 2))
    assert model.calls == 1


def test_wraps_a_user_acquisition_and_risk_aversion():
    class Quadratic(nn.Module):  # a user's acquisition: -(x - 0.5)^2 summed
        def forward(self, X):
            return -((X.squeeze(-2) - 0.5) ** 2).sum(-1)

    transform = UnscentedTransform(2, std=0.1)
    X = torch.rand(3, 1, 2, generator=torch.Generator().manual_seed(2))
    wrapped = Unscented(Quadratic(), transform)(X)
    # Exact expectation of a quadratic: -(|x - 0.5|^2 + tr(Sigma)).
    exact = -(((X.squeeze(-2) - 0.5) ** 2).sum(-1) + 2 * 0.1**2)
    torch.testing.assert_close(wrapped, exact)
    averse = Unscented(Quadratic(), transform, risk_aversion=1.0)(X)
    assert torch.all(averse < wrapped)


def test_swapping_the_rule():
    model = ToyModel()
    X = torch.rand(4, 1, 2, generator=torch.Generator().manual_seed(3))
    values = [
        Unscented(ExpectedImprovement(model, 0.2), rule)(X)
        for rule in (
            UnscentedTransform(2, std=0.02),
            SphericalCubatureTransform(2, std=0.02),
            MonteCarloTransform(2, std=0.02, num_samples=4096, seed=0),
        )
    ]
    # For a small noise all rules approximate the same expectation closely.
    torch.testing.assert_close(values[0], values[1], rtol=1e-3, atol=1e-6)
    torch.testing.assert_close(values[0], values[2], rtol=2e-2, atol=1e-5)


def test_unscented_outcome_is_weighted_mean_of_posterior_mean():
    model = ToyModel()
    transform = UnscentedTransform(2, std=0.1)
    X = torch.rand(6, 1, 2, generator=torch.Generator().manual_seed(4))
    uo = UnscentedOutcome(model, transform)(X)
    points = transform.sigma_points(X.squeeze(-2))
    mean = model.posterior(points)[0].mean(0)
    torch.testing.assert_close(uo, (mean * transform.weights).sum(-1))


def test_gradcheck_unscented_ei():
    uei = UnscentedExpectedImprovement(ToyModel(), 0.3, UnscentedTransform(2, std=0.1))
    X = torch.rand(3, 1, 2, generator=torch.Generator().manual_seed(5), requires_grad=True)
    assert torch.autograd.gradcheck(uei, (X,), eps=1e-6, atol=1e-7)


def test_bad_arguments():
    with pytest.raises(TypeError, match="transform"):
        Unscented(ExpectedImprovement(ToyModel(), 0.0), transform="ut")
    with pytest.raises(ValueError, match="risk_aversion"):
        Unscented(ExpectedImprovement(ToyModel(), 0.0), UnscentedTransform(2, std=0.1), risk_aversion=-1)
    with pytest.raises(ValueError, match="X must have shape"):
        UnscentedOutcome(ToyModel(), UnscentedTransform(2, std=0.1))(torch.rand(4, 1, 3))

"""Weighted risk measures over sigma points, hand-checked on fixed sets and against BoTorch's."""
import pytest
import torch
from botorch.acquisition.risk_measures import CVaR, Expectation, VaR

from ubotorch.botorch import Improvement, UnscentedExpectation, WeightedCVaR, WeightedVaR
from ubotorch.unscented import UnscentedTransform

VALUES = torch.tensor([3.0, 1.0, 4.0, 1.5, 2.0], dtype=torch.float64)
WEIGHTS = torch.tensor([0.1, 0.2, 0.3, 0.25, 0.15], dtype=torch.float64)


def _samples(values):
    return values.reshape(1, 1, -1, 1)  # sample x batch x (q P) x 1, q = 1


@pytest.mark.parametrize(
    "alpha, var, cvar",
    [
        # Sorted descending: 4 (.3), 3 (.1), 2 (.15), 1.5 (.25), 1 (.2); cumulative .3 .4 .55 .8 1.
        (0.2, 4.0, 2.375),  # CVaR = the weighted mean of all five
        (0.5, 2.0, (2 * 0.15 + 1.5 * 0.25 + 1 * 0.2) / 0.6),
        (0.8, 1.5, (1.5 * 0.25 + 1 * 0.2) / 0.45),
        (0.9, 1.0, 1.0),
        (1.0, 1.0, 1.0),
    ],
)
def test_weighted_var_cvar_by_hand(alpha, var, cvar):
    assert WeightedVaR(alpha, WEIGHTS)(_samples(VALUES)).item() == pytest.approx(var, rel=1e-12)
    assert WeightedCVaR(alpha, WEIGHTS)(_samples(VALUES)).item() == pytest.approx(cvar, rel=1e-12)


@pytest.mark.parametrize("alpha", [0.3, 0.55, 0.8, 0.999, 1.0])
def test_equal_weights_equal_botorchs_var_and_cvar(alpha):
    samples = torch.randn(16, 3, 2 * 7, 1, generator=torch.Generator().manual_seed(0))  # q = 2, P = 7
    uniform = torch.full((7,), 1 / 7)
    torch.testing.assert_close(WeightedVaR(alpha, uniform)(samples), VaR(alpha, n_w=7)(samples))
    torch.testing.assert_close(WeightedCVaR(alpha, uniform)(samples), CVaR(alpha, n_w=7)(samples))
    assert WeightedVaR(alpha, uniform)(samples).shape == (16, 3, 2)


def test_alpha_to_one_is_the_worst_positive_weight_point():
    rule = UnscentedTransform(5, std=0.1)  # kappa = -2: centre weight -2/3, the others 1/6
    assert rule.weights[0] < 0
    samples = torch.randn(4, 2, 11, 1, generator=torch.Generator().manual_seed(1))
    samples[..., 0, :] = -10.0  # the centre is the worst, but carries no probability
    worst_positive = samples[..., 1:, 0].min(-1).values
    torch.testing.assert_close(WeightedVaR(0.999, rule)(samples)[..., 0], worst_positive)
    torch.testing.assert_close(WeightedCVaR(1.0, rule)(samples)[..., 0], worst_positive)
    # The expectation keeps the negative weight: sum_i w_i y_i, unlike BoTorch's uniform average.
    expected = (samples[..., 0] * rule.weights).sum(-1, keepdim=True)
    torch.testing.assert_close(UnscentedExpectation(rule)(samples), expected)
    assert not torch.allclose(Expectation(n_w=11)(samples), expected)


def test_var_cvar_are_monotone_and_differentiable():
    rule = UnscentedTransform(2, std=0.1)
    samples = torch.randn(8, 3, 5, 1, generator=torch.Generator().manual_seed(2), requires_grad=True)
    previous_var = previous_cvar = None
    for alpha in (0.1, 0.4, 0.7, 1.0):
        var, cvar = WeightedVaR(alpha, rule)(samples), WeightedCVaR(alpha, rule)(samples)
        assert torch.all(cvar <= var + 1e-12)  # the mean of the tail is at most its best value
        if previous_var is not None:
            assert torch.all(var <= previous_var) and torch.all(cvar <= previous_cvar + 1e-12)
        previous_var, previous_cvar = var, cvar
    (grad,) = torch.autograd.grad(cvar.sum(), samples)
    assert torch.isfinite(grad).all() and grad.abs().sum() > 0


def test_improvement_preprocessing():
    samples = torch.tensor([[0.5], [2.0], [1.0]])
    torch.testing.assert_close(Improvement(1.0)(samples), torch.tensor([0.0, 1.0, 0.0]))
    torch.testing.assert_close(Improvement(1.0, maximize=False)(samples), torch.tensor([0.5, 0.0, 0.0]))
    with pytest.raises(ValueError, match="one output"):
        Improvement(1.0)(torch.zeros(3, 2))


def test_bad_arguments():
    with pytest.raises(ValueError, match="alpha"):
        WeightedVaR(0.0, WEIGHTS)
    with pytest.raises(ValueError, match="alpha"):
        WeightedCVaR(1.5, WEIGHTS)
    with pytest.raises(ValueError, match="positive"):
        WeightedVaR(0.5, -WEIGHTS)
    with pytest.raises(TypeError, match="rule"):
        UnscentedExpectation([0.5, 0.5])
    with pytest.raises(ValueError, match="P-vector"):
        UnscentedExpectation(torch.ones(2, 2))

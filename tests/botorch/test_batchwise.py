"""BatchwiseAcquisition: BoTorch's risk-averse qNEI scored and differentiated in chunks, against
the same acquisition on the whole batch (values, gradients, and the optimiser's candidates)."""
import warnings

import pytest
import torch
from botorch.acquisition import qNoisyExpectedImprovement
from botorch.acquisition.risk_measures import VaR
from botorch.generation.gen import gen_candidates_scipy
from botorch.models import SingleTaskGP
from botorch.models.transforms.input import InputPerturbation
from botorch.sampling import SobolQMCNormalSampler

from ubotorch.botorch import BatchwiseAcquisition


@pytest.fixture(scope="module")
def risk_averse_qnei():
    # The tutorial's set-up in 2-D: 5 perturbations per point, VaR over them, qNEI on 12 points.
    generator = torch.Generator().manual_seed(0)
    X = torch.rand(12, 2, generator=generator, dtype=torch.float64)
    Y = (torch.sin(6 * X).sum(-1, keepdim=True) + 0.01 * torch.randn(12, 1, generator=generator, dtype=torch.float64))
    unit = torch.stack([torch.zeros(2), torch.ones(2)]).double()
    perturbations = 0.05 * torch.randn(5, 2, generator=generator, dtype=torch.float64)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = SingleTaskGP(X, Y, input_transform=InputPerturbation(perturbations, bounds=unit))
        model.eval()
        return qNoisyExpectedImprovement(model, X, sampler=SobolQMCNormalSampler(torch.Size([64]), seed=1),
                                         objective=VaR(alpha=0.8, n_w=5), prune_baseline=True)


def _candidates(b, seed=2):
    return torch.rand(b, 1, 2, generator=torch.Generator().manual_seed(seed), dtype=torch.float64)


@pytest.mark.parametrize("batch_limit", [1, 3, 7, 20])
def test_values_and_gradients_are_the_whole_batchs(risk_averse_qnei, batch_limit):
    X = _candidates(7)
    whole = X.clone().requires_grad_(True)
    values = risk_averse_qnei(whole)
    weights = torch.linspace(-1.0, 2.0, 7, dtype=torch.float64)  # a grad_output other than ones
    (expected,) = torch.autograd.grad((weights * values).sum(), whole)
    assert expected.abs().max() > 1e-3  # the check below has something to compare
    chunked = X.clone().requires_grad_(True)
    wrapped = BatchwiseAcquisition(risk_averse_qnei, batch_limit)(chunked)
    (gradient,) = torch.autograd.grad((weights * wrapped).sum(), chunked)
    torch.testing.assert_close(wrapped, values.detach(), rtol=1e-12, atol=1e-15)
    torch.testing.assert_close(gradient, expected, rtol=1e-9, atol=1e-12)
    assert not wrapped.detach().requires_grad and wrapped.shape == (7,)


def test_without_gradients_it_only_scores_in_chunks(risk_averse_qnei):
    calls = []

    def counting(X):
        calls.append(X.shape[0])
        return risk_averse_qnei(X)

    X = _candidates(10)
    with torch.no_grad():
        values = BatchwiseAcquisition(counting, 4)(X)
        torch.testing.assert_close(values, risk_averse_qnei(X), rtol=1e-12, atol=1e-15)
    assert calls == [4, 4, 2]


def test_the_optimiser_finds_the_same_candidates(risk_averse_qnei):
    # L-BFGS-B from the same starts: chunked gradients are the joint ones, so the paths agree.
    starts = _candidates(4, seed=5)
    bounds = dict(lower_bounds=torch.zeros(2, dtype=torch.float64), upper_bounds=torch.ones(2, dtype=torch.float64))
    expected, expected_values = gen_candidates_scipy(starts, risk_averse_qnei, **bounds)
    found, values = gen_candidates_scipy(starts, BatchwiseAcquisition(risk_averse_qnei, 1), **bounds)
    assert (expected - starts).abs().max() > 1e-3  # the optimiser moved
    torch.testing.assert_close(found, expected, rtol=0, atol=1e-6)
    torch.testing.assert_close(values, expected_values, rtol=1e-6, atol=1e-9)


@pytest.mark.parametrize("batch_limit", [0, -2, 1.5, True, "2"])
def test_batch_limit_is_checked(risk_averse_qnei, batch_limit):
    with pytest.raises(ValueError, match="batch_limit must be an int >= 1"):
        BatchwiseAcquisition(risk_averse_qnei, batch_limit)


def test_bad_arguments_are_named(risk_averse_qnei):
    with pytest.raises(TypeError, match="acquisition must be callable"):
        BatchwiseAcquisition(3)
    with pytest.raises(ValueError, match=r"X must have shape b x q x d, got \(4, 2\)"):
        BatchwiseAcquisition(risk_averse_qnei)(torch.rand(4, 2, dtype=torch.float64))

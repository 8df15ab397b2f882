"""BoTorchModel: ubotorch's GP as a BoTorch Model (m = 1: one Gaussian; m > 1: an ensemble)."""
import math

import pytest
import torch
from botorch import acquisition as bt
from botorch.posteriors.fully_bayesian import GaussianMixturePosterior
from botorch.posteriors.gpytorch import GPyTorchPosterior
from botorch.sampling import IIDNormalSampler, SobolQMCNormalSampler

from ubotorch.acquisition import ExpectedImprovement, Unscented, UnscentedExpectedImprovement
from ubotorch.botorch import BoTorchModel, Improvement, SigmaPointPerturbation, UnscentedExpectation
from ubotorch.testing import make_test_gp
from ubotorch.unscented import UnscentedTransform


def test_single_sample_posterior_equals_ours_and_the_twins(botorch_twin):
    gp = make_test_gp(2, num_samples=1)
    model = BoTorchModel(gp)
    X = torch.rand(4, 3, 2, generator=torch.Generator().manual_seed(0))
    posterior = model.posterior(X)
    assert isinstance(posterior, GPyTorchPosterior) and posterior.mean.shape == (4, 3, 1)
    mean, variance = gp.posterior(X)
    torch.testing.assert_close(posterior.mean.squeeze(-1), mean[0])
    torch.testing.assert_close(posterior.variance.squeeze(-1), variance[0])
    # The joint covariance equals BoTorch's own GP on the same data and kernel (rescaled).
    twin, y_mean, y_std = botorch_twin(gp)
    theirs = twin.posterior(X)
    torch.testing.assert_close(posterior.mean, y_mean + y_std * theirs.mean, rtol=1e-6, atol=1e-8)
    torch.testing.assert_close(
        posterior.covariance_matrix, y_std**2 * theirs.covariance_matrix, rtol=1e-5, atol=1e-8
    )
    noisy = model.posterior(X, observation_noise=True).variance.squeeze(-1)
    torch.testing.assert_close(noisy - variance[0], torch.full_like(noisy, float(y_std**2 * gp.outputscale * gp.noise)))
    assert model.num_outputs == 1 and model.batch_shape == torch.Size([])


def test_hyperparameter_samples_are_an_ensemble_botorch_averages_over():
    gp = make_test_gp(2)  # m = 3
    model = BoTorchModel(gp)
    X = torch.rand(5, 1, 2, generator=torch.Generator().manual_seed(1))
    posterior = model.posterior(X)
    assert isinstance(posterior, GaussianMixturePosterior) and posterior.mean.shape == (5, 3, 1, 1)
    mean, _ = gp.posterior(X.squeeze(-2))
    torch.testing.assert_close(posterior.mean[..., 0, 0], mean.T)
    assert model.batch_shape == torch.Size([3])
    best_f = float(gp.train_Y.max())
    with torch.no_grad():
        ours = ExpectedImprovement(gp, best_f)(X)
        analytic = bt.ExpectedImprovement(model, best_f)(X)
        mc_acq = bt.qExpectedImprovement(model, best_f, sampler=SobolQMCNormalSampler(torch.Size([4096]), seed=0))
        mc = mc_acq(X)
        samples = IIDNormalSampler(torch.Size([4096]), seed=1)(posterior)  # 4096 x 5 x 3 x 1 x 1
        error = (samples[..., 0, 0] - best_f).clamp_min(0).mean(-1).std(0) / math.sqrt(4096)
    torch.testing.assert_close(analytic, ours, rtol=1e-10, atol=1e-12)
    assert torch.all((mc - ours).abs() <= 4 * error + 1e-4 * ours.max())


def test_unscented_pieces_on_the_adapter_equal_uei_with_three_samples():
    gp = make_test_gp(2)
    rule = UnscentedTransform(2, std=0.05, bounds=torch.tensor([[0.0, 0.0], [1.0, 1.0]]))
    best_f = float(gp.train_Y.max())
    X = 0.1 + 0.8 * torch.rand(6, 1, 2, generator=torch.Generator().manual_seed(2))
    with torch.no_grad():
        uei = UnscentedExpectedImprovement(gp, best_f, rule)(X)
        wrapped = Unscented(bt.ExpectedImprovement(BoTorchModel(gp), best_f), rule)(X)
        model = BoTorchModel(gp, input_transform=SigmaPointPerturbation(rule))
        objective = UnscentedExpectation(rule, preprocessing_function=Improvement(best_f))
        sampler = SobolQMCNormalSampler(torch.Size([4096]), seed=0)
        mc = bt.qSimpleRegret(model, sampler=sampler, objective=objective)(X)
        samples = IIDNormalSampler(torch.Size([4096]), seed=1)(model.posterior(X))
        error = objective(samples)[..., 0].mean(-1).std(0) / math.sqrt(4096)
    torch.testing.assert_close(wrapped, uei, rtol=1e-10, atol=1e-12)
    assert torch.all((mc - uei).abs() <= 4 * error + 2e-4 * uei.max()), (mc - uei, error)


def test_gradients_reach_x_and_bad_arguments():
    model = BoTorchModel(make_test_gp(2, num_samples=1))
    X = torch.rand(3, 2, 2, requires_grad=True)
    posterior = model.posterior(X)
    (grad,) = torch.autograd.grad(posterior.mean.sum() + posterior.covariance_matrix.sum(), X)
    assert torch.isfinite(grad).all() and grad.abs().sum() > 0
    with pytest.raises(TypeError, match="gp must be"):
        BoTorchModel(object())
    with pytest.raises(ValueError, match="X must have shape"):
        model.posterior(torch.rand(3, 1, 5))
    with pytest.raises(ValueError, match="transform_on_train"):
        from botorch.models.transforms.input import Normalize

        BoTorchModel(make_test_gp(2), input_transform=Normalize(2))
    with pytest.raises(ValueError, match="output_indices"):
        model.posterior(X, output_indices=[1])

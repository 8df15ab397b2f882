"""Lazy-covariance GPs: the posterior and qNEI (values, gradients) of BoTorch's own classes, without
evaluating the whole joint kernel at a candidate."""
import contextlib
import warnings

import pytest
import torch
from botorch.acquisition import qNoisyExpectedImprovement
from botorch.acquisition.risk_measures import VaR, Expectation
from botorch.models import SingleTaskGP
from botorch.models.fully_bayesian import FullyBayesianSingleTaskGP
from botorch.models.transforms.input import InputPerturbation
from botorch.models.transforms.outcome import Standardize
from botorch.sampling import SobolQMCNormalSampler
from gpytorch.kernels import MaternKernel, RBFKernel

from ubotorch.botorch import LazyFullyBayesianSingleTaskGP, LazySingleTaskGP, ScalarStandardize, lazy_kernels

N_TRAIN, D, N_W, MODELS = 14, 3, 6, 3
UNIT = torch.stack([torch.zeros(D), torch.ones(D)]).double()


def _data():
    generator = torch.Generator().manual_seed(0)
    X = torch.rand(N_TRAIN, D, generator=generator, dtype=torch.float64)
    Y = 3.0 - ((X - 0.5) ** 2).sum(-1, keepdim=True) + 0.01 * torch.randn(N_TRAIN, 1, generator=generator,
                                                                           dtype=torch.float64)
    perturbations = 0.05 * torch.randn(N_W, D, generator=generator, dtype=torch.float64)
    candidates = 0.5 + 0.1 * torch.randn(4, 1, D, generator=generator, dtype=torch.float64)
    return X, Y, perturbations, candidates


def _model(kind, lazy):
    X, Y, perturbations, _ = _data()
    transforms = dict(input_transform=InputPerturbation(perturbations, bounds=UNIT),
                      outcome_transform=(ScalarStandardize if lazy else Standardize)(m=1))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        if kind == "map":
            model = (LazySingleTaskGP if lazy else SingleTaskGP)(X, Y, **transforms)
            model.covar_module.lengthscale = 0.3  # unfitted: BoTorch's prior mode is too long here
        else:
            model = (LazyFullyBayesianSingleTaskGP if lazy else FullyBayesianSingleTaskGP)(X, Y, **transforms)
            model.load_mcmc_samples({  # fixed draws, not NUTS: the test is about prediction
                "lengthscale": torch.linspace(0.2, 0.6, MODELS * D, dtype=torch.float64).reshape(MODELS, 1, D),
                "outputscale": torch.tensor([0.8, 1.0, 1.3], dtype=torch.float64),
                "noise": torch.full((MODELS, 1), 1e-3, dtype=torch.float64),
                "mean": torch.tensor([-0.1, 0.0, 0.2], dtype=torch.float64)})
    model.eval()
    return model


def _qnei(model, risk):
    X = _data()[0]
    objective = Expectation(n_w=N_W) if risk == "expectation" else VaR(alpha=0.8, n_w=N_W)
    return qNoisyExpectedImprovement(model, X, sampler=SobolQMCNormalSampler(torch.Size([64]), seed=1),
                                     objective=objective, prune_baseline=False)


@pytest.mark.parametrize("kind", ["map", "mcmc"])
def test_posterior_is_botorchs(kind):
    X, _, _, candidates = _data()
    points = torch.cat([X, candidates[:, 0]])
    with torch.no_grad():
        stock = _model(kind, lazy=False).posterior(points)
        with lazy_kernels():
            lazy = _model(kind, lazy=True).posterior(points)
            lazy_mean, lazy_covariance = lazy.mean, lazy.distribution.covariance_matrix
    assert type(lazy) is type(stock)
    torch.testing.assert_close(lazy_mean, stock.mean, rtol=1e-12, atol=1e-12)
    torch.testing.assert_close(lazy_covariance, stock.distribution.covariance_matrix, rtol=1e-10, atol=1e-12)


@pytest.mark.parametrize("risk", ["expectation", "var"])
@pytest.mark.parametrize("kind", ["map", "mcmc"])
def test_qnei_values_and_gradients_are_botorchs(kind, risk):
    candidates = _data()[3]
    results = {}
    for lazy in (False, True):
        X = candidates.clone().requires_grad_(True)
        with warnings.catch_warnings(), (lazy_kernels() if lazy else contextlib.nullcontext()):
            warnings.simplefilter("ignore")
            acquisition = _qnei(_model(kind, lazy), risk)
            assert acquisition._cache_root
            value = acquisition(X)
            value.sum().backward()
        results[lazy] = value.detach(), X.grad
    assert (results[False][0] > 0).all()  # the candidates improve on the data, so the comparison bites
    torch.testing.assert_close(results[True][0], results[False][0], rtol=1e-9, atol=1e-12)
    torch.testing.assert_close(results[True][1], results[False][1], rtol=1e-7, atol=1e-10)


@pytest.mark.parametrize("kind", ["map", "mcmc"])
def test_a_candidate_evaluates_only_its_rows_of_the_kernel(kind, monkeypatch):
    # The point of the classes: after the baseline's root is cached, a candidate costs kernel
    # blocks of its q n_w rows, not the (n + q) n_w square that BoTorch's classes evaluate.
    candidates = _data()[3]
    sizes = []
    kernel = MaternKernel if kind == "mcmc" else RBFKernel  # BoTorch's defaults
    forward = kernel.forward

    def recording(self, x1, x2, diag=False, **params):
        sizes.append(x1.shape[-2] * (1 if diag else x2.shape[-2]))
        return forward(self, x1, x2, diag=diag, **params)

    joint = ((N_TRAIN + 1) * N_W) ** 2
    for lazy, largest in ((False, joint), (True, (N_TRAIN + 1) * N_W * N_TRAIN)):  # lazy: K(test, train)
        with warnings.catch_warnings(), (lazy_kernels() if lazy else contextlib.nullcontext()):
            warnings.simplefilter("ignore")
            acquisition = _qnei(_model(kind, lazy), "expectation")
            monkeypatch.setattr(kernel, "forward", recording)
            sizes.clear()
            with torch.no_grad():
                acquisition(candidates[:1])
            monkeypatch.setattr(kernel, "forward", forward)
        assert max(sizes) == largest, (lazy, sizes)


def test_scalar_standardize_leaves_several_outputs_to_standardize():
    Y = torch.randn(10, 2, generator=torch.Generator().manual_seed(3), dtype=torch.float64)
    X = torch.rand(10, D, generator=torch.Generator().manual_seed(4), dtype=torch.float64)
    models = [SingleTaskGP(X, Y, outcome_transform=transform(m=2)) for transform in (Standardize, ScalarStandardize)]
    with torch.no_grad():
        means = [m.eval().posterior(X[:3]).mean for m in models]
    torch.testing.assert_close(means[1], means[0], rtol=0, atol=0)

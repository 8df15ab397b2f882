"""UBO inside BoTorch: the Unscented wrapper around BoTorch acquisitions, and BoTorch MC
acquisitions made unscented by SigmaPointPerturbation + a weighted objective, against our UEI."""
import math
import subprocess
import sys

import pytest
import torch
from botorch import acquisition as bt
from botorch.sampling import IIDNormalSampler, SobolQMCNormalSampler
from scipy.stats import norm

from ubotorch.acquisition import Unscented, UnscentedExpectedImprovement
from ubotorch.botorch import Improvement, SigmaPointPerturbation, UnscentedExpectation, WeightedCVaR, WeightedVaR
from ubotorch.testing import make_test_gp
from ubotorch.unscented import UnscentedTransform

N = 4096  # MC samples


@pytest.fixture
def setting(botorch_twin):
    """A fixed m = 1 GP, its BoTorch twin (standardised scale), a bounded UT and query points."""
    gp = make_test_gp(2, num_samples=1)
    twin, mean, std = botorch_twin(gp)
    rule = UnscentedTransform(2, std=0.05, bounds=torch.tensor([[0.0, 0.0], [1.0, 1.0]]))
    best_f = float(gp.train_Y.max())
    X = 0.1 + 0.8 * torch.rand(6, 1, 2, generator=torch.Generator().manual_seed(0))
    return dict(gp=gp, twin=twin, mean=mean, std=std, rule=rule, best_f=best_f, best_std=(best_f - mean) / std, X=X)


def test_unscented_wraps_botorchs_analytic_ei(setting):
    s = setting
    ei = bt.LogExpectedImprovement(s["twin"], s["best_std"])  # any analytic BoTorch acquisition
    with torch.no_grad():
        got = Unscented(ei, s["rule"])(s["X"])
        points = s["rule"].sigma_points(s["X"].squeeze(-2))
        by_hand = torch.stack([sum(w * ei(p.view(1, 1, 2))[0] for w, p in zip(s["rule"].weights, row)) for row in points])
    torch.testing.assert_close(got, by_hand, rtol=1e-12, atol=1e-12)
    # With BoTorch's EI, the wrapper on the twin is our UEI (EI scales with std(Y)).
    with torch.no_grad():
        theirs = s["std"] * Unscented(bt.ExpectedImprovement(s["twin"], s["best_std"]), s["rule"])(s["X"])
        ours = UnscentedExpectedImprovement(s["gp"], s["best_f"], s["rule"])(s["X"])
    torch.testing.assert_close(theirs, ours, rtol=1e-6, atol=1e-10)


def _mc_error(model, objective, X, scale):
    """Standard error of the plain-MC mean of objective(samples) (q = 1): batch."""
    with torch.no_grad():
        values = scale * objective(IIDNormalSampler(torch.Size([N]), seed=1)(model.posterior(X)))[..., 0]
    return values.std(0) / math.sqrt(N)


def test_qsimple_regret_over_weighted_improvement_is_uei(setting):
    s = setting
    s["twin"].input_transform = SigmaPointPerturbation(s["rule"])
    objective = UnscentedExpectation(s["rule"], preprocessing_function=Improvement(s["best_std"]))
    acq = bt.qSimpleRegret(s["twin"], sampler=SobolQMCNormalSampler(torch.Size([N]), seed=0), objective=objective)
    with torch.no_grad():
        got = s["std"] * acq(s["X"])
        uei = UnscentedExpectedImprovement(s["gp"], s["best_f"], s["rule"])(s["X"])
    error = _mc_error(s["twin"], objective, s["X"], s["std"])
    # 4 standard errors, plus 2e-4 of the largest UEI for the rare-event entries (UEI ~ 1e-6),
    # whose plain-MC error estimate is itself unreliable.
    assert torch.all((got - uei).abs() <= 4 * error + 2e-4 * uei.max()), (got - uei, error)


def test_qei_over_weighted_mean_is_ei_of_the_weighted_mean(setting):
    # qEI(objective = UnscentedExpectation) is EI of g = sum_i w_i f(x_i), a Gaussian: not UEI.
    s = setting
    s["twin"].input_transform = SigmaPointPerturbation(s["rule"])
    objective = UnscentedExpectation(s["rule"])
    acq = bt.qExpectedImprovement(
        s["twin"], s["best_std"], sampler=SobolQMCNormalSampler(torch.Size([N]), seed=0), objective=objective
    )
    with torch.no_grad():
        got = s["std"] * acq(s["X"])
        posterior = s["twin"].posterior(s["X"])  # joint over each candidate's P points
        w = s["rule"].weights
        g_mean = posterior.mean.squeeze(-1) @ w
        g_std = torch.einsum("i,bij,j->b", w, posterior.covariance_matrix, w).sqrt()
        z = ((g_mean - s["best_std"]) / g_std).numpy()
        closed = s["std"] * g_std * torch.as_tensor(z * norm.cdf(z) + norm.pdf(z))
        uei = UnscentedExpectedImprovement(s["gp"], s["best_f"], s["rule"])(s["X"])
    improvement = Improvement(s["best_std"])
    error = _mc_error(s["twin"], lambda y: improvement(objective(y).unsqueeze(-1)), s["X"], s["std"])
    assert torch.all((got - closed).abs() <= 4 * error + 1e-6 * closed.max())
    assert torch.all(got <= uei + 1e-6) and (got < 0.9 * uei).any()  # (g - f*)^+ <= sum_i w_i (f_i - f*)^+


def test_batch_q_and_risk_measures_in_botorch_acquisitions(setting):
    s = setting
    s["twin"].input_transform = SigmaPointPerturbation(s["rule"])
    sampler = SobolQMCNormalSampler(torch.Size([256]), seed=0)
    X = 0.1 + 0.8 * torch.rand(4, 3, 2, generator=torch.Generator().manual_seed(1), requires_grad=True)  # q = 3
    acquisitions = [
        bt.qExpectedImprovement(s["twin"], s["best_std"], sampler=sampler, objective=UnscentedExpectation(s["rule"])),
        bt.qSimpleRegret(
            s["twin"], sampler=sampler,
            objective=UnscentedExpectation(s["rule"], preprocessing_function=Improvement(s["best_std"])),
        ),
        bt.qNoisyExpectedImprovement(
            s["twin"], s["gp"].train_X, sampler=sampler, objective=WeightedCVaR(0.8, s["rule"]), prune_baseline=False
        ),
        bt.qSimpleRegret(s["twin"], sampler=sampler, objective=WeightedVaR(0.9, s["rule"])),
    ]
    for acq in acquisitions:
        values = acq(X)
        assert values.shape == (4,) and torch.isfinite(values).all()
        (grad,) = torch.autograd.grad(values.sum(), X)
        assert torch.isfinite(grad).all()
    # VaR_0.9 over the sigma points is below the expectation of f over them, sample by sample.
    with torch.no_grad():
        samples = sampler(s["twin"].posterior(X))
        assert torch.all(WeightedVaR(0.9, s["rule"])(samples) <= UnscentedExpectation(s["rule"])(samples) + 1e-12)


def test_import_ubotorch_does_not_import_botorch():
    code = (
        "import sys, ubotorch, ubotorch.testing\n"
        "assert 'botorch' not in sys.modules and 'gpytorch' not in sys.modules, 'import ubotorch imported botorch'\n"
        "import ubotorch.botorch\n"
        "assert 'botorch' in sys.modules\n"
    )
    subprocess.run([sys.executable, "-c", code], check=True)

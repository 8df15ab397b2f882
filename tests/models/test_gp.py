"""GP: paper eq. (1) against NumPy, batching over samples, numerics, validation, caching."""

import math

import numpy as np
import pytest
import torch
from scipy import stats

from ubotorch.models import GP, Matern52Kernel, RBFKernel, psd_cholesky
from ubotorch.models.kernels import StationaryKernel

DT = torch.float64


def _matern(A, B, ls):
    r = np.sqrt((((A[:, None, :] - B[None, :, :]) / ls) ** 2).sum(-1))
    return (1 + np.sqrt(5) * r + 5 * r**2 / 3) * np.exp(-np.sqrt(5) * r)


def _numpy_posterior(X, Y, Xq, ls, noise, outputscale):
    """Paper eq. (1) on standardised outputs: μ = k K⁻¹ y, σ² = k(x,x) − k K⁻¹ kᵀ."""
    mean, std = Y.mean(), (Y.std(ddof=1) if len(Y) > 1 else 1.0)
    std = std if std >= 1e-12 else 1.0
    y = (Y - mean) / std
    K = outputscale * (_matern(X, X, ls) + noise * np.eye(len(X)))
    k = outputscale * _matern(Xq, X, ls)
    mu = k @ np.linalg.solve(K, y)
    var = outputscale - np.einsum("ij,ji->i", k, np.linalg.solve(K, k.T))
    return mean + std * mu, std**2 * var


def _data(n=12, d=2, seed=0):
    g = torch.Generator().manual_seed(seed)
    X = torch.rand(n, d, generator=g, dtype=DT)
    Y = torch.sin(5 * X).sum(-1) * 3.0 + 7.0
    return X, Y


def test_posterior_equals_numpy_equation_1():
    X, Y = _data()
    Xq = torch.rand(7, 2, generator=torch.Generator().manual_seed(5), dtype=DT)
    ls = np.array([0.3, 0.6])
    gp = GP(X, Y, noise=1e-4, outputscale=2.5, kernel=Matern52Kernel(2, lengthscale=torch.tensor(ls)))
    mean, var = gp.posterior(Xq)
    assert mean.shape == (1, 7) and var.shape == (1, 7)
    ref_mean, ref_var = _numpy_posterior(X.numpy(), Y.numpy(), Xq.numpy(), ls, 1e-4, 2.5)
    np.testing.assert_allclose(mean[0].detach().numpy(), ref_mean, rtol=1e-10)
    np.testing.assert_allclose(var[0].detach().numpy(), ref_var, rtol=1e-8)


def test_log_marginal_likelihood_and_prior_equal_scipy():
    X, Y = _data()
    ls = np.array([0.3, 0.6])
    gp = GP(X, Y, noise=1e-3, outputscale=1.7, lengthscale_prior=(0.5, 2.0))
    gp.kernel.lengthscale = torch.tensor(ls)
    y = (Y.numpy() - Y.numpy().mean()) / Y.numpy().std(ddof=1)
    cov = 1.7 * (_matern(X.numpy(), X.numpy(), ls) + 1e-3 * np.eye(len(y)))
    lml = stats.multivariate_normal(np.zeros(len(y)), cov).logpdf(y)
    assert gp.log_marginal_likelihood().item() == pytest.approx(lml, rel=1e-10)
    prior = stats.norm(0.5, 2.0).logpdf(np.log(ls)).sum()
    assert gp.log_posterior().item() == pytest.approx(lml + prior, rel=1e-10)


def test_m_samples_equal_m_separate_gps():
    X, Y = _data()
    Xq = torch.rand(3, 4, 2, generator=torch.Generator().manual_seed(3), dtype=DT)
    ls = torch.tensor([[0.2, 0.5], [1.0, 0.1], [0.4, 0.4]], dtype=DT)
    gp = GP(X, Y, kernel=RBFKernel(2, lengthscale=ls))
    mean, var = gp.posterior(Xq)
    assert gp.num_samples == 3 and mean.shape == (3, 3, 4)
    lml = gp.log_marginal_likelihood()
    for i in range(3):
        single = GP(X, Y, kernel=RBFKernel(2, lengthscale=ls[i]))
        m_i, v_i = single.posterior(Xq)
        torch.testing.assert_close(mean[i], m_i[0])
        torch.testing.assert_close(var[i], v_i[0])
        torch.testing.assert_close(lml[i], single.log_marginal_likelihood()[0])


def test_log_posterior_of_is_batched_and_pure():
    X, Y = _data()
    gp = GP(X, Y)
    before = gp.kernel.raw_lengthscale.detach().clone()
    theta = torch.tensor([[-1.0, 0.0], [0.5, -2.0], [0.0, 0.0]], dtype=DT)
    batched = gp.log_posterior_of(theta)
    single = torch.cat([gp.log_posterior_of(t.unsqueeze(0)) for t in theta])
    torch.testing.assert_close(batched, single)
    assert torch.equal(gp.kernel.raw_lengthscale.detach(), before)
    torch.testing.assert_close(batched[2], gp.log_posterior()[0])
    theta.requires_grad_(True)
    assert torch.autograd.gradcheck(gp.log_posterior_of, (theta,))


def test_posterior_gradcheck_wrt_X():
    X, Y = _data(n=8)
    gp = GP(X, Y, kernel=Matern52Kernel(2, lengthscale=torch.tensor([[0.3, 0.5], [0.8, 0.2]])))
    Xq = torch.rand(2, 3, 2, generator=torch.Generator().manual_seed(1), dtype=DT, requires_grad=True)
    assert torch.autograd.gradcheck(lambda x: gp.posterior(x)[0], (Xq,))
    assert torch.autograd.gradcheck(lambda x: gp.posterior(x)[1], (Xq,))
    # Repeated backward passes reuse the cached factors without graph errors.
    for _ in range(2):
        gp.posterior(Xq)[0].sum().backward()


def test_duplicates_constant_outputs_and_single_point():
    X = torch.tensor([[0.2], [0.2], [0.2], [0.7]], dtype=DT)
    gp = GP(X, torch.tensor([1.0, 1.2, 0.8, 3.0], dtype=DT), noise=0.0)
    mean, var = gp.posterior(torch.linspace(0, 1, 11, dtype=DT).unsqueeze(-1))
    assert torch.isfinite(mean).all() and (var > 0).all()
    assert gp.posterior(torch.tensor([[0.2]], dtype=DT))[0].item() == pytest.approx(1.0, abs=1e-3)

    const = GP(torch.rand(5, 2, dtype=DT), torch.full((5,), 4.0, dtype=DT))
    mean, var = const.posterior(torch.rand(6, 2, dtype=DT))
    torch.testing.assert_close(mean, torch.full((1, 6), 4.0, dtype=DT))
    assert torch.isfinite(const.log_marginal_likelihood()).all()

    one = GP(torch.tensor([[0.5, 0.5]], dtype=DT), torch.tensor([2.0], dtype=DT))
    mean, var = one.posterior(torch.tensor([[0.5, 0.5], [0.9, 0.1]], dtype=DT))
    torch.testing.assert_close(mean, torch.full((1, 2), 2.0, dtype=DT))
    assert var[0, 0] < 1e-5 < var[0, 1] <= 1.0
    assert torch.isfinite(one.log_posterior()).all()


def test_variance_clamped_at_training_points():
    X, Y = _data()
    gp = GP(X, Y, noise=0.0)
    var = gp.posterior(X)[1]
    assert (var >= 1e-12 * Y.std() ** 2 * (1 - 1e-9)).all()


def test_nan_and_inf_name_the_index():
    X, Y = _data(n=6)
    bad_Y = Y.clone()
    bad_Y[3] = float("nan")
    with pytest.raises(ValueError, match=r"train_Y\[3\] is nan"):
        GP(X, bad_Y)
    bad_X = X.clone()
    bad_X[2, 1] = float("inf")
    with pytest.raises(ValueError, match=r"train_X\[2, 1\] is inf"):
        GP(bad_X, Y)
    gp = GP(X, Y)
    with pytest.raises(ValueError, match=r"train_Y\[3\] is nan"):
        gp.set_train_data(X, bad_Y)


def test_shape_errors_name_the_argument():
    X, Y = _data(n=6)
    with pytest.raises(ValueError, match="train_Y.*6"):
        GP(X, Y[:5])
    with pytest.raises(ValueError, match="train_X"):
        GP(X[0], Y)
    with pytest.raises(ValueError, match="kernel"):
        GP(X, Y, kernel=Matern52Kernel(3))
    gp = GP(X, Y.unsqueeze(-1))  # n x 1 outputs are accepted
    with pytest.raises(ValueError, match=r"X must have shape \.\.\. x 2"):
        gp.posterior(torch.rand(4, 3, dtype=DT))
    with pytest.raises(ValueError, match="log_lengthscale"):
        gp.log_posterior_of(torch.zeros(2, 3, dtype=DT))


def test_to_float32():
    X, Y = _data()
    Xq = torch.rand(5, 2, dtype=DT)
    gp = GP(X, Y, noise=1e-4)
    mean64, var64 = gp.posterior(Xq)
    gp = gp.to(torch.float32)
    assert gp.train_X.dtype == torch.float32 and gp.kernel.raw_lengthscale.dtype == torch.float32
    mean32, var32 = gp.posterior(Xq.float())
    assert mean32.dtype == torch.float32
    torch.testing.assert_close(mean32.double(), mean64, rtol=1e-3, atol=1e-3)
    torch.testing.assert_close(var32.double(), var64, rtol=2e-2, atol=1e-3)
    assert torch.isfinite(gp.log_marginal_likelihood()).all()


def test_cache_follows_lengthscale_and_data_changes():
    X, Y = _data()
    Xq = torch.rand(5, 2, dtype=DT)
    gp = GP(X, Y)
    gp.posterior(Xq)  # fill the cache
    gp.kernel.lengthscale = torch.tensor([0.2, 0.9], dtype=DT)
    ref = GP(X, Y, kernel=Matern52Kernel(2, lengthscale=torch.tensor([0.2, 0.9])))
    torch.testing.assert_close(gp.posterior(Xq), ref.posterior(Xq))
    with torch.no_grad():
        gp.kernel.raw_lengthscale.add_(0.3)  # in place, as an optimiser would
    ref.kernel.lengthscale = torch.tensor([0.2, 0.9], dtype=DT) * math.exp(0.3)
    torch.testing.assert_close(gp.posterior(Xq), ref.posterior(Xq))
    X2, Y2 = _data(n=15, seed=4)
    gp.set_train_data(X2, Y2)
    assert gp.kernel.lengthscale[0, 0].item() == pytest.approx(0.2 * math.exp(0.3))  # kept
    ref.set_train_data(X2, Y2)
    fresh = GP(X2, Y2, kernel=Matern52Kernel(2, lengthscale=ref.kernel.lengthscale.detach()))
    torch.testing.assert_close(gp.posterior(Xq), fresh.posterior(Xq))
    with torch.no_grad():
        gp.train_Y[0] += 1.0
    fresh_Y = Y2.clone()
    fresh_Y[0] += 1.0
    fresh.set_train_data(X2, fresh_Y)
    torch.testing.assert_close(gp.posterior(Xq), fresh.posterior(Xq))


def test_psd_cholesky_jitter_and_failure():
    K = torch.ones(2, 4, 4, dtype=DT)  # rank one: needs jitter
    K[1] = torch.eye(4, dtype=DT)
    L = psd_cholesky(K)
    torch.testing.assert_close(L[1], torch.eye(4, dtype=DT))  # untouched
    torch.testing.assert_close(L @ L.transpose(-1, -2), K, atol=1e-6, rtol=0)
    with pytest.raises(torch.linalg.LinAlgError, match="jitter"):
        psd_cholesky(torch.full((3, 3), float("nan"), dtype=DT))


@pytest.mark.parametrize("kernel_cls", [Matern52Kernel, RBFKernel])
def test_no_grad_lapack_path_equals_autograd_path(kernel_cls):
    # Without autograd the evidence goes through NumPy/LAPACK; both must agree.
    X, Y = _data(n=25)
    gp = GP(X, Y, noise=1e-4, kernel=kernel_cls(2), outputscale=1.3)
    theta = torch.tensor([[-1.5, -0.5], [0.0, -1.0], [-2.0, -2.0]], dtype=DT)
    with torch.no_grad():
        fast = gp.log_posterior_of(theta)
    slow = gp.log_posterior_of(theta.clone().requires_grad_(True))
    torch.testing.assert_close(fast, slow.detach(), rtol=1e-9, atol=1e-9)
    # A duplicate-heavy, nugget-free design needs jitter on both paths.
    dup = GP(torch.zeros(4, 2, dtype=DT), torch.arange(4.0, dtype=DT), noise=0.0, kernel=kernel_cls(2))
    with torch.no_grad():
        fast = dup.log_posterior_of(theta)
    torch.testing.assert_close(fast, dup.log_posterior_of(theta.clone().requires_grad_(True)).detach())


def test_signal_variance_fixes_the_prior_spread_in_original_units():
    X = torch.tensor([[0.1], [0.2], [0.3]], dtype=torch.float64)
    Y = torch.tensor([10.0, 10.5, 9.0], dtype=torch.float64)
    gp = GP(X, Y, signal_variance=4.0)
    gp.kernel.lengthscale = torch.tensor([[0.05]], dtype=torch.float64)
    mean, var = gp.posterior(torch.tensor([[5.0]], dtype=torch.float64))  # far from the data
    assert var.item() == pytest.approx(4.0, rel=1e-9)  # the prior variance, whatever std(Y) is
    assert mean.item() == pytest.approx(Y.mean().item(), rel=1e-9)
    assert gp.outputscale == pytest.approx(4.0 / Y.std().item() ** 2)
    with pytest.raises(ValueError, match="signal_variance"):
        GP(X, Y, signal_variance=0.0)


def test_posterior_equals_botorch_single_task_gp(botorch_twin):
    # An independent implementation (BoTorch / GPyTorch) of the same model.
    X, Y = _data(n=15, d=3)
    Xq = torch.rand(9, 3, generator=torch.Generator().manual_seed(5), dtype=DT)
    gp = GP(X, Y, noise=1e-4, outputscale=1.7)
    gp.kernel.lengthscale = torch.tensor([[0.3, 0.7, 1.9]], dtype=DT)
    twin, mean, std = botorch_twin(gp)
    posterior = twin.posterior(Xq, observation_noise=False)
    mu, var = gp.posterior(Xq)
    np.testing.assert_allclose(mu[0].detach().numpy(), (mean + std * posterior.mean.squeeze(-1)).detach().numpy(),
                               rtol=1e-8, atol=1e-10)
    np.testing.assert_allclose(var[0].detach().numpy(), (std**2 * posterior.variance.squeeze(-1)).detach().numpy(),
                               rtol=1e-6, atol=1e-10)


def test_zero_prior_mean_reverts_to_zero_far_from_the_data():
    # The authors' constant mean fixed at 0: far from the data the prediction falls back to 0,
    # with the default (empirical) prior mean to the mean of the observations.
    X = torch.tensor([[0.1], [0.2], [0.3]], dtype=DT)
    Y = torch.tensor([5.0, 6.0, 7.0], dtype=DT)
    far = torch.tensor([[50.0]], dtype=DT)
    empirical = GP(X, Y, kernel=Matern52Kernel(1))
    zero = GP(X, Y, kernel=Matern52Kernel(1), prior_mean="zero")
    assert empirical.posterior(far)[0].item() == pytest.approx(6.0, abs=1e-6)
    assert zero.posterior(far)[0].item() == pytest.approx(0.0, abs=1e-6)
    near = torch.tensor([[0.2]], dtype=DT)
    assert zero.posterior(near)[0].item() == pytest.approx(6.0, abs=1e-3)
    with pytest.raises(ValueError, match="prior_mean"):
        GP(X, Y, prior_mean="median")


class _TorchOnlyMatern(Matern52Kernel):
    """The base class's NumPy path (through torch): the sampler must not pack its triangles."""

    from_scaled_sqdist_numpy = StationaryKernel.from_scaled_sqdist_numpy


@pytest.mark.parametrize("kernel_cls", [Matern52Kernel, RBFKernel, _TorchOnlyMatern])
@pytest.mark.parametrize("signal_variance", [None, 0.5])
def test_log_posterior_rows_is_log_posterior_of_bit_for_bit(kernel_cls, signal_variance):
    # The slice sampler's list path (upper triangles only) must not change a single chain.
    g = torch.Generator().manual_seed(4)
    X = torch.rand(23, 3, generator=g)
    gp = GP(X, torch.sin(5 * X).sum(-1), kernel=kernel_cls(3), signal_variance=signal_variance)
    theta = torch.randn(5, 3, generator=g)
    rows = gp.log_posterior_rows()
    assert rows(theta.tolist()) == gp.log_posterior_of(theta).tolist()
    assert rows(theta[:1].tolist()) == gp.log_posterior_of(theta[:1]).tolist()  # buffers per batch size

"""Kernels: closed forms, shapes, PSD, autograd at and away from zero distance."""

import math

import numpy as np
import pytest
import torch

from ubotorch.models import Matern52Kernel, RBFKernel

DT = torch.float64


def _numpy_kernel(name, x1, x2, ls):
    """Reference: loops over the m lengthscales and all pairs, closed forms."""
    out = np.empty((ls.shape[0], x1.shape[0], x2.shape[0]))
    for s in range(ls.shape[0]):
        for i in range(x1.shape[0]):
            for j in range(x2.shape[0]):
                r = np.sqrt(np.sum(((x1[i] - x2[j]) / ls[s]) ** 2))
                if name == "matern":
                    out[s, i, j] = (1 + math.sqrt(5) * r + 5 * r**2 / 3) * math.exp(-math.sqrt(5) * r)
                else:
                    out[s, i, j] = math.exp(-0.5 * r**2)
    return out


@pytest.mark.parametrize("cls,name", [(Matern52Kernel, "matern"), (RBFKernel, "rbf")])
def test_closed_form_ard_with_samples(cls, name):
    g = torch.Generator().manual_seed(0)
    x1, x2 = torch.rand(4, 3, generator=g, dtype=DT), torch.rand(5, 3, generator=g, dtype=DT)
    ls = torch.tensor([[0.3, 1.0, 2.0], [0.1, 0.5, 0.7]], dtype=DT)
    kernel = cls(3, lengthscale=ls).to(DT)
    K = kernel(x1, x2)
    assert K.shape == (2, 4, 5)
    expected = _numpy_kernel(name, x1.numpy(), x2.numpy(), ls.numpy())
    np.testing.assert_allclose(K.detach().numpy(), expected, rtol=1e-12, atol=1e-14)


def test_matern_known_value():
    # r = 1 exactly: (1 + √5 + 5/3) e^{−√5}.
    kernel = Matern52Kernel(2, lengthscale=torch.tensor([2.0, 1.0], dtype=DT)).to(DT)
    k = kernel(torch.tensor([[0.0, 0.0]], dtype=DT), torch.tensor([[2.0, 0.0]], dtype=DT))
    assert k.item() == pytest.approx((1 + math.sqrt(5) + 5 / 3) * math.exp(-math.sqrt(5)), rel=1e-14)


def test_batch_shapes_broadcast():
    kernel = Matern52Kernel(3, num_samples=2).to(DT)
    assert kernel(torch.rand(6, 4, 3, dtype=DT), torch.rand(5, 3, dtype=DT)).shape == (2, 6, 4, 5)
    assert kernel(torch.rand(4, 3, dtype=DT), torch.rand(7, 5, 3, dtype=DT)).shape == (2, 7, 4, 5)
    K = kernel(torch.rand(2, 1, 4, 3, dtype=DT), torch.rand(6, 5, 3, dtype=DT))
    assert K.shape == (2, 2, 6, 4, 5)


@pytest.mark.parametrize("cls", [Matern52Kernel, RBFKernel])
def test_psd_and_unit_diagonal(cls):
    g = torch.Generator().manual_seed(1)
    x = torch.rand(30, 2, generator=g, dtype=DT)
    kernel = cls(2, lengthscale=torch.tensor([[0.05, 0.2], [0.5, 3.0]], dtype=DT)).to(DT)
    K = kernel(x, x).detach()
    torch.testing.assert_close(K.diagonal(dim1=-2, dim2=-1), torch.ones(2, 30, dtype=DT))
    torch.testing.assert_close(K, K.transpose(-1, -2))
    assert torch.linalg.eigvalsh(K).min() > -1e-10


@pytest.mark.parametrize("cls", [Matern52Kernel, RBFKernel])
def test_gradcheck_inputs(cls):
    g = torch.Generator().manual_seed(2)
    x1 = torch.rand(3, 2, generator=g, dtype=DT, requires_grad=True)
    x2 = torch.rand(4, 2, generator=g, dtype=DT, requires_grad=True)
    kernel = cls(2, lengthscale=torch.tensor([0.4, 0.9], dtype=DT)).to(DT)
    assert torch.autograd.gradcheck(lambda a, b: kernel(a, b), (x1, x2))
    # Tiny but non-zero distance: sqrt's steep region near 0.
    x3 = (x1.detach()[:1] + 1e-5).requires_grad_(True)
    assert torch.autograd.gradcheck(lambda a: kernel(a, x1.detach()[:1]), (x3,), eps=1e-8, atol=1e-6)


def test_gradient_zero_at_zero_distance():
    # dk/dx = 0 at x1 = x2 for Matérn 5/2 (k is smooth with a maximum there).
    kernel = Matern52Kernel(2).to(DT)
    x = torch.tensor([[0.3, 0.7]], dtype=DT, requires_grad=True)
    kernel(x, x.detach()).sum().backward()
    assert torch.isfinite(x.grad).all()
    assert torch.equal(x.grad, torch.zeros_like(x.grad))


def test_lengthscale_setter_and_parametrisation():
    kernel = Matern52Kernel(2).to(DT)
    assert kernel.num_samples == 1 and kernel.raw_lengthscale.shape == (1, 2)
    kernel.lengthscale = torch.tensor([0.5, 2.0], dtype=DT)
    assert kernel.lengthscale.shape == (1, 2)
    torch.testing.assert_close(kernel.raw_lengthscale.detach(), torch.tensor([[0.5, 2.0]], dtype=DT).log())
    kernel.lengthscale = torch.full((4, 2), 0.3, dtype=DT)
    assert kernel.num_samples == 4 and kernel.raw_lengthscale.dtype == DT
    with pytest.raises(ValueError, match="shape"):
        kernel.lengthscale = torch.ones(3, dtype=DT)
    with pytest.raises(ValueError, match="positive"):
        kernel.lengthscale = torch.tensor([1.0, -1.0], dtype=DT)
    with pytest.raises(ValueError, match="x1"):
        kernel(torch.rand(3, 3, dtype=DT), torch.rand(3, 2, dtype=DT))

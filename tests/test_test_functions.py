import pytest
import torch

from ubotorch.evaluation import robustness
from ubotorch.test_functions import RKHS, GaussianMixture


def test_rkhs_optima_match_reference():
    f = RKHS()
    x = torch.linspace(0, 1, 200_001).unsqueeze(-1)
    y = f(x)
    assert y.max().item() == pytest.approx(5.7384, abs=1e-4)
    assert x[y.argmax()].item() == pytest.approx(0.89236, abs=1e-5)
    safe = x[:, 0] < 0.3
    assert y[safe].max().item() == pytest.approx(4.9678, abs=1e-4)
    assert f(torch.tensor(RKHS.optimizers[0])).item() == pytest.approx(RKHS.optimal_value, abs=1e-4)


def test_rkhs_robust_optimum_under_noise():
    f = RKHS()
    safe = robustness(f, torch.tensor([0.0776]), 0.01, num_samples=20_000, seed=0)
    narrow = robustness(f, torch.tensor([0.89236]), 0.01, num_samples=20_000, seed=0)
    assert safe["mean"] == pytest.approx(4.938, abs=0.01)
    assert narrow["mean"] == pytest.approx(4.806, abs=0.03)
    assert narrow["std"] == pytest.approx(1.11, abs=0.05)


def test_gmix_optima_match_reference():
    g = GaussianMixture()
    axis = torch.linspace(0, 1, 1001)
    U = torch.stack(torch.meshgrid(axis, axis, indexing="ij"), -1)
    values = g(U)
    assert values.max().item() == pytest.approx(0.13565, abs=1e-5)
    best = U.reshape(-1, 2)[values.argmax()]
    torch.testing.assert_close(best, torch.tensor([0.149, 0.255]), atol=2e-3, rtol=0)
    expected = robustness(g, torch.tensor(GaussianMixture.safe_optimizer), 0.1, num_samples=20_000, seed=1)
    assert expected["mean"] == pytest.approx(0.0969, abs=2e-3)


def test_single_point_and_errors():
    assert RKHS()(torch.tensor([0.5])).shape == ()
    with pytest.raises(ValueError, match="X must have shape"):
        GaussianMixture()(torch.zeros(3))

"""Contract tests run on EVERY registered acquisition, built-in or plug-in."""
import pytest
import torch
from torch import nn

from ubotorch.acquisition import available_acquisitions, build_acquisition, get_acquisition, register_acquisition
from ubotorch.acquisition import registry as registry_module
from ubotorch.models import GP
from ubotorch.unscented import UnscentedTransform

REQUIRED = {"ei", "logei", "ucb", "pi", "mean", "uei", "ulogei", "uucb"}


@pytest.fixture
def context():
    g = torch.Generator().manual_seed(0)
    X = torch.rand(12, 2, generator=g)
    Y = torch.sin(6 * X).sum(-1)
    gp = GP(X, Y)
    gp.kernel.lengthscale = torch.tensor([[0.2, 0.3], [0.3, 0.2], [0.5, 0.5]])  # m = 3 samples
    return {"model": gp, "best_f": Y.max().item(), "transform": UnscentedTransform(2, std=0.05), "maximize": True, "beta": 2.0}


def test_required_names_are_registered():
    assert REQUIRED <= set(available_acquisitions())


@pytest.mark.parametrize("name", sorted(available_acquisitions()))
def test_contract(name, context):
    acquisition = build_acquisition(name, **context)
    assert isinstance(acquisition, nn.Module)
    X = torch.rand(5, 1, 2, generator=torch.Generator().manual_seed(1), requires_grad=True)
    values = acquisition(X)
    assert values.shape == (5,) and values.dtype == torch.float64
    assert torch.isfinite(values).all()
    (grad,) = torch.autograd.grad(values.sum(), X)
    assert grad.shape == X.shape and torch.isfinite(grad).all()
    # Batch entries are independent: the batched value equals the value of each alone.
    with torch.no_grad():
        alone = torch.stack([acquisition(X[i : i + 1])[0] for i in range(5)])
    torch.testing.assert_close(values.detach(), alone)
    # A larger batch shape works too (b1 x b2 x 1 x d -> b1 x b2) for the built-ins.
    assert acquisition(X.detach().reshape(5, 1, 1, 2)).shape == (5, 1)


def test_plugin_registration_and_collision():
    @register_acquisition("test-negative-distance")
    class NegativeDistance(nn.Module):
        def __init__(self, model):
            super().__init__()
            self.model = model

        def forward(self, X):
            return -(X.squeeze(-2) ** 2).sum(-1)

    try:
        assert get_acquisition("test-negative-distance") is NegativeDistance
        assert get_acquisition("TEST-negative-distance") is NegativeDistance
        with pytest.raises(ValueError, match="already registered"):
            register_acquisition("test-negative-distance")(type("Other", (nn.Module,), {}))
        with pytest.raises(ValueError, match="already registered"):
            register_acquisition("ei")(NegativeDistance)
    finally:
        registry_module._REGISTRY.pop("test-negative-distance")


def test_unknown_name_lists_registered_names():
    with pytest.raises(KeyError, match="unknown acquisition 'nope'.*uei"):
        get_acquisition("nope")


def test_build_passes_only_declared_arguments(context):
    seen = {}

    def factory(model, beta):
        seen.update(model=model, beta=beta)
        return nn.Identity()

    build_acquisition(factory, **context)
    assert seen == {"model": context["model"], "beta": 2.0}

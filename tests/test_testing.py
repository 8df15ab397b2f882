"""ubotorch.testing.check_acquisition: passes a correct acquisition, names the property a broken one breaks."""
import pytest
import torch
from torch import nn

from ubotorch.acquisition import ExpectedImprovement, LogExpectedImprovement
from ubotorch.testing import PROPERTIES, check_acquisition, make_test_gp


class MeanMinusStd(nn.Module):
    """A correct user acquisition: 1/m sum_i (mu_i - sigma_i)."""

    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, X):
        mean, variance = self.model.posterior(X.squeeze(-2))
        return (mean - variance.clamp_min(1e-12).sqrt()).mean(0)


class ClosedFormModel(nn.Module):
    """Not a GP: m = 2 'samples', mean_i = a_i sum(sin 3x), variance_i = b_i (1 + |x|^2) / 10, d = 2."""

    dim = 2

    def posterior(self, X):
        shape = (-1,) + (1,) * (X.dim() - 1)
        a, b = torch.tensor([0.5, 1.5]).view(shape), torch.tensor([0.2, 1.0]).view(shape)
        return a * torch.sin(3 * X).sum(-1), b * (1 + (X**2).sum(-1)) / 10


class WrongShape(MeanMinusStd):
    def forward(self, X):
        return super().forward(X).unsqueeze(-1)  # b x 1 instead of b


class Detached(MeanMinusStd):
    def forward(self, X):
        return super().forward(X).detach()


class FlipsBatch(MeanMinusStd):
    def forward(self, X):
        return super().forward(X).flip(0)  # row i gets row b-1-i's value


class FirstSampleOnly(MeanMinusStd):
    def forward(self, X):
        mean, variance = self.model.posterior(X.squeeze(-2))
        return mean[0] - variance[0].sqrt()


class Noisy(MeanMinusStd):
    def forward(self, X):
        return super().forward(X) + 1e-3 * torch.rand(X.shape[:-2], dtype=X.dtype)


class AtMostEightCandidates(MeanMinusStd):
    def forward(self, X):
        if X.shape[0] > 14:
            raise RuntimeError("too many candidates")
        return super().forward(X)


class AlwaysDouble(MeanMinusStd):
    def forward(self, X):
        return super().forward(X).double()


def test_a_correct_user_acquisition_passes_every_property():
    assert check_acquisition(MeanMinusStd) == list(PROPERTIES)


@pytest.mark.parametrize(
    "cls, prop",
    [
        (WrongShape, "shape"),
        (Detached, "gradient"),
        (FlipsBatch, "batch consistency"),
        (FirstSampleOnly, "hyperparameter samples"),
        (Noisy, "deterministic"),
        (AtMostEightCandidates, "unscented"),
        (AlwaysDouble, "float32"),
    ],
)
def test_fails_naming_the_broken_property(cls, prop):
    with pytest.raises(AssertionError, match=f"{cls.__qualname__} fails the contract property '{prop}'"):
        check_acquisition(cls, dims=(2,))


def test_reduction_over_samples_is_checked_as_declared():
    # LogEI is log(mean_i EI_i): it passes as "logmeanexp" and fails as "mean".
    check_acquisition(LogExpectedImprovement, dims=(2,), hyperparameter_reduction="logmeanexp")
    with pytest.raises(AssertionError, match="'hyperparameter samples'.*not the mean"):
        check_acquisition(LogExpectedImprovement, dims=(2,))
    with pytest.raises(ValueError, match="hyperparameter_reduction"):
        check_acquisition(LogExpectedImprovement, hyperparameter_reduction="median")


def test_given_model_sets_the_dimension_and_context_overrides():
    gp = make_test_gp(4, num_samples=2)
    seen = {}

    def factory(model, best_f):
        seen["dim"], seen["best_f"] = model.dim, best_f
        return ExpectedImprovement(model, best_f)

    checked = check_acquisition(factory, gp, context={"best_f": 1.5})
    assert seen == {"dim": 4, "best_f": 1.5}
    assert "hyperparameter samples" in checked
    # A model that is not a ubotorch GP: the per-sample property is skipped (and reported so).
    checked = check_acquisition(factory, ClosedFormModel(), dtypes=(torch.float64,))
    assert "hyperparameter samples" not in checked and "float32" not in checked


def test_make_test_gp_is_fixed():
    a, b = make_test_gp(2), make_test_gp(2)
    assert torch.equal(a.train_X, b.train_X) and torch.equal(a.kernel.lengthscale, b.kernel.lengthscale)
    assert a.num_samples == 3 and a.train_X.dtype == torch.float64


def test_unknown_name_is_a_key_error():
    with pytest.raises(KeyError, match="unknown acquisition"):
        check_acquisition("no-such-acquisition")

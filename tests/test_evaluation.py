import pytest
import torch

from ubotorch.evaluation import perturb, robustness


def test_robustness_of_linear_function_closed_form():
    # f(x) = 2 x0 - x1 far from the boundary: mean = f(x), std = sigma * sqrt(5).
    f = lambda x: 2 * x[0] - x[1]  # noqa: E731
    out = robustness(f, torch.tensor([0.5, 0.5]), 0.01, num_samples=20_000, seed=0)
    assert set(out) == {"mean", "worst", "std"} and all(isinstance(v, float) for v in out.values())
    assert out["mean"] == pytest.approx(0.5, abs=3 * 0.01 * 5**0.5 / 20_000**0.5)
    assert out["std"] == pytest.approx(0.01 * 5**0.5, rel=0.03)
    assert out["worst"] < out["mean"]


def test_coordinates_leaving_the_cube_are_reset():
    x = torch.tensor([0.0, 0.999])
    samples = perturb(x, 0.05, 500, seed=0)
    assert torch.all((samples >= 0) & (samples <= 1))
    reset = samples[:, 0] == 0.0  # about half leave below 0 and are reset to the query's 0.0
    assert 0.35 < reset.double().mean().item() < 0.65


def test_seeded():
    f = lambda x: float(x.sum())  # noqa: E731
    assert robustness(f, torch.tensor([0.3]), 0.1, seed=4) == robustness(f, torch.tensor([0.3]), 0.1, seed=4)


def test_bad_input():
    with pytest.raises(ValueError, match="x must lie in"):
        perturb(torch.tensor([1.5]), 0.1, 10)
    with pytest.raises(ValueError, match="std"):
        perturb(torch.tensor([0.5]), -0.1, 10)
    with pytest.raises(ValueError, match="x must be finite"):
        perturb(torch.tensor([float("nan")]), 0.1, 10)
    with pytest.raises(ValueError, match="non-finite"):
        robustness(lambda x: float("nan"), torch.tensor([0.5]), 0.1, num_samples=3)

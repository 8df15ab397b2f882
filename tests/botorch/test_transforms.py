"""SigmaPointPerturbation: BoTorch's input-perturbation layout, ubotorch's points and bound rule."""
import pytest
import torch
from botorch.models.transforms.input import InputPerturbation

from ubotorch.botorch import SigmaPointPerturbation
from ubotorch.unscented import MonteCarloTransform, UnscentedTransform

UNIT = torch.tensor([[0.0, 0.0], [1.0, 1.0]], dtype=torch.float64)


def test_points_and_layout_equal_the_rules_sigma_points():
    rule = UnscentedTransform(2, std=torch.tensor([0.05, 0.2]), bounds=UNIT)
    transform = SigmaPointPerturbation(rule).eval()
    X = torch.tensor([[[0.5, 0.5], [0.02, 0.9]], [[0.97, 0.1], [0.3, 0.7]], [[0.0, 1.0], [0.5, 0.95]]])  # 3 x 2 x 2
    out = transform(X)
    assert out.shape == (3, 2 * 5, 2)
    # Rows j P .. (j + 1) P - 1 are x_j's points in the rule's order, coordinates leaving the box reset.
    torch.testing.assert_close(out.reshape(3, 2, 5, 2), rule.sigma_points(X))
    assert ((out >= 0) & (out <= 1)).all()
    # BoTorch's own InputPerturbation clamps to the bound instead: different points at the edge.
    clamped = InputPerturbation(rule.offsets, bounds=UNIT).eval()(X)
    assert not torch.allclose(clamped, out)


def test_eval_only_and_other_rules_and_indices():
    rule = MonteCarloTransform(2, std=0.1, num_samples=16, seed=0)
    transform = SigmaPointPerturbation(rule)
    X = torch.rand(4, 1, 2)
    assert torch.equal(transform.train()(X), X)  # training inputs are not perturbed
    assert transform.eval()(X).shape == (4, 16, 2)
    # indices: the rule acts on columns 0 and 2 of a 3-d input; column 1 is copied.
    sub = SigmaPointPerturbation(UnscentedTransform(2, std=0.1), indices=[0, 2]).eval()
    X3 = torch.rand(5, 1, 3)
    out = sub(X3)
    assert out.shape == (5, 5, 3) and torch.equal(out[..., 1], X3[..., 1].expand(5, 5))
    torch.testing.assert_close(out[..., [0, 2]], UnscentedTransform(2, std=0.1).sigma_points(X3[:, 0, [0, 2]]))


def test_bad_arguments():
    with pytest.raises(TypeError, match="IntegrationRule"):
        SigmaPointPerturbation(torch.zeros(5, 2))
    with pytest.raises(ValueError, match="indices"):
        SigmaPointPerturbation(UnscentedTransform(2, std=0.1), indices=[0])

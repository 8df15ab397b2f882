"""The boundary models where they matter: a cliff beyond the edge, and an optimum beside it."""
import math

import pytest
import torch
from scipy import stats

from ubotorch import robust_functions as rf
from ubotorch.boundary import BOUNDARIES, apply_boundary
from ubotorch.evaluation import robustness
from ubotorch.rules import make_rule
from ubotorch.test_functions import SyntheticTestFunction

STD = 0.05
UNIT = torch.tensor([[0.0], [1.0]], dtype=torch.float64)


class CliffRamp(SyntheticTestFunction):
    """f(u) = u on [0, 1] and beyond it below 0; past u = 1 the value falls to -1 (a cliff)."""

    dim = 1
    bounds = UNIT

    def evaluate_true(self, X):
        u = X[..., 0]
        return torch.where(u > 1.0, torch.full_like(u, -1.0), u)


def test_a_point_beside_a_cliff_scores_lower_when_the_noise_lands_beyond_the_edge():
    f, u = CliffRamp(), torch.tensor([1.0 - 0.5 * STD], dtype=torch.float64)
    scores = {b: robustness(lambda s: float(f.evaluate_true(s)), u, STD, num_samples=20_000, seed=0, boundary=b)
              for b in BOUNDARIES}
    assert scores["extend"]["mean"] < min(scores["clip"]["mean"], scores["reset"]["mean"]) - 0.5
    assert scores["extend"]["worst"] == -1.0 and scores["reset"]["worst"] > 0.5
    # Closed form under "extend": P(fall) = 1 - Phi(0.5) = 0.309, J = E[(u + e) 1(e <= c)] - P(fall).
    p_fall = stats.norm.sf(0.5)
    exact = float(u) * (1 - p_fall) - STD * stats.norm.pdf(0.5) - p_fall
    assert scores["extend"]["mean"] == pytest.approx(exact, abs=4 * 1.2 / math.sqrt(20_000))
    quadrature = rf.expected_value(f, u.unsqueeze(0), STD, num_nodes=400, boundary="extend")
    assert float(quadrature[0]) == pytest.approx(exact, abs=5e-3)  # a jump in the integrand: a coarse match
    # The unscented transform sees it too: its point u + sqrt(3) std falls off the cliff.
    points = {b: make_rule("ut", 1, std=STD, bounds=UNIT, boundary=b) for b in BOUNDARIES}
    outcome = {b: float(r.mean_and_variance(f.evaluate_true(r.sigma_points(u.unsqueeze(0))))[0])
               for b, r in points.items()}
    assert outcome["extend"] == pytest.approx(float(u) * 5 / 6 + 1 / 6 * (-1) + (-math.sqrt(3) * STD) / 6)
    assert outcome["extend"] < outcome["reset"] - 0.2


def test_the_robust_optimum_beside_the_edge_moves_inward():
    # The ramp's robust optimum: at the edge under "reset" (a perturbation past it is undone),
    # about two sigma inside under "extend" (where the cliff costs less than the ramp gains).
    f = CliffRamp()
    optimum = {b: rf.find_robust_optimum(lambda U, b=b: rf.expected_value(f, U, STD, num_nodes=400, boundary=b), 1)
               for b in ("extend", "reset")}
    u_reset, u_extend = float(optimum["reset"][0][0]), float(optimum["extend"][0][0])
    assert u_reset > 1 - 0.5 * STD
    assert 1 - 3 * STD < u_extend < 1 - STD
    # Monte Carlo agrees that the inward point is the better one when the noise lands where it falls.
    inward, edge = (robustness(lambda s: float(f.evaluate_true(s)), torch.tensor([x], dtype=torch.float64), STD,
                               num_samples=20_000, seed=1)["mean"] for x in (u_extend, u_reset))
    assert inward > edge + 0.1


def test_apply_boundary_names_the_models():
    points, centre = torch.tensor([[[-0.1, 0.5], [1.2, 0.9]]]), torch.tensor([[[0.3, 0.4]]])
    assert torch.equal(apply_boundary(points, centre, "extend"), points)
    assert apply_boundary(points, centre, "reset").tolist() == [[[0.3, 0.5], [0.3, 0.9]]]
    assert torch.allclose(apply_boundary(points, centre, "clip"), torch.tensor([[[0.0, 0.5], [1.0, 0.9]]]))
    with pytest.raises(ValueError, match="boundary must be one of"):
        apply_boundary(points, centre, "wrap")

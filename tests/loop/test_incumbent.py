"""The loop's incumbent rules, on data where they disagree.

Observations on the grid 0, 0.1, ..., 1 with sigma_x = 0.1 / sqrt(3): the default d = 1 rule
(kappa = 2) puts the side sigma points at +-sqrt(3) sigma_x = +-0.1, i.e. ON the neighbouring
observations, and the GP (nugget 1e-6) interpolates them, so the unscented outcome of each
observed point is known in closed form whatever the fitted lengthscales:
UO(x_k) = 2/3 y_k + 1/6 (y_{k-1} + y_{k+1}) (a neighbour outside [0, 1] is reset to x_k).

The data: a broad plateau around 0.3 (best y 1.05) and a narrow spike at 0.7 (y 1.5) between
two drops (y -1). UO(0.3) = 0.7 + 1/3 = 1.033 and UO(0.7) = 1 - 1/3 = 0.667: the unscented rule
answers 0.3, the best observation 0.7, and with a tiny input noise UO -> mu -> y answers 0.7.
"""
import math

import pytest
import torch

from ubotorch import BayesianOptimizer
from ubotorch.acquisition import UnscentedExpectedImprovement

GRID = [0.0, 0.1, 0.2, 0.3, 0.4, 0.5, 0.6, 0.7, 0.8, 0.9, 1.0]
VALUES = [0.0, 0.9, 1.0, 1.05, 1.0, 0.9, -1.0, 1.5, -1.0, 0.0, 0.0]
SIGMA_X = 0.1 / math.sqrt(3.0)


def _unscented_outcome_by_hand():
    uo = []
    for k, y in enumerate(VALUES):
        left = VALUES[k - 1] if k > 0 else y  # a point leaving [0, 1] is reset to x_k
        right = VALUES[k + 1] if k + 1 < len(VALUES) else y
        uo.append(2 / 3 * y + 1 / 6 * (left + right))
    return uo


def _optimizer(incumbent, input_noise_std=SIGMA_X, acquisition="uei"):
    bounds = torch.tensor([[0.0], [1.0]])
    opt = BayesianOptimizer(bounds, acquisition=acquisition, incumbent=incumbent, input_noise_std=input_noise_std,
                            n_init=len(GRID), hyperparameters="map", seed=0)
    for x, y in zip(GRID, VALUES):
        opt.tell(torch.tensor([x]), y)
    return opt


def test_the_data_make_the_rules_disagree():
    uo = _unscented_outcome_by_hand()
    assert GRID[max(range(len(uo)), key=uo.__getitem__)] == 0.3
    assert GRID[max(range(len(VALUES)), key=VALUES.__getitem__)] == 0.7


def test_unscented_rule_answers_the_plateau():
    opt = _optimizer("unscented")
    assert opt.incumbent().item() == pytest.approx(0.3, abs=1e-12)
    assert opt.result().x_best.item() == pytest.approx(0.3, abs=1e-12)
    assert opt.result().history[-1]["incumbent_uo"] == pytest.approx(_unscented_outcome_by_hand()[3], abs=1e-4)


def test_best_rule_answers_the_spike():
    opt = _optimizer("best")
    assert opt.incumbent().item() == pytest.approx(0.7, abs=1e-12)
    assert opt.result().x_best.item() == pytest.approx(0.7, abs=1e-12)


def test_unscented_rule_with_tiny_noise_answers_the_spike():
    assert _optimizer("unscented", input_noise_std=1e-4).incumbent().item() == pytest.approx(0.7, abs=1e-12)


@pytest.mark.parametrize("incumbent", ["unscented", "best"])
def test_acquisition_receives_best_f_max_y(incumbent):
    # best_f is the best observation (1.5), not the incumbent's value (1.05) nor its UO (1.033).
    seen = []

    def spy(model, best_f, transform):
        seen.append(float(best_f))
        return UnscentedExpectedImprovement(model, best_f, transform)

    opt = _optimizer(incumbent, acquisition=spy)
    opt.ask()
    assert seen == [1.5]

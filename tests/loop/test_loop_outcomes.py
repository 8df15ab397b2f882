"""The unscented outcome at the observed points is computed once per model and reused."""
import pytest
import torch

from ubotorch import BayesianOptimizer, GaussianMixture

FAST = dict(num_samples=4, burn_in=10, num_restarts=4, raw_samples=64)


@pytest.mark.parametrize("maximize", [True, False])
def test_one_batch_per_iteration_gives_the_incumbent_its_value_and_the_result(maximize, monkeypatch):
    f = GaussianMixture()
    opt = BayesianOptimizer(f.bounds, n_init=3, seed=2, input_noise_std=0.05, maximize=maximize,
                            incumbent="unscented", **FAST)
    calls = []
    original = BayesianOptimizer._unscented_outcome

    def counted(self, X_unit):
        calls.append(X_unit.shape[0])
        return original(self, X_unit)

    monkeypatch.setattr(BayesianOptimizer, "_unscented_outcome", counted)
    objective = f if maximize else (lambda x: -f(x))
    result = opt.run(objective, 3, progress=False)
    # One batch over all observed points per fitted model (3 initial + 3 BO evaluations: 4 fits), none in result().
    assert calls == [3, 4, 5, 6]
    final = result.history[-1]
    assert final.incumbent_uo == float(result.unscented_outcomes[result.incumbent_index])
    assert final.incumbent == result.x_best.tolist()
    # The cached batch is the model's: recomputed from scratch it is the same.
    fresh = original(opt, torch.stack(opt._X)) * opt._sign
    assert torch.equal(fresh, result.unscented_outcomes)

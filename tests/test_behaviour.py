"""The paper's claim on RKHS: UBO settles in the safe basin, BO at the narrow peak."""
import pytest
import torch

from ubotorch import BayesianOptimizer, RKHS


def _incumbent(acquisition, incumbent, seed):
    f = RKHS()
    # The authors' RKHS settings (REFERENCE section 2): fixed signal variance sigma_s = 3.93.
    opt = BayesianOptimizer(f.bounds, acquisition=acquisition, incumbent=incumbent, input_noise_std=0.01,
                            n_init=5, seed=seed, signal_variance=3.93)
    return opt.run(f, 45, progress=False).x_best.item()


@pytest.mark.slow
def test_ubo_safe_basin_bo_narrow_peak():
    torch.set_num_threads(1)
    ubo = [_incumbent("uei", "unscented", seed) for seed in range(10)]
    bo = [_incumbent("ei", "best", seed) for seed in range(10)]
    assert sum(x < 0.2 for x in ubo) >= 8, ubo
    assert sum(x > 0.8 for x in bo) >= 5, bo

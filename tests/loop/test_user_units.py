"""The input noise in user units: per-axis sigma, answers measured in the optimiser's units, and
the input covariance written to the log and restored by resume."""
import json

import pytest
import torch

from ubotorch import BayesianOptimizer, robustness
from ubotorch.loop.config import LoopConfig

BOUNDS = torch.tensor([[-5.0, 0.0], [10.0, 15.0]], dtype=torch.float64)  # Branin's box, not [0, 1]^2
COVARIANCE = torch.tensor([[0.0025, 0.0010], [0.0010, 0.0016]], dtype=torch.float64)


def branin(x):
    x1, x2 = float(x[0]), float(x[1])
    b, c = 5.1 / (4 * torch.pi**2), 5 / torch.pi
    return -((x2 - b * x1**2 + c * x1 - 6) ** 2 + 10 * (1 - 1 / (8 * torch.pi)) * torch.cos(torch.tensor(x1)) + 10)


def _run(tmp_path, name, n_iter, **options):
    log = tmp_path / f"{name}.jsonl"
    optimizer = BayesianOptimizer(BOUNDS, acquisition="uei", hyperparameters="map", n_init=3, seed=5, num_restarts=2,
                                  raw_samples=32, log_path=log, **options)
    optimizer.run(branin, n_iter, progress=False)
    return optimizer, log


def test_the_answer_is_measured_in_the_optimisers_units(tmp_path):
    # The quickstart pattern on a box that is not the unit cube: x_best goes in as it is.
    optimizer, _ = _run(tmp_path, "answer", 1)
    x = optimizer.result().x_best
    figures = robustness(branin, x, 0.05, num_samples=200, seed=0, bounds=BOUNDS)
    unit = robustness(lambda u: branin(BOUNDS[0] + u * (BOUNDS[1] - BOUNDS[0])),
                      (x - BOUNDS[0]) / (BOUNDS[1] - BOUNDS[0]), 0.05, num_samples=200, seed=0)
    assert figures == pytest.approx(unit, rel=1e-12)
    with pytest.raises(ValueError, match="outside bounds"):
        robustness(branin, x, 0.05, bounds=torch.tensor([[0.0, 0.0], [1.0, 1.0]]))


def test_per_axis_noise_std(tmp_path):
    # One sigma per axis (normalised units): the sigma points spread by each axis' own sigma; the
    # log keeps the tuple and resume reads it back; a wrong count is refused by name.
    optimizer, log = _run(tmp_path, "axes", 0, input_noise_std=(0.01, 0.1), rule="ut")
    spread = optimizer.transform.offsets.abs().max(0).values
    assert spread.tolist() == pytest.approx([0.01 * 3**0.5, 0.1 * 3**0.5])  # sqrt(d + kappa) = sqrt(3)
    assert json.loads(log.read_text().splitlines()[0])["input_noise_std"] == [0.01, 0.1]
    assert BayesianOptimizer.resume(log).config.input_noise_std == (0.01, 0.1)
    with pytest.raises(ValueError, match="input_noise_std must be one float or 2 of them"):
        BayesianOptimizer(BOUNDS, input_noise_std=(0.01, 0.1, 0.2))
    with pytest.raises(ValueError, match="input_noise_std"):
        LoopConfig(input_noise_std=(0.01, -0.1))


def test_input_covariance_is_logged_restored_and_a_different_one_refused(tmp_path):
    _, log = _run(tmp_path, "covariance", 0, input_covariance=COVARIANCE)
    assert json.loads(log.read_text().splitlines()[0])["input_covariance"] == COVARIANCE.tolist()
    resumed = BayesianOptimizer.resume(log)
    assert torch.equal(resumed.input_covariance, COVARIANCE)
    fresh = BayesianOptimizer(BOUNDS, input_covariance=COVARIANCE)
    assert torch.equal(resumed.transform.offsets, fresh.transform.offsets)
    assert torch.equal(BayesianOptimizer.resume(log, input_covariance=COVARIANCE.clone()).input_covariance, COVARIANCE)
    with pytest.raises(ValueError, match="input_covariance differs"):
        BayesianOptimizer.resume(log, input_covariance=2 * COVARIANCE)
    _, plain = _run(tmp_path, "plain", 0)
    with pytest.raises(ValueError, match="the run had none"):
        BayesianOptimizer.resume(plain, input_covariance=COVARIANCE)


def test_a_callable_covariance_is_logged_by_name_and_needed_again(tmp_path):
    def per_point(X):
        return COVARIANCE.expand(*X.shape[:-1], 2, 2)

    _, log = _run(tmp_path, "callable", 0, input_covariance=per_point)
    assert json.loads(log.read_text().splitlines()[0])["input_covariance"]["callable"].endswith("per_point")
    with pytest.raises(ValueError, match="pass it again"):
        BayesianOptimizer.resume(log)
    assert BayesianOptimizer.resume(log, input_covariance=per_point).input_covariance is per_point


def test_resume_without_the_covariance_gives_the_uninterrupted_proposals(tmp_path):
    whole, _ = _run(tmp_path, "whole", 4, input_covariance=COVARIANCE)
    _, log = _run(tmp_path, "cut", 2, input_covariance=COVARIANCE)
    resumed = BayesianOptimizer.resume(log)  # no covariance passed: the log's
    resumed.run(branin, 4, progress=False)
    assert [r.x for r in resumed.history] == [r.x for r in whole.history]
    assert resumed.result().x_best.tolist() == whole.result().x_best.tolist()


def test_a_run_spec_with_per_axis_noise_reads_back_as_written():
    # The runner refuses a run file whose spec line differs from the spec: a tuple must not.
    import dataclasses

    from ubotorch.experiments.studies.protocols import ROBUST
    from ubotorch.experiments.framework.spec import RunSpec, make_specs

    base = ROBUST["branin"]
    protocol = {"branin": dataclasses.replace(base, loop={**base.loop, "input_noise_std": (0.05, 0.02)})}
    spec = make_specs(protocol, "ubotorch.experiments.studies.robust:make_problem", ["branin"], 1, methods=["ubo-map"])[0]
    assert spec.loop.input_noise_std == (0.05, 0.02)
    line = json.loads(json.dumps(spec.to_dict()))
    assert line == spec.to_dict() and RunSpec.from_dict(line).loop == spec.loop

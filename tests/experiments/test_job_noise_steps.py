"""``ubotorch grasp --noise``: the quality map and the lift-and-shake check follow the job's noise model."""
import json

import numpy as np
import pytest
import torch

from kinematics.se3 import se3_log
from ubotorch.evaluation import expected_under_noise
from ubotorch.experiments.job.grasp_job import build_objective, run_grasp_job, write_outputs
from ubotorch.experiments.job.grasp_options import GraspJobOptions
from ubotorch.experiments.validation.physical_trials import PhysicalTrials
from ubotorch.experiments.job.landscape import expected_under_covariance
from ubotorch.loop.seeding import derive_seed


def test_a_diagonal_covariance_gives_the_isotropic_closed_form():
    values = np.random.default_rng(0).random((7, 5))
    np.testing.assert_allclose(expected_under_covariance(values, np.diag([0.08 ** 2] * 2)),
                               expected_under_noise(values, 0.08), atol=1e-12, rtol=0)


def test_a_correlated_covariance_matches_brute_force_monte_carlo():
    rng = np.random.default_rng(1)
    values = rng.random((6, 5))
    covariance = np.array([[0.05 ** 2, 0.8 * 0.05 * 0.12], [0.8 * 0.05 * 0.12, 0.12 ** 2]])
    eps = rng.multivariate_normal(np.zeros(2), covariance, 400_000)
    rows, columns = values.shape
    brute = np.empty_like(values)
    for row in range(rows):
        for column in range(columns):
            cx, cy = (column + 0.5) / columns, (row + 0.5) / rows
            x, y = cx + eps[:, 0], cy + eps[:, 1]
            x, y = np.where((x < 0) | (x > 1), cx, x), np.where((y < 0) | (y > 1), cy, y)  # the reset rule
            brute[row, column] = values[np.minimum((y * rows).astype(int), rows - 1),
                                        np.minimum((x * columns).astype(int), columns - 1)].mean()
    exact = expected_under_covariance(values, covariance)
    assert np.abs(exact - brute).max() < 4e-3  # 5 standard errors of a mean of 400k draws of values in [0, 1]
    assert np.abs(exact - expected_under_noise(values, 0.09)).max() > 0.02  # the correlation matters


@pytest.mark.parametrize("covariance", [np.eye(3), np.array([[1.0, 2.0], [2.0, 1.0]])])
def test_a_bad_covariance_is_refused(covariance):
    with pytest.raises(ValueError, match="covariance must be a 2 x 2 positive definite"):
        expected_under_covariance(np.zeros((3, 3)), covariance)


@pytest.fixture(scope="module")
def palm_job(tmp_path_factory):
    out = tmp_path_factory.mktemp("noise-steps") / "out"
    options = GraspJobOptions(object="bottle", noise="palm:2mm,1deg", init=3, iters=1, robustness_samples=2,
                              map_resolution=5, validate=3, quiet=True, out=str(out))
    job = run_grasp_job(options, build_objective(options))
    return job, write_outputs(job)


def test_the_quality_map_takes_its_expectation_under_the_jobs_covariance(palm_job):
    job, result = palm_job
    landscape, covariance = job.landscape, job.physical.centre_covariance.numpy()
    np.testing.assert_array_equal(landscape.covariance, covariance)
    np.testing.assert_allclose(landscape.expected, expected_under_covariance(landscape.values, covariance),
                               atol=1e-15, rtol=0)
    assert np.ptp(landscape.values) > 0.0
    assert np.abs(landscape.expected - expected_under_noise(landscape.values, job.options.input_noise)).max() > 1e-6
    optimum = result["robust_optimum"]
    assert optimum["parameter_covariance"] == result["noise"]["parameter_covariance"]
    assert optimum["expected_quality"] == float(landscape.expected.max())
    assert "palm:2mm,1deg" in optimum["noise"] and "palm:2mm,1deg" in result["noise"]["quality_map_noise"]


def test_the_lift_and_shake_trials_are_drawn_from_the_physical_noise(palm_job):
    job, result = palm_job
    lines = [json.loads(line) for line in (job.options.out_dir / "validation.jsonl").read_text().splitlines()]
    header, trials = lines[0], lines[1:]
    assert header["noise"] == "--noise palm:2mm,1deg (6-DoF palm errors)" == result["validation"]["noise"]
    assert "palm:2mm,1deg" in result["noise"]["lift_and_shake_noise"] and len(trials) == 3
    draw = PhysicalTrials(job.physical, job.options.noise)
    seed = derive_seed("validate", job.options.label, job.options.seed)
    for trial in trials:  # each trial grasped at the physical model's noisy pose of its own seed
        assert trial["params"] == job.chosen.x
        np.testing.assert_array_equal(np.array(trial["hand_pose"]),
                                      draw.hand_pose(job.objective.simulator, job.chosen.x, seed, trial["index"]))


def test_the_trials_perturbations_have_the_physical_covariance(palm_job):
    job, _ = palm_job
    simulator, model, x = job.objective.simulator, job.physical, job.chosen.x
    draw = PhysicalTrials(model, job.options.noise)
    poses = torch.as_tensor(np.stack([draw.hand_pose(simulator, x, 11, i) for i in range(3000)]))
    palm = torch.as_tensor(simulator.hand_pose(x)) @ simulator.palm_in_base
    twists = se3_log(torch.linalg.inv(palm) @ poses @ simulator.palm_in_base)
    factor = torch.linalg.cholesky(model.palm_covariance(torch.tensor([x], dtype=torch.float64))[0])
    white = torch.linalg.solve_triangular(factor, twists.T, upper=False)
    # Whitened by the model's palm covariance, the 3000 draws have covariance I (entries ~0.02 sampling error).
    assert float((torch.cov(white) - torch.eye(6, dtype=torch.float64)).abs().max()) < 0.12
    assert float(white.mean(dim=1).abs().max()) < 0.08

"""The exact robust values under each boundary model, and the stored optima they give."""
import pytest
import torch

from ubotorch import robust_functions as rf
from ubotorch.evaluation import perturb
from ubotorch.experiments.studies import robust
from ubotorch.experiments.studies.boundary_optima import BOUNDARY_OPTIMA

BOUNDARIES = ("extend", "reset", "clip")


class EdgeBumps(rf.GaussianBumps):
    """Two bumps, one beside the edge u = 1 (where the boundary models differ most)."""

    def __init__(self, dim: int) -> None:
        super().__init__()
        self.dim, self.bounds = dim, torch.tensor([[0.0] * dim, [1.0] * dim], dtype=torch.float64)
        self._set([1.0, 0.5], [[0.97] * dim, [0.2] * dim], [[1 / (2 * 0.04**2)] * dim, [1 / (2 * 0.2**2)] * dim])


@pytest.mark.parametrize("boundary", BOUNDARIES)
@pytest.mark.parametrize("dim", [1, 2])
def test_closed_form_equals_quadrature(dim, boundary):
    function = EdgeBumps(dim)
    U = torch.rand(16, dim, generator=torch.Generator().manual_seed(0), dtype=torch.float64)
    U[0], U[1] = 0.99, 0.02  # next to the edges
    closed = function.expected(U, 0.05, boundary)
    quadrature = rf.expected_value(function, U, 0.05, num_nodes=200 if dim == 1 else 96, boundary=boundary)
    assert torch.allclose(closed, quadrature, rtol=1e-7, atol=1e-10)
    others = [function.expected(U[:1], 0.05, b) for b in BOUNDARIES if b != boundary]
    assert all(abs(float(other - closed[:1])) > 1e-3 for other in others)


@pytest.mark.parametrize("boundary", BOUNDARIES)
def test_closed_form_equals_monte_carlo(boundary):
    # Hartmann-3 near a corner: the mean of f over perturbations with the same boundary model.
    function, n = rf.Hartmann3(), 200_000
    u = torch.tensor([0.97, 0.5, 0.02], dtype=torch.float64)
    values = function.evaluate_true(perturb(u, 0.05, n, seed=1, boundary=boundary))
    exact = float(function.expected(u.unsqueeze(0), 0.05, boundary)[0])
    assert float(values.mean()) == pytest.approx(exact, abs=4 * float(values.std()) / n**0.5)


def test_the_models_differ_only_near_the_edge():
    function = rf.Branin()
    inside, edge = torch.tensor([[0.5, 0.5]], dtype=torch.float64), torch.tensor([[0.98, 0.17]], dtype=torch.float64)
    values = {b: (float(function.expected(inside, boundary=b)[0]), float(function.expected(edge, boundary=b)[0]))
              for b in BOUNDARIES}
    assert values["extend"][0] == pytest.approx(values["reset"][0], rel=1e-9)
    assert values["extend"][0] == pytest.approx(values["clip"][0], rel=1e-9)
    assert len({round(v[1], 6) for v in values.values()}) == 3


@pytest.mark.parametrize("boundary", ["extend", "clip"])
@pytest.mark.parametrize("name", ["rkhs", "peak1", "peak4", "branin", "hartmann3", "hartmann6"])
def test_stored_optima_are_recomputed(name, boundary):
    cls, _, std = robust.FUNCTIONS[name]
    function = cls()
    expected = robust.exact_expectation(function, std, boundary)
    starts = torch.tensor([robust.robust_optimum(name)[0]], dtype=torch.float64)
    u, value = rf.find_robust_optimum(expected, function.dim, starts=starts)
    stored_u, stored_value = BOUNDARY_OPTIMA[boundary][name]
    assert value == pytest.approx(stored_value, abs=2e-6, rel=1e-6)
    assert u.tolist() == pytest.approx(list(stored_u), abs=1e-4)
    # J* under the stored point agrees too (the problem's regret is measured against it).
    assert float(expected(torch.tensor([stored_u], dtype=torch.float64))[0]) == pytest.approx(stored_value, abs=2e-6)


def test_problems_measure_under_their_boundary_model():
    plain, extended = robust.make_problem("branin"), robust.make_problem("branin~extend")
    u = torch.tensor(BOUNDARY_OPTIMA["extend"]["branin"][0], dtype=torch.float64)
    assert extended.robustness(u, 50, 0)["regret"] == pytest.approx(0.0, abs=1e-5)
    assert plain.robustness(u, 50, 0)["regret"] > 0.1  # the reset optimum is elsewhere
    with pytest.raises(ValueError, match="~extend"):
        robust.make_problem("branin~wrap")


def test_the_extend_suite_runs_every_arm_where_the_noise_lands():
    from ubotorch.experiments.studies.protocols import ROBUST, ROBUST_EXTEND
    from ubotorch.experiments.framework.spec import make_specs

    assert set(ROBUST_EXTEND) == {f"{name}~extend" for name in robust.FUNCTIONS}
    specs = make_specs(ROBUST_EXTEND, "ubotorch.experiments.studies.robust:make_problem", ["peak4~extend"], 1)
    assert {s.method for s in specs} >= {"bo-map", "ubo-auto-map", "ubo-auto-cont-map", "ubo-auto-cont-ds-mcmc",
                                         "botorch-exp-32"}
    ds = next(s for s in specs if s.method == "ubo-auto-cont-ds-map").loop
    assert (ds.incumbent, ds.lengthscale_prior, ds.rule) == ("continuous", "dim-scaled", "auto")
    for spec in specs:
        assert (spec.loop.boundary, spec.loop.sigma_point_model) == ("extend", "extend"), spec.method
        assert spec.seed_key == "peak4" and spec.n_iter == ROBUST["peak4"].n_iter
    reset = make_specs(ROBUST, "ubotorch.experiments.studies.robust:make_problem", ["peak4"], 1, methods=["ubo-map"])[0]
    same = next(s for s in specs if s.method == "ubo-map")
    assert same.loop.seed == reset.loop.seed  # the reset study's initial designs, pair by pair


def test_the_grasp_extend_suite_runs_the_beyond_study_seeds_where_the_noise_lands():
    from ubotorch.experiments.studies.protocols import BEYOND, ROBUST_GRASP_EXTEND
    from ubotorch.experiments.framework.spec import make_specs
    from ubotorch.loop.config import LoopConfig

    assert set(ROBUST_GRASP_EXTEND) == {"bottle~6d~extend", "glass~6d~extend"}
    specs = make_specs(ROBUST_GRASP_EXTEND, "ubotorch.experiments.studies.robust:make_problem", ["glass~6d~extend"], 2)
    beyond = make_specs(BEYOND, "ubotorch.experiments.studies.beyond:make_problem", ["glass~6d"], 2)
    assert {s.method for s in specs} == {"bo-mcmc", "ubo-auto-cont-floor-mcmc"}
    for spec in specs:
        assert (spec.loop.boundary, spec.loop.sigma_point_model) == ("extend", "extend"), spec.method
        assert spec.loop.hyperparameters == "mcmc" and spec.n_iter == BEYOND["glass~6d"].n_iter
        twin = next(s for s in beyond if s.run == spec.run)
        assert spec.loop.seed == twin.loop.seed  # the beyond study's initial designs, pair by pair
    ubo = next(s for s in specs if s.method == "ubo-auto-cont-floor-mcmc").loop
    protocol = BEYOND["glass~6d"].loop
    # The library's options on the grasp protocol: what only the protocol sets differs from LoopConfig().
    assert ubo.replace(**{k: getattr(LoopConfig(), k) for k in protocol}, seed=0) == \
        LoopConfig(incumbent="continuous", lengthscale_floor="noise")
    problem = robust.make_problem("glass~6d~extend")
    assert problem.name == "glass~6d~extend" and problem.bounds.shape == (2, 6)
    with pytest.raises(ValueError, match="glass~6d~extend"):
        robust.make_problem("glass~6d~clip")

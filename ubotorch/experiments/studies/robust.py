"""The robust study's problems: which robust BO gives the safest answer per evaluation.

``ubotorch reproduce robust --suite standard|smoke|extend|grasp-extend`` runs the methods of
``ubotorch.experiments.loops.methods.METHODS`` (plain BO, UBO with each integration rule, BoTorch's
risk-averse BO) on the problems of ``protocols.ROBUST`` (or ``ROBUST_SMOKE``), all from the same
initial designs with the same budgets. The workers build a problem by name with
:func:`make_problem`; a synthetic problem measures its answer at every iteration by

- mean / worst / std of the true function over Monte Carlo perturbations (the protocol's reset
  rule, common random numbers per run), and
- regret = J* - J(x): the exact robust value J (``ubotorch.robust_functions``: quadrature, or a
  closed form) against the robust optimum J* found by dense quadrature;

the grasp problem measures mean / worst / std only (its robust optimum is unknown). Both follow
the protocol's reset rule; a problem named ``<function>~extend`` or ``<function>~clip`` measures
under that boundary model (``ubotorch.boundary``) against its own robust optimum
(``boundary_optima.BOUNDARY_OPTIMA``), and the beyond study's 6-D grasp problems as
``<name>~extend`` (``--suite grasp-extend``) measure where the noise lands, beyond the box.
"""
from __future__ import annotations

import argparse
from pathlib import Path
from typing import Callable, Dict, List, Tuple, Type, Union

import torch

from ubotorch import robust_functions as rf
from ubotorch.evaluation import perturb, robustness_profile
from ubotorch.test_functions import RKHS, GaussianMixture, SyntheticTestFunction

from ubotorch.experiments.framework.spec import Problem

from .protocols import ROBUST_GRASP_EXTEND

__all__ = ["FUNCTIONS", "ROBUST_OPTIMA", "exact_expectation", "figures", "make_problem", "robust_measure"]

#: name -> (class, label, input noise sigma on the unit cube)
FUNCTIONS: Dict[str, Tuple[Type[SyntheticTestFunction], str, float]] = {
    "rkhs": (RKHS, "RKHS (paper, sigma 0.01)", 0.01),
    "gmix": (GaussianMixture, "G-Mix (paper, sigma 0.1)", 0.1),
    "peak1": (rf.NarrowPeak1, "Narrow peak 1-D", rf.NarrowPeak1.input_noise_std),
    "peak2": (rf.NarrowPeak2, "Narrow peak 2-D", rf.NarrowPeak2.input_noise_std),
    "peak4": (rf.NarrowPeak4, "Narrow peak 4-D", rf.NarrowPeak4.input_noise_std),
    "bertsimas": (rf.BertsimasPolynomial, "Bertsimas et al. polynomial", rf.BertsimasPolynomial.input_noise_std),
    "branin": (rf.Branin, "Branin", rf.Branin.input_noise_std),
    "hartmann3": (rf.Hartmann3, "Hartmann-3", rf.Hartmann3.input_noise_std),
    "hartmann6": (rf.Hartmann6, "Hartmann-6", rf.Hartmann6.input_noise_std),
}
#: The grasp problem of the study (``ubotorch.experiments.studies.grasp``).
GRASP_PROBLEM = "bottle"

#: Robust optima (unit cube, J*) of the paper's functions, by ``robust_functions.find_robust_optimum``
#: on ``expected_value`` (tests/test_robust_functions.py recomputes them).
ROBUST_OPTIMA: Dict[str, Tuple[Tuple[float, ...], float]] = {
    "rkhs": ((0.077565,), 4.93822),
    "gmix": ((0.444586, 0.482886), 0.09693),
}


def exact_expectation(function: SyntheticTestFunction, std: float,
                      boundary: str = "reset") -> Callable[[torch.Tensor], torch.Tensor]:
    """J(U: n x d unit-cube points) -> n of ``function`` under the noise ``std`` and the boundary
    model ``boundary`` (closed form or quadrature)."""
    if isinstance(function, rf.RobustTestFunction):
        return lambda U: function.expected(U, std, boundary)
    return lambda U: rf.expected_value(function, U, std, boundary=boundary)


def robust_optimum(name: str, boundary: str = "reset") -> Tuple[Tuple[float, ...], float]:
    """(u*, J*) of the synthetic problem ``name`` under ``boundary`` (stored, see
    :data:`ROBUST_OPTIMA` and ``boundary_optima.BOUNDARY_OPTIMA``)."""
    if boundary != "reset":
        from .boundary_optima import BOUNDARY_OPTIMA

        return BOUNDARY_OPTIMA[boundary][name]
    cls = FUNCTIONS[name][0]
    if name in ROBUST_OPTIMA:
        return ROBUST_OPTIMA[name]
    return tuple(cls.robust_optimizer), float(cls.robust_optimal_value)


def robust_measure(function: SyntheticTestFunction, std: float, optimum: float, boundary: str = "reset"):
    """The runner's ``Problem.robustness``: ``(u: d, num_samples, seed) -> {mean, worst, std, regret}``.

    mean / worst / std: of f at ``perturb(u, std, num_samples, seed, boundary)`` (user units);
    regret: ``optimum - J(u)``, J exact (quadrature or closed form) under the same boundary model.
    """
    bounds = torch.as_tensor(function.bounds, dtype=torch.float64)
    expected = exact_expectation(function, std, boundary)

    def measure(u: torch.Tensor, num_samples: int, seed: int) -> Dict[str, float]:
        u = torch.as_tensor(u, dtype=torch.float64)
        samples = perturb(u, std, num_samples, seed, boundary)
        values = function.evaluate_true(bounds[0] + samples * (bounds[1] - bounds[0]))
        profile = robustness_profile(values)
        value = float(expected(u.unsqueeze(0))[0])
        return {"mean": profile["mean"], "worst": profile["worst"], "std": profile["std"],
                "regret": optimum - value}

    return measure


def make_problem(name: str) -> Problem:
    """The robust study's problem ``name``: a function of :data:`FUNCTIONS`, or the grasp problem."""
    if name == GRASP_PROBLEM:
        from .grasp import make_problem as grasp_problem

        problem = grasp_problem(name)
        problem.label = f"Grasp: {problem.label}"
        return problem
    if name in ROBUST_GRASP_EXTEND:  # "<beyond problem>~extend"
        from .beyond import make_problem as beyond_problem

        # Measured by the runs' sampled robustness, under the loop's boundary.
        problem = beyond_problem(name.rpartition("~")[0])
        problem.name, problem.label = name, f"Grasp: {problem.label}, noise extends"
        return problem
    base, _, boundary = name.partition("~")
    if base not in FUNCTIONS or boundary not in ("", "extend", "clip"):
        raise ValueError(f"problem must be one of {sorted([*FUNCTIONS, GRASP_PROBLEM])}, a function's name "
                         f"with '~extend' or '~clip', or one of {sorted(ROBUST_GRASP_EXTEND)}, "
                         f"got {name!r}")
    cls, label, std = FUNCTIONS[base]
    boundary = boundary or "reset"
    function = cls()
    label = label if boundary == "reset" else f"{label}, noise {boundary}s"
    return Problem(name=name, bounds=cls.bounds, objective=function, true_objective=function, label=label,
                   robustness=robust_measure(function, std, robust_optimum(base, boundary)[1], boundary))


def figures(out_dir: Union[str, Path], args: argparse.Namespace) -> List[Path]:
    """The study's own figures: none beyond the report's (``robust_report``)."""
    return []

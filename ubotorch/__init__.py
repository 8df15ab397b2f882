"""ubotorch: Unscented Bayesian Optimization in PyTorch.

Bayesian optimisation that stays safe under input noise: the unscented transform propagates the
noise through the acquisition (UEI) and the choice of the answer (unscented outcome).
"""
from .acquisition import (
    ExpectedImprovement,
    LogExpectedImprovement,
    PosteriorMean,
    ProbabilityOfImprovement,
    Unscented,
    UnscentedExpectedImprovement,
    UnscentedLogExpectedImprovement,
    UnscentedOutcome,
    UnscentedUpperConfidenceBound,
    UpperConfidenceBound,
    available_acquisitions,
    build_acquisition,
    get_acquisition,
    register_acquisition,
)
from .design import latin_hypercube, sobol
from .evaluation import robustness
from .loop import BayesianOptimizer, Result
from .models import GP, Matern52Kernel, RBFKernel, fit_map, sample_hyperparameters
from .optim import optimize_acquisition
from .test_functions import RKHS, GaussianMixture
from .unscented import IntegrationRule, MonteCarloTransform, SphericalCubatureTransform, UnscentedTransform

__version__ = "0.1.0"

__all__ = [
    "BayesianOptimizer",
    "ExpectedImprovement",
    "GP",
    "GaussianMixture",
    "IntegrationRule",
    "LogExpectedImprovement",
    "Matern52Kernel",
    "MonteCarloTransform",
    "PosteriorMean",
    "ProbabilityOfImprovement",
    "RBFKernel",
    "RKHS",
    "Result",
    "SphericalCubatureTransform",
    "Unscented",
    "UnscentedExpectedImprovement",
    "UnscentedLogExpectedImprovement",
    "UnscentedOutcome",
    "UnscentedTransform",
    "UnscentedUpperConfidenceBound",
    "UpperConfidenceBound",
    "available_acquisitions",
    "build_acquisition",
    "fit_map",
    "get_acquisition",
    "latin_hypercube",
    "optimize_acquisition",
    "register_acquisition",
    "robustness",
    "sample_hyperparameters",
    "sobol",
]

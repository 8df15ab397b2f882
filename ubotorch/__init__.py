"""ubotorch: Unscented Bayesian Optimization in PyTorch.

Bayesian optimisation that stays safe under input noise: the unscented transform propagates the
noise through the acquisition (UEI) and the choice of the answer (unscented outcome).

Names are exported lazily (PEP 562): ``import ubotorch`` is cheap (the command line checks its
options before torch loads), and the first use of a name imports the module that defines it.
"""
from importlib import import_module

__version__ = "0.1.0"

_WHERE = {
    "BayesianOptimizer": "loop",
    "Result": "result",
    "LoopConfig": "config",
    "PRESETS": "config",
    "ExpectedImprovement": "acquisition",
    "LogExpectedImprovement": "acquisition",
    "PosteriorMean": "acquisition",
    "ProbabilityOfImprovement": "acquisition",
    "Unscented": "acquisition",
    "UnscentedExpectedImprovement": "acquisition",
    "UnscentedLogExpectedImprovement": "acquisition",
    "UnscentedOutcome": "acquisition",
    "UnscentedUpperConfidenceBound": "acquisition",
    "UpperConfidenceBound": "acquisition",
    "available_acquisitions": "acquisition",
    "build_acquisition": "acquisition",
    "get_acquisition": "acquisition",
    "load_plugin": "acquisition",
    "register_acquisition": "acquisition",
    "latin_hypercube": "design",
    "sobol": "design",
    "FailureTolerant": "evaluation",
    "expected_under_noise": "evaluation",
    "robustness": "evaluation",
    "GP": "models",
    "Matern52Kernel": "models",
    "RBFKernel": "models",
    "fit_map": "models",
    "sample_hyperparameters": "models",
    "optimize_acquisition": "optim",
    "RKHS": "test_functions",
    "GaussianMixture": "test_functions",
    "IntegrationRule": "unscented",
    "MonteCarloTransform": "unscented",
    "SphericalCubatureTransform": "unscented",
    "UnscentedTransform": "unscented",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str):
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(f"{__name__}.{_WHERE[name]}"), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))

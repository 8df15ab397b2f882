"""ubotorch: Unscented Bayesian Optimization in PyTorch.

Bayesian optimisation that stays safe under input noise: the unscented transform propagates the
noise through the acquisition (UEI) and the choice of the answer (unscented outcome).

Names are exported lazily (PEP 562): ``import ubotorch`` is cheap (the command line checks its
options before torch loads), and the first use of a name imports the module that defines it.
"""
from ubotorch.lazy_exports import lazy_exports

__version__ = "0.1.0"

__all__, __getattr__, __dir__ = lazy_exports(__name__, {
    "loop.bayesian_optimizer": ("BayesianOptimizer",),
    "loop.result": ("Result",),
    "loop.config": ("LoopConfig", "PRESETS"),
    "acquisition": ("ExpectedImprovement", "LogExpectedImprovement", "PosteriorMean", "ProbabilityOfImprovement",
                    "Unscented", "UnscentedExpectedImprovement", "UnscentedLogExpectedImprovement",
                    "UnscentedOutcome", "UnscentedUpperConfidenceBound", "UpperConfidenceBound",
                    "available_acquisitions", "build_acquisition", "get_acquisition", "load_plugin",
                    "register_acquisition"),
    "design": ("latin_hypercube", "sobol"),
    "evaluation": ("FailureTolerant", "expected_under_noise", "robustness"),
    "models": ("GP", "Matern52Kernel", "RBFKernel", "fit_map", "sample_hyperparameters"),
    "loop.optim": ("optimize_acquisition",),
    "test_functions": ("RKHS", "GaussianMixture"),
    "unscented": ("IntegrationRule", "MonteCarloTransform", "SphericalCubatureTransform", "UnscentedTransform"),
}, globals())

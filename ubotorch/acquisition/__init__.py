"""Acquisition functions (BoTorch conventions: ``forward(X: b x 1 x d) -> b``, larger is better)."""
from .analytic import (
    AnalyticAcquisition,
    ExpectedImprovement,
    LogExpectedImprovement,
    PosteriorMean,
    ProbabilityOfImprovement,
    UpperConfidenceBound,
)
from .registry import (
    available_acquisitions,
    build_acquisition,
    get_acquisition,
    load_entry_point_plugins,
    load_plugin,
    register_acquisition,
    unregister_acquisition,
)
from .unscented import (
    Unscented,
    UnscentedExpectedImprovement,
    UnscentedLogExpectedImprovement,
    UnscentedOutcome,
    UnscentedUpperConfidenceBound,
)

# The built-in names; registering here (not in each module) keeps the modules import-side-effect free.
for _name, _cls in {
    "ei": ExpectedImprovement,
    "logei": LogExpectedImprovement,
    "ucb": UpperConfidenceBound,
    "pi": ProbabilityOfImprovement,
    "mean": PosteriorMean,
    "uei": UnscentedExpectedImprovement,
    "ulogei": UnscentedLogExpectedImprovement,
    "uucb": UnscentedUpperConfidenceBound,
}.items():
    register_acquisition(_name)(_cls)
del _name, _cls

__all__ = [
    "AnalyticAcquisition",
    "ExpectedImprovement",
    "LogExpectedImprovement",
    "PosteriorMean",
    "ProbabilityOfImprovement",
    "UpperConfidenceBound",
    "Unscented",
    "UnscentedExpectedImprovement",
    "UnscentedLogExpectedImprovement",
    "UnscentedOutcome",
    "UnscentedUpperConfidenceBound",
    "available_acquisitions",
    "build_acquisition",
    "get_acquisition",
    "load_entry_point_plugins",
    "load_plugin",
    "register_acquisition",
    "unregister_acquisition",
]

"""UBO inside BoTorch (extra ``botorch``): sigma points as an input transform, the rule's weights
as a risk measure, and an adapter exposing ubotorch's GP as a BoTorch ``Model``.

Importing this package imports BoTorch; ``import ubotorch`` does not.

Any BoTorch MC acquisition becomes an unscented one: give the model the input transform
``SigmaPointPerturbation(rule)`` (each candidate becomes its P sigma points) and the acquisition
an objective over the P points:

- ``UnscentedExpectation(rule)``: g(x) = sum_i w_i f(x_i), with the rule's (possibly negative)
  weights; BoTorch's ``Expectation`` averages uniformly, which is wrong for the UT's weights.
  ``qExpectedImprovement(objective=UnscentedExpectation(rule))`` is EI of g, E[(g(x) - f*)^+].
- ``UnscentedExpectation(rule, preprocessing_function=Improvement(best_f))`` with
  ``qSimpleRegret``: sum_i w_i E[(f(x_i) - f*)^+], the paper's UEI (expectation of EI over the
  input noise). The two differ: (g - f*)^+ <= sum_i w_i (f(x_i) - f*)^+ for weights >= 0.
- ``WeightedVaR`` / ``WeightedCVaR``: risk measures over the sigma points with the rule's
  weights as probabilities (positive parts only, see their docstrings).

``LazySingleTaskGP``, ``LazyFullyBayesianSingleTaskGP`` and ``ScalarStandardize`` (inside
``lazy_kernels()``) give BoTorch's posteriors with the covariance left lazy, so qNEI's cached root
evaluates only the candidate's rows of the kernel (speed, not numerics).

``BatchwiseAcquisition`` scores and differentiates a few candidates at a time, so that the
optimiser's restarts never hold their joint posteriors at once (memory, not numerics).
"""
from .batchwise import BatchwiseAcquisition
from .lazy_covariance import (LazyFullyBayesianSingleTaskGP, LazySingleTaskGP, LazyTestCovariance, ScalarStandardize,
                              lazy_kernels)
from .models import BoTorchModel
from .risk_measures import Improvement, UnscentedExpectation, WeightedCVaR, WeightedVaR
from .transforms import SigmaPointPerturbation

__all__ = [
    "BatchwiseAcquisition",
    "BoTorchModel",
    "Improvement",
    "LazyFullyBayesianSingleTaskGP",
    "LazySingleTaskGP",
    "LazyTestCovariance",
    "ScalarStandardize",
    "SigmaPointPerturbation",
    "UnscentedExpectation",
    "WeightedCVaR",
    "WeightedVaR",
    "lazy_kernels",
]

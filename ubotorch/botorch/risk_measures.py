"""Risk measures over an integration rule's P points, weighted by the rule's weights.

All take posterior samples ``sample x batch x (q P) x 1`` (from a model with
``SigmaPointPerturbation``) and return ``sample x batch x q``; larger is better (BoTorch's
convention: the risk is in the lower tail).
"""
from __future__ import annotations

from typing import Callable, Optional, Union

import torch
from botorch.acquisition.objective import MCAcquisitionObjective
from botorch.acquisition.risk_measures import RiskMeasureMCObjective
from torch import Tensor

from ..unscented import IntegrationRule

__all__ = ["Improvement", "UnscentedExpectation", "WeightedVaR", "WeightedCVaR"]

WeightsLike = Union[IntegrationRule, Tensor]


def _weights_of(rule_or_weights: WeightsLike) -> Tensor:
    if isinstance(rule_or_weights, IntegrationRule):
        weights = rule_or_weights.weights
    elif isinstance(rule_or_weights, Tensor):
        weights = rule_or_weights
    else:
        raise TypeError(f"rule must be an IntegrationRule or a P-vector of weights, got {type(rule_or_weights).__name__}")
    if weights.dim() != 1 or weights.numel() < 1 or not torch.isfinite(weights).all():
        raise ValueError(f"weights must be a finite P-vector, got shape {tuple(weights.shape)}")
    return weights.detach().clone()


class Improvement(MCAcquisitionObjective):
    """I = (y - best_f)^+ (or (best_f - y)^+ when minimising), a preprocessing for the risk measures.

    Args:
        best_f: the incumbent's value.
        maximize: if False, the improvement is best_f - y.
    """

    def __init__(self, best_f: Union[float, Tensor], maximize: bool = True) -> None:
        super().__init__()
        self.register_buffer("best_f", torch.as_tensor(best_f, dtype=torch.float64))
        self.maximize = bool(maximize)

    def forward(self, samples: Tensor, X: Optional[Tensor] = None) -> Tensor:
        """Args: samples: ... x 1. Returns: ... improvements."""
        if samples.shape[-1] != 1:
            raise ValueError(f"samples must have one output (shape ... x 1), got {tuple(samples.shape)}")
        y, best_f = samples.squeeze(-1), self.best_f.to(samples)
        return (y - best_f if self.maximize else best_f - y).clamp_min(0.0)


class UnscentedExpectation(RiskMeasureMCObjective):
    """g = sum_i w_i y_i over the P points, with the rule's weights (negative ones included).

    Args:
        rule: an ``IntegrationRule`` or a P-vector of weights.
        preprocessing_function: applied to the ``... x 1`` samples first (e.g. ``Improvement``).
    """

    def __init__(self, rule: WeightsLike, preprocessing_function: Optional[Callable[[Tensor], Tensor]] = None) -> None:
        weights = _weights_of(rule)
        super().__init__(n_w=weights.numel(), preprocessing_function=preprocessing_function)
        self.register_buffer("weights", weights)

    def forward(self, samples: Tensor, X: Optional[Tensor] = None) -> Tensor:
        """Args: samples: sample x batch x (q P) x 1. Returns: sample x batch x q."""
        prepared = self._prepare_samples(samples)
        return (prepared * self.weights.to(prepared)).sum(-1)


class _WeightedTail(RiskMeasureMCObjective):
    """Shared set-up of the weighted VaR and CVaR: probabilities p_i = max(w_i, 0) / sum_j max(w_j, 0)."""

    def __init__(
        self, alpha: float, rule: WeightsLike, preprocessing_function: Optional[Callable[[Tensor], Tensor]] = None
    ) -> None:
        weights = _weights_of(rule)
        if not 0.0 < float(alpha) <= 1.0:
            raise ValueError(f"alpha must be in (0, 1], got {alpha!r}")
        positive = weights.clamp_min(0.0)
        if not positive.sum() > 0:
            raise ValueError("at least one weight must be positive")
        super().__init__(n_w=weights.numel(), preprocessing_function=preprocessing_function)
        self.alpha = float(alpha)
        self.register_buffer("probabilities", positive / positive.sum())

    def _tail(self, samples: Tensor):
        """(values sorted descending, their probabilities, index k of the VaR point): ... x q x P, ..., ... x q."""
        prepared = self._prepare_samples(samples)
        values, order = prepared.sort(dim=-1, descending=True)
        probs = self.probabilities.to(prepared)[order]
        # k = min{k : p_(0) + .. + p_(k) >= alpha}; 1e-9 absorbs the rounding of the cumulative sum.
        reached = probs.cumsum(-1) >= self.alpha - 1e-9
        return values, probs, reached.to(torch.int8).argmax(-1)


class WeightedVaR(_WeightedTail):
    """Weighted value at risk: VaR_alpha = v_(k), k = min{k : sum_{j<=k} p_(j) >= alpha}, v sorted descending.

    The P values are a discrete distribution with probabilities p_i = max(w_i, 0) / sum max(w, 0)
    (points with a weight <= 0, such as the UT's centre for d > 3, are ignored: a quantile needs
    probabilities). VaR_alpha is the worst value left after dropping the worst 1 - alpha of
    the probability (lower tail, larger is better); alpha -> 1 gives the worst point of positive
    weight. With equal weights it equals BoTorch's ``VaR(alpha, n_w=P)``.

    Args:
        alpha: risk level in (0, 1].
        rule: an ``IntegrationRule`` or a P-vector of weights.
        preprocessing_function: applied to the ``... x 1`` samples first.
    """

    def forward(self, samples: Tensor, X: Optional[Tensor] = None) -> Tensor:
        """Args: samples: sample x batch x (q P) x 1. Returns: sample x batch x q."""
        values, _, k = self._tail(samples)
        return values.gather(-1, k.unsqueeze(-1)).squeeze(-1)


class WeightedCVaR(_WeightedTail):
    """Weighted CVaR: CVaR_alpha = sum_{j>=k} p_(j) v_(j) / sum_{j>=k} p_(j), k the VaR point (``WeightedVaR``).

    The probability-weighted mean of the VaR point and every worse point, the same
    discretisation as BoTorch's ``CVaR`` (equal to it for equal weights; the VaR point enters
    with its whole probability). CVaR_1 = VaR_1 is the worst positive-weight point; alpha -> 0
    gives sum_i p_i v_i, the mean under the positive parts of the weights (not the unscented
    mean when a weight is negative).

    Args:
        alpha: risk level in (0, 1].
        rule: an ``IntegrationRule`` or a P-vector of weights.
        preprocessing_function: applied to the ``... x 1`` samples first.
    """

    def forward(self, samples: Tensor, X: Optional[Tensor] = None) -> Tensor:
        """Args: samples: sample x batch x (q P) x 1. Returns: sample x batch x q."""
        values, probs, k = self._tail(samples)
        keep = torch.arange(values.shape[-1], device=values.device) >= k.unsqueeze(-1)
        tail = probs * keep
        return (tail * values).sum(-1) / tail.sum(-1)

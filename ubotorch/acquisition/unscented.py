"""Unscented acquisitions: any acquisition integrated over input noise by an integration rule.

``Unscented`` is a wrapper (composition, not a subclass per acquisition): it evaluates the wrapped
acquisition at the P points of every candidate in ONE batched call and combines them with the
rule's weights. With the unscented transform and EI this is the paper's UEI.
"""
from __future__ import annotations

from typing import Union

import torch
from torch import Tensor, nn

from ..unscented import IntegrationRule
from .analytic import ExpectedImprovement, LogExpectedImprovement, UpperConfidenceBound

__all__ = [
    "Unscented",
    "log_weighted_sum",
    "UnscentedOutcome",
    "UnscentedExpectedImprovement",
    "UnscentedLogExpectedImprovement",
    "UnscentedUpperConfidenceBound",
]


def _check_single_q(X: Tensor, dim: int) -> None:
    if X.dim() < 2 or X.shape[-2] != 1 or X.shape[-1] != dim:
        raise ValueError(f"X must have shape batch x 1 x {dim}, got {tuple(X.shape)}")


class Unscented(nn.Module):
    """value(x) = sum_i w_i acq(x_i) - risk_aversion * std_i(acq(x_i)) over the rule's points x_i.

    Args:
        acquisition: any module with ``forward(X: b x 1 x d) -> b`` (a user's included).
        transform: an ``IntegrationRule`` (``UnscentedTransform`` for the paper's method).
        risk_aversion: weight alpha >= 0 of the std of the acquisition over the points (the
            "risk of the risk" criterion; 0 in the paper's experiments).
    """

    def __init__(self, acquisition: nn.Module, transform: IntegrationRule, risk_aversion: float = 0.0) -> None:
        super().__init__()
        if not isinstance(transform, IntegrationRule):
            raise TypeError(f"transform must be an IntegrationRule, got {type(transform).__name__}")
        if not float(risk_aversion) >= 0:
            raise ValueError(f"risk_aversion must be >= 0, got {risk_aversion!r}")
        self.acquisition = acquisition
        self.transform = transform
        self.risk_aversion = float(risk_aversion)

    def forward(self, X: Tensor) -> Tensor:
        """Args: X: b x 1 x d. Returns: b."""
        _check_single_q(X, self.transform.dim)
        points = self.transform.sigma_points(X.squeeze(-2))  # b x P x d
        batch_shape, num_points = points.shape[:-2], points.shape[-2]
        # Flatten to (b * P) x 1 x d: one call, valid for any acquisition following the convention.
        values = self.acquisition(points.reshape(-1, 1, points.shape[-1]))
        values = values.reshape(*batch_shape, num_points)
        mean, variance = self.transform.mean_and_variance(values)
        if self.risk_aversion == 0.0:
            return mean
        return mean - self.risk_aversion * variance.clamp_min(1e-30).sqrt()


class UnscentedOutcome(nn.Module):
    """UO(x) = sum_i w_i mu(x_i), mu the predictive mean averaged over hyperparameter samples.

    The paper's incumbent rule: the answer is argmax UO over the observed points.

    Args:
        model: a model with ``posterior(X: ... x d) -> (mean: m x ..., variance: m x ...)``.
        transform: an ``IntegrationRule``.
    """

    def __init__(self, model: nn.Module, transform: IntegrationRule) -> None:
        super().__init__()
        self.model = model
        self.transform = transform

    def forward(self, X: Tensor) -> Tensor:
        """Args: X: b x 1 x d. Returns: b."""
        _check_single_q(X, self.transform.dim)
        points = self.transform.sigma_points(X.squeeze(-2))  # b x P x d
        mean, _ = self.model.posterior(points)  # m x b x P
        return self.transform.mean_and_variance(mean.mean(0))[0]


class UnscentedExpectedImprovement(Unscented):
    """UEI(x) = sum_i w_i EI(x_i), the paper's acquisition.

    Args:
        model: model with ``posterior``.
        best_f: best observed value.
        transform: integration rule over the input noise.
        maximize: if False, minimise.
        risk_aversion: see ``Unscented``.
    """

    def __init__(
        self,
        model: nn.Module,
        best_f: Union[float, Tensor],
        transform: IntegrationRule,
        maximize: bool = True,
        risk_aversion: float = 0.0,
    ) -> None:
        super().__init__(ExpectedImprovement(model, best_f, maximize), transform, risk_aversion)


def log_weighted_sum(log_values: Tensor, weights: Tensor) -> Tensor:
    """log(sum_i w_i exp(a_i)) for weights of either sign, without leaving log space.

    With L+ = logsumexp_{w_i > 0}(a_i + log w_i) and L- = logsumexp_{w_i < 0}(a_i + log |w_i|),
    the value is L+ + log1p(-exp(L- - L+)). Where the sum is not positive at the dtype's
    resolution (a negative centre weight, kappa < 0, can make the unscented estimate <= 0, or
    cancel it below machine epsilon), the ratio exp(L- - L+) is clamped to 1 - eps, so the value
    is L+ + log(eps): finite, continuous, and below every resolvable value with the same
    positive part. Zero weights are left out.

    Args:
        log_values: ... x P values a_i = log f(x_i).
        weights: P weights w_i (at least one positive).

    Returns:
        ... values of log sum_i w_i exp(a_i).
    """
    weights = weights.to(log_values)
    positive, negative = weights > 0, weights < 0
    if not bool(positive.any()):
        raise ValueError("weights must contain a positive weight")
    upper = torch.logsumexp(log_values[..., positive] + weights[positive].log(), dim=-1)
    if not bool(negative.any()):
        return upper
    lower = torch.logsumexp(log_values[..., negative] + (-weights[negative]).log(), dim=-1)
    ratio = torch.exp(lower - upper).clamp(max=1.0 - torch.finfo(log_values.dtype).eps)
    return upper + torch.log1p(-ratio)


class UnscentedLogExpectedImprovement(Unscented):
    """ULogEI(x) = log UEI(x) = log sum_i w_i EI(x_i), computed in log space (finite everywhere).

    The per-point log EI (``LogExpectedImprovement``, already a log-mean-exp over the
    hyperparameter samples) is combined by ``log_weighted_sum``, so the argmax is UEI's while the
    values stay finite, with useful gradients, where EI underflows. With ``risk_aversion`` alpha
    > 0 the value is log(UEI - alpha std_i EI(x_i)), evaluated on EI values scaled by the largest
    one (exp(a_i - max a)); where that bracket is not positive it is clamped to eps times the
    scaled UEI's positive part.

    Args:
        model: model with ``posterior``.
        best_f: best observed value.
        transform: integration rule over the input noise.
        maximize: if False, minimise.
        risk_aversion: see ``Unscented``.
    """

    def __init__(
        self,
        model: nn.Module,
        best_f: Union[float, Tensor],
        transform: IntegrationRule,
        maximize: bool = True,
        risk_aversion: float = 0.0,
    ) -> None:
        super().__init__(LogExpectedImprovement(model, best_f, maximize), transform, risk_aversion)

    def forward(self, X: Tensor) -> Tensor:
        """Args: X: b x 1 x d. Returns: b."""
        _check_single_q(X, self.transform.dim)
        points = self.transform.sigma_points(X.squeeze(-2))  # b x P x d
        batch_shape, num_points = points.shape[:-2], points.shape[-2]
        log_ei = self.acquisition(points.reshape(-1, 1, points.shape[-1])).reshape(*batch_shape, num_points)
        weights = self.transform.weights.to(log_ei)
        if self.risk_aversion == 0.0:
            return log_weighted_sum(log_ei, weights)
        top = log_ei.max(dim=-1, keepdim=True).values
        scaled = torch.exp(log_ei - top)  # the largest is 1: no underflow of the bracket's scale
        mean, variance = self.transform.mean_and_variance(scaled)
        floor = torch.finfo(log_ei.dtype).eps * (scaled * weights.clamp_min(0.0)).sum(-1)
        bracket = mean - self.risk_aversion * variance.clamp_min(1e-30).sqrt()
        return top.squeeze(-1) + torch.maximum(bracket, floor).log()


class UnscentedUpperConfidenceBound(Unscented):
    """UUCB(x) = sum_i w_i UCB(x_i).

    Args:
        model: model with ``posterior``.
        transform: integration rule over the input noise.
        beta: UCB exploration weight.
        maximize: if False, minimise.
        risk_aversion: see ``Unscented``.
    """

    def __init__(
        self,
        model: nn.Module,
        transform: IntegrationRule,
        beta: float = 2.0,
        maximize: bool = True,
        risk_aversion: float = 0.0,
    ) -> None:
        super().__init__(UpperConfidenceBound(model, beta, maximize), transform, risk_aversion)

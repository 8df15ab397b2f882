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


class UnscentedLogExpectedImprovement(Unscented):
    """ULogEI(x) = sum_i w_i LogEI(x_i): the weighted log-EI over the points (finite everywhere).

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

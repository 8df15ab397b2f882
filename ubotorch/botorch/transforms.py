"""``SigmaPointPerturbation``: BoTorch's ``InputPerturbation`` with an integration rule's points."""
from __future__ import annotations

from typing import List, Optional

import torch
from botorch.models.transforms.input import InputPerturbation
from botorch.models.transforms.utils import subset_transform
from torch import Tensor

from ..unscented import IntegrationRule

__all__ = ["SigmaPointPerturbation"]


class SigmaPointPerturbation(InputPerturbation):
    """Appends the P points x + o_i of an integration rule to every input (in eval mode).

    ``batch x q x d -> batch x (q P) x d``, the P points of ``X[..., j, :]`` at rows
    ``j P .. (j + 1) P - 1`` in the rule's order, as ``RiskMeasureMCObjective(n_w=P)`` expects.
    Bounds are handled as in ``IntegrationRule.sigma_points``: a point coordinate leaving the
    rule's ``bounds`` is reset to the input's coordinate (BoTorch's ``InputPerturbation`` clamps
    it to the bound instead).

    Args:
        rule: an ``IntegrationRule`` (``UnscentedTransform`` for UBO); its offsets and bounds are copied.
        indices: optional input columns the rule applies to (len(indices) = rule.dim).
        transform_on_train, transform_on_eval, transform_on_fantasize: as in ``InputPerturbation``.
    """

    def __init__(
        self,
        rule: IntegrationRule,
        indices: Optional[List[int]] = None,
        transform_on_train: bool = False,
        transform_on_eval: bool = True,
        transform_on_fantasize: bool = False,
    ) -> None:
        if not isinstance(rule, IntegrationRule):
            raise TypeError(f"rule must be an IntegrationRule, got {type(rule).__name__}")
        if getattr(rule, "heteroscedastic", False):
            raise ValueError("rule has a per-input covariance (covariance_fn): BoTorch's InputPerturbation needs fixed "
                             "offsets; use ubotorch.acquisition.Unscented for input-dependent noise")
        if indices is not None and len(indices) != rule.dim:
            raise ValueError(f"indices must have rule.dim = {rule.dim} entries, got {indices}")
        bounds = None if rule.bounds is None else rule.bounds.detach().clone()
        super().__init__(
            perturbation_set=rule.offsets.detach().clone(),
            bounds=bounds,
            indices=indices,
            transform_on_train=transform_on_train,
            transform_on_eval=transform_on_eval,
            transform_on_fantasize=transform_on_fantasize,
        )
        self.num_points = rule.num_points

    @subset_transform
    def _transform(self, X: Tensor) -> Tensor:
        """Args: X: batch x 1 x q x d (perturbations: batch x P x q x d). Returns: batch x P x q x d."""
        points = X + self._perturbations.to(X)
        if self.bounds is None:
            return points
        bounds = self.bounds.to(X)
        outside = (points < bounds[0]) | (points > bounds[1])
        return torch.where(outside, X.expand_as(points), points)

"""Synthetic test functions of the paper (REFERENCE section 3), both maximised.

Each function has a narrow global maximum and a broad, safe one: under input noise the broad
one is the better answer. Instances are ``nn.Module``s: ``f(X: ... x d) -> ...`` is batched, and
``f(x: d)`` returns a 0-d tensor, so they serve directly as objectives of the BO loop.
"""
from __future__ import annotations

import math
from typing import ClassVar, List, Tuple

import torch
from torch import Tensor, nn

__all__ = ["SyntheticTestFunction", "RKHS", "GaussianMixture"]


class SyntheticTestFunction(nn.Module):
    """Base class: class attributes ``dim``, ``bounds`` (2 x d), ``optimal_value``, ``optimizers``."""

    dim: ClassVar[int]
    bounds: ClassVar[Tensor]
    optimal_value: ClassVar[float]
    optimizers: ClassVar[List[Tuple[float, ...]]]

    def evaluate_true(self, X: Tensor) -> Tensor:
        """Noise-free value. Args: X: ... x d. Returns: ... ."""
        raise NotImplementedError

    def forward(self, X: Tensor) -> Tensor:
        """Evaluate at ``X: ... x d`` (a single point ``d`` gives a 0-d tensor)."""
        X = torch.as_tensor(X, dtype=self._dtype)
        if X.shape[-1:] != (self.dim,):
            raise ValueError(f"X must have shape ... x {self.dim}, got {tuple(X.shape)}")
        return self.evaluate_true(X)

    @property
    def _dtype(self) -> torch.dtype:
        return next(iter(self.buffers())).dtype


class RKHS(SyntheticTestFunction):
    """1-D function of Wang and de Freitas (2014) on [0, 1].

    f(x) = sum_j a_j exp(-(x - c_j)^2 / (2 * 0.1^2)) + sum_k b_k exp(-(x - e_k)^2 / (2 * 0.01^2)).
    Global (narrow) maximum 5.7384 at x = 0.89236; broad safe maximum 4.9678 at x = 0.0777.
    """

    dim = 1
    bounds = torch.tensor([[0.0], [1.0]], dtype=torch.float64)
    optimal_value = 5.7384
    optimizers = [(0.89236,)]
    safe_optimizer = (0.0777,)

    def __init__(self) -> None:
        super().__init__()
        dt = torch.float64
        self.register_buffer("broad_centers", torch.tensor([0.1, 0.15, 0.08, 0.3, 0.4], dtype=dt))
        self.register_buffer("broad_weights", torch.tensor([4.0, -1.0, 2.0, -2.0, 1.0], dtype=dt))
        self.register_buffer(
            "narrow_centers",
            torch.tensor(
                [0.8, 0.85, 0.9, 0.95, 0.92, 0.74, 0.91, 0.89, 0.79, 0.88, 0.86, 0.96, 0.99, 0.82],
                dtype=dt,
            ),
        )
        self.register_buffer(
            "narrow_weights",
            torch.tensor([3.0, 4.0, 2.0, 1.0, -1.0, 2.0, 2.0, 3.0, 3.0, 2.0, -1.0, -2.0, 4.0, -3.0], dtype=dt),
        )

    def evaluate_true(self, X: Tensor) -> Tensor:
        x = X[..., :1]  # ... x 1 broadcasts against the centres
        broad = (self.broad_weights * torch.exp(-((x - self.broad_centers) ** 2) / (2 * 0.1**2))).sum(-1)
        narrow = (self.narrow_weights * torch.exp(-((x - self.narrow_centers) ** 2) / (2 * 0.01**2))).sum(-1)
        return broad + narrow


class GaussianMixture(SyntheticTestFunction):
    """2-D Gaussian mixture ("G-Mix") on [0, 1]^2, mapped to z = (7 u1 - 1, 8 u2 - 4).

    f(u) = sum_k p_k exp(-1/2 (z - mu_k)^T S_k^{-1} (z - mu_k)) / (pi sqrt(det S_k)).
    Global (narrow) maximum 0.13565 near u = (0.149, 0.255); with input noise 0.1 the expected
    value peaks at 0.0969 near u = (0.445, 0.485).
    """

    dim = 2
    bounds = torch.tensor([[0.0, 0.0], [1.0, 1.0]], dtype=torch.float64)
    optimal_value = 0.13565
    optimizers = [(0.149, 0.255)]
    safe_optimizer = (0.445, 0.485)

    def __init__(self) -> None:
        super().__init__()
        dt = torch.float64
        means = torch.tensor([[1.5, 0.0], [3.0, 3.0], [4.0, -1.0], [0.0, -2.0], [2.0, 2.0], [2.0, -1.0]], dtype=dt)
        covariances = torch.stack(
            [
                torch.eye(2, dtype=dt),
                torch.diag(torch.tensor([5.0, 1.0], dtype=dt)),
                torch.tensor([[2.0, 0.5], [0.5, 4.0]], dtype=dt),
                0.3 * torch.eye(2, dtype=dt),
                10.0 * torch.eye(2, dtype=dt),
                5.0 * torch.eye(2, dtype=dt),
            ]
        )
        weights = torch.tensor([0.2, 0.5, 0.5, 0.1, 0.5, 0.5], dtype=dt)
        self.register_buffer("means", means)
        self.register_buffer("precisions", torch.linalg.inv(covariances))
        # The authors' code normalises by pi * sqrt(det), not 2 pi (REFERENCE section 3).
        self.register_buffer("scaled_weights", weights / (math.pi * torch.linalg.det(covariances).sqrt()))
        self.register_buffer("scale", torch.tensor([7.0, 8.0], dtype=dt))
        self.register_buffer("offset", torch.tensor([-1.0, -4.0], dtype=dt))

    def evaluate_true(self, X: Tensor) -> Tensor:
        z = X * self.scale + self.offset
        diff = z.unsqueeze(-2) - self.means  # ... x K x 2
        mahalanobis = torch.einsum("...ki,kij,...kj->...k", diff, self.precisions, diff)
        return (self.scaled_weights * torch.exp(-0.5 * mahalanobis)).sum(-1)

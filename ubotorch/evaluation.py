"""Robustness of a chosen point under input noise: the paper's Monte Carlo protocol.

The protocol's boundary rule lives here once: a perturbed coordinate that leaves [0, 1] is
reset to the query's coordinate (:func:`reset_outside`; the sigma points of
``ubotorch.unscented`` follow it too, and :func:`expected_under_noise` is its exact form on a
grid). So does the failure policy of a measurement: :class:`FailureTolerant` scores a failed
evaluation with a fixed value, the same value the loop's ``on_failure`` enters into the model.
"""
from __future__ import annotations

import math
from typing import Callable, Dict, Optional, Union

import numpy as np
import torch
from torch import Tensor

__all__ = [
    "FailureTolerant", "expected_under_noise", "perturb", "reset_outside", "robustness", "robustness_profile",
]


def reset_outside(points: Tensor, centre: Tensor, lower: Union[float, Tensor] = 0.0,
                  upper: Union[float, Tensor] = 1.0) -> Tensor:
    """Coordinates of ``points`` outside ``[lower, upper]`` replaced by ``centre``'s.

    Args:
        points: ... x P x d perturbed points.
        centre: ... x 1 x d (or broadcastable) the points they perturb.
        lower, upper: the box (scalars or d tensors).

    Returns:
        ... x P x d points inside the box.
    """
    outside = (points < lower) | (points > upper)
    return torch.where(outside, centre.expand_as(points), points)


def expected_under_noise(values: np.ndarray, std: float) -> np.ndarray:
    """E q(x + eps) on the grid of ``values`` (rows dy, columns dx, cell centres over [0, 1]^2).

    ``q`` is taken constant on each cell; eps ~ N(0, std^2 I) with the protocol's reset rule,
    which acts per coordinate, so the expectation is ``K_y Q K_x^T`` with ``K[a, b]`` the
    probability that a coordinate at cell ``a``'s centre lands in cell ``b`` and the probability
    of leaving [0, 1] added to ``K[a, a]``. No further evaluation is needed.

    Args:
        values: rows x columns grid of the function at the cell centres.
        std: input noise standard deviation (normalised units), >= 0.

    Returns:
        The grid of expectations, same shape.
    """
    from scipy.stats import norm

    def kernel(n: int) -> np.ndarray:
        centres, edges = (np.arange(n) + 0.5) / n, np.arange(n + 1) / n
        if std <= 0:
            return np.eye(n)
        cdf = norm.cdf((edges[None, :] - centres[:, None]) / std)
        matrix = np.diff(cdf, axis=1)
        matrix[np.arange(n), np.arange(n)] += 1.0 - (cdf[:, -1] - cdf[:, 0])
        return matrix

    values = np.asarray(values, dtype=float)
    if values.ndim != 2:
        raise ValueError(f"values must be a 2-d grid, got shape {values.shape}")
    return kernel(values.shape[0]) @ values @ kernel(values.shape[1]).T


class FailureTolerant:
    """An objective whose failures score ``value`` instead of raising (and are counted).

    Args:
        objective: one point -> float; may raise.
        value: the score of a failed evaluation (a grasp that cannot be simulated scores 0).
    """

    def __init__(self, objective: Callable[[Tensor], Union[float, Tensor]], value: float = 0.0) -> None:
        self.objective = objective
        self.value = float(value)
        self.failures = 0

    def __call__(self, x: Tensor) -> float:
        """``objective(x)``, or ``value`` if it raises or is not finite."""
        try:
            result = float(self.objective(x))
        except Exception:  # noqa: BLE001 - any failure of one evaluation scores the policy's value
            result = math.nan
        if not math.isfinite(result):
            self.failures += 1
            return self.value
        return result


def perturb(x: Tensor, std: float, num_samples: int, seed: int = 0) -> Tensor:
    """Gaussian perturbations of ``x`` in [0, 1]^d, the paper's protocol.

    x_j = x + eps_j, eps_j ~ N(0, std^2 I); any coordinate leaving [0, 1] is reset to the query's
    coordinate (as the authors' code does), so the sample stays feasible without piling up on
    the boundary. A batch of queries shares the same draws eps_j (common random numbers).

    Args:
        x: d (or ... x d), the query in normalised coordinates.
        std: input noise standard deviation (normalised units), >= 0.
        num_samples: number of perturbations N >= 1.
        seed: seed of the perturbation draw.

    Returns:
        N x d (or ... x N x d) perturbed points.
    """
    x = torch.as_tensor(x)
    if not x.is_floating_point():
        x = x.double()
    if x.dim() < 1:
        raise ValueError(f"x must be a tensor of shape d or ... x d, got shape {tuple(x.shape)}")
    if not torch.isfinite(x).all():
        raise ValueError(f"x must be finite, got {x.tolist() if x.numel() <= 12 else tuple(x.shape)}")
    if ((x < 0) | (x > 1)).any():
        raise ValueError(f"x must lie in [0, 1]^d (normalised units), got {x.tolist() if x.numel() <= 12 else 'points outside'}")
    if not (isinstance(std, (int, float)) and math.isfinite(std) and std >= 0):
        raise ValueError(f"std must be a finite float >= 0, got {std!r}")
    if int(num_samples) < 1:
        raise ValueError(f"num_samples must be >= 1, got {num_samples}")
    generator = torch.Generator().manual_seed(int(seed))
    noise = torch.randn(int(num_samples), x.shape[-1], generator=generator, dtype=torch.float64)
    centre = x.double().unsqueeze(-2)
    return reset_outside(centre + std * noise, centre).to(x.dtype)


def robustness(
    objective: Callable[[Tensor], Union[float, Tensor]],
    x: Tensor,
    std: float,
    num_samples: int = 100,
    seed: int = 0,
) -> Dict[str, float]:
    """Mean, worst and standard deviation of ``objective`` around ``x`` under input noise.

    mean = 1/N sum_j f(x_j), worst = min_j f(x_j) (maximisation), std with N - 1 in the denominator.

    Args:
        objective: takes one point (tensor of shape d in [0, 1]^d) and returns a float or a 0-d
            tensor (the TRUE function for benchmarks, the simulator for grasps).
        x: d, the incumbent in normalised coordinates.
        std: input noise standard deviation in normalised units.
        num_samples: Monte Carlo samples N.
        seed: seed of the perturbations (same seed, same perturbations).

    Returns:
        ``{"mean": float, "worst": float, "std": float}``.
    """
    samples = perturb(x, std, num_samples, seed)
    values = torch.tensor([float(objective(s)) for s in samples], dtype=torch.float64)
    if not torch.isfinite(values).all():
        bad = torch.nonzero(~torch.isfinite(values)).flatten().tolist()
        raise ValueError(f"objective returned a non-finite value at perturbed samples {bad}")
    profile = robustness_profile(values)
    return {key: profile[key] for key in ("mean", "worst", "std")}


def robustness_profile(values: Tensor, level: float = 0.1) -> Dict[str, float]:
    """Summary of the values of one point's noisy evaluations, worst cases included.

    mean, worst = min, std (N - 1 in the denominator), q10 = the ``level`` quantile (linear
    interpolation) and cvar10 = the mean of the ceil(level N) lowest values.

    Args:
        values: N values f(x_j) of the perturbed samples.
        level: the lower tail's probability (0.1: the keys say 10).

    Returns:
        ``{"mean", "worst", "std", "q10", "cvar10"}`` as floats.
    """
    values = torch.as_tensor(values, dtype=torch.float64).reshape(-1)
    tail = max(1, math.ceil(level * values.numel()))
    return {
        "mean": values.mean().item(),
        "worst": values.min().item(),
        "std": values.std(unbiased=True).item() if values.numel() > 1 else 0.0,
        "q10": torch.quantile(values, level).item(),
        "cvar10": values.sort().values[:tail].mean().item(),
    }

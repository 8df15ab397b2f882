"""Robustness of a chosen point under input noise: the paper's Monte Carlo protocol."""
from __future__ import annotations

import math
from typing import Callable, Dict, Union

import torch
from torch import Tensor

__all__ = ["robustness", "perturb"]


def perturb(x: Tensor, std: float, num_samples: int, seed: int = 0) -> Tensor:
    """Gaussian perturbations of ``x`` in [0, 1]^d, the paper's protocol.

    x_j = x + eps_j, eps_j ~ N(0, std^2 I); any coordinate leaving [0, 1] is reset to the query's
    coordinate (as the authors' code does), so the sample stays feasible without piling up on
    the boundary.

    Args:
        x: d, the query in normalised coordinates.
        std: input noise standard deviation (normalised units), >= 0.
        num_samples: number of perturbations N >= 1.
        seed: seed of the perturbation draw.

    Returns:
        N x d perturbed points.
    """
    x = torch.as_tensor(x)
    if not x.is_floating_point():
        x = x.double()
    if x.dim() != 1:
        raise ValueError(f"x must be a 1-d tensor of shape d, got shape {tuple(x.shape)}")
    if not torch.isfinite(x).all():
        raise ValueError(f"x must be finite, got {x.tolist()}")
    if ((x < 0) | (x > 1)).any():
        raise ValueError(f"x must lie in [0, 1]^d (normalised units), got {x.tolist()}")
    if not (isinstance(std, (int, float)) and math.isfinite(std) and std >= 0):
        raise ValueError(f"std must be a finite float >= 0, got {std!r}")
    if int(num_samples) < 1:
        raise ValueError(f"num_samples must be >= 1, got {num_samples}")
    generator = torch.Generator().manual_seed(int(seed))
    noise = torch.randn(int(num_samples), x.shape[0], generator=generator, dtype=torch.float64)
    samples = x.double() + std * noise
    outside = (samples < 0) | (samples > 1)
    samples = torch.where(outside, x.double().expand_as(samples), samples)
    return samples.to(x.dtype)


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
    std_value = values.std(unbiased=True).item() if values.numel() > 1 else 0.0
    return {"mean": values.mean().item(), "worst": values.min().item(), "std": std_value}

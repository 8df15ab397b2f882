"""Space-filling designs in the unit hypercube: Latin hypercube and scrambled Sobol."""
from __future__ import annotations

from typing import Optional

import torch
from torch import Tensor

__all__ = ["latin_hypercube", "sobol"]


def _check_size(n: int, d: int) -> None:
    if not isinstance(n, int) or n < 1:
        raise ValueError(f"n must be a positive int, got {n!r}")
    if not isinstance(d, int) or d < 1:
        raise ValueError(f"d must be a positive int, got {d!r}")


def latin_hypercube(n: int, d: int, seed: Optional[int] = None, dtype: torch.dtype = torch.float64) -> Tensor:
    """Latin hypercube sample: each of the n equal strata of every axis holds exactly one point.

    x_ij = (pi_j(i) + u_ij) / n, pi_j a random permutation of 0..n-1, u_ij ~ U(0, 1).

    Args:
        n: number of points.
        d: dimension.
        seed: seed (None: torch's global generator).
        dtype: floating dtype of the result.

    Returns:
        n x d points in [0, 1]^d.
    """
    _check_size(n, d)
    generator = torch.Generator().manual_seed(int(seed)) if seed is not None else None
    strata = torch.stack([torch.randperm(n, generator=generator) for _ in range(d)], dim=-1)
    jitter = torch.rand(n, d, generator=generator, dtype=torch.float64)
    return ((strata.double() + jitter) / n).to(dtype)


def sobol(n: int, d: int, seed: Optional[int] = None, dtype: torch.dtype = torch.float64) -> Tensor:
    """First n points of a scrambled Sobol sequence in [0, 1]^d.

    Args:
        n: number of points.
        d: dimension.
        seed: scrambling seed.
        dtype: floating dtype of the result.

    Returns:
        n x d points.
    """
    _check_size(n, d)
    engine = torch.quasirandom.SobolEngine(d, scramble=True, seed=seed)
    return engine.draw(n, dtype=torch.float64).to(dtype)

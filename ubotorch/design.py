"""Space-filling designs in the unit hypercube: Latin hypercube and scrambled Sobol."""
from __future__ import annotations

from typing import Optional

import torch
from torch import Tensor

__all__ = ["latin_hypercube", "sobol", "sobol_engine"]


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
    return sobol_engine(d, seed).draw(n, dtype=torch.float64).to(dtype)


def sobol_engine(d: int, seed: Optional[int] = None) -> torch.quasirandom.SobolEngine:
    """torch's scrambled Sobol engine in d dimensions, the same whatever the default dtype.

    ``SobolEngine`` computes its first point when it is built, in the default dtype: a caller
    who set float64 (as BoTorch users do) would get a first point differing in the last bits and
    so a different run from the same seed. It is built under float32, torch's own default.
    """
    previous = torch.get_default_dtype()
    torch.set_default_dtype(torch.float32)
    try:
        return torch.quasirandom.SobolEngine(d, scramble=True, seed=seed)
    finally:
        torch.set_default_dtype(previous)

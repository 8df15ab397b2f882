"""MAP estimation of GP log-lengthscales with torch L-BFGS and restarts."""

from __future__ import annotations

import math
from typing import Optional

import torch
from torch import Tensor

from .gp import GP, LOG_LENGTHSCALE_BOUNDS

__all__ = ["fit_map"]

# Random restarts are drawn uniformly in log space over lengthscales [1e-2, 1e1]:
# the plausible range for inputs normalised to [0, 1]^d (a subset of the box).
_RESTART_BOX = (math.log(1e-2), math.log(1e1))
# Starting points are pulled this far inside the box so that the logit below is finite.
_EDGE = 1e-6


def _to_box(u: Tensor) -> Tensor:
    """θ = lo + (hi − lo) · sigmoid(u): an unconstrained u mapped into the box."""
    lo, hi = LOG_LENGTHSCALE_BOUNDS
    return lo + (hi - lo) * torch.sigmoid(u)


def _from_box(theta: Tensor) -> Tensor:
    """Inverse of :func:`_to_box` for θ strictly inside the box."""
    lo, hi = LOG_LENGTHSCALE_BOUNDS
    return torch.logit((theta - lo) / (hi - lo))


def fit_map(gp: GP, num_restarts: int = 3, max_iter: int = 100, seed: Optional[int] = None) -> GP:
    """Set gp's lengthscales to the MAP estimate: argmax_θ log p(y | θ) + log p(θ).

    θ are log-lengthscales, box-constrained to ``LOG_LENGTHSCALE_BOUNDS``
    (lengthscales in [1e-3, 1e2]) by the reparametrisation θ = lo + (hi − lo)
    sigmoid(u), and u is optimised with torch L-BFGS (strong Wolfe line search) in
    float64. The first start is the current sample with the highest log posterior
    (warm start from the previous fit); the other ``num_restarts − 1`` are uniform in
    log space over lengthscales [1e-2, 1e1]. The best of all end points and starts
    is kept, so the log posterior never decreases. Afterwards m = 1.

    Args:
        gp: the model, modified in place.
        num_restarts: total number of starts (>= 1), the warm start included.
        max_iter: L-BFGS iterations per start.
        seed: seed for the random starts (None: torch's global generator).

    Returns:
        gp, with ``gp.kernel.lengthscale`` of shape `1 x d`.
    """
    if int(num_restarts) != num_restarts or num_restarts < 1:
        raise ValueError(f"num_restarts must be a positive integer, got {num_restarts!r}")
    if int(max_iter) != max_iter or max_iter < 1:
        raise ValueError(f"max_iter must be a positive integer, got {max_iter!r}")
    lo, hi = LOG_LENGTHSCALE_BOUNDS
    margin = _EDGE * (hi - lo)
    generator = None if seed is None else torch.Generator().manual_seed(int(seed))

    with torch.no_grad():
        current = gp.kernel.raw_lengthscale.detach().to(torch.float64).clamp(lo + margin, hi - margin)
        warm = current[torch.nan_to_num(gp.log_posterior_of(current), nan=-math.inf).argmax()]
        r_lo, r_hi = _RESTART_BOX
        random = r_lo + (r_hi - r_lo) * torch.rand(
            int(num_restarts) - 1, gp.dim, generator=generator, dtype=torch.float64
        )
        starts = torch.cat([warm.unsqueeze(0), random])

    ends = []
    for start in starts:
        u = _from_box(start).unsqueeze(0).requires_grad_(True)
        optimizer = torch.optim.LBFGS(
            [u], lr=1.0, max_iter=int(max_iter), line_search_fn="strong_wolfe",
            tolerance_grad=1e-6, tolerance_change=1e-10,
        )

        def closure() -> Tensor:
            optimizer.zero_grad()
            loss = -gp.log_posterior_of(_to_box(u)).sum()
            loss.backward()
            return loss

        optimizer.step(closure)
        ends.append(_to_box(u.detach())[0])

    with torch.no_grad():
        candidates = torch.cat([starts, torch.stack(ends)])
        # A diverged run (NaN end point) must not reach the Cholesky; starts are finite.
        candidates = candidates[torch.isfinite(candidates).all(-1)]
        values = torch.nan_to_num(gp.log_posterior_of(candidates), nan=-math.inf)
        best = candidates[values.argmax()]
    gp.kernel.lengthscale = best.exp().unsqueeze(0)
    return gp

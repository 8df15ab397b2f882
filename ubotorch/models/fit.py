"""MAP estimation of GP log-lengthscales: L-BFGS-B with the analytic evidence gradient, warm-started."""

from __future__ import annotations

import math
from typing import Optional

import numpy as np
import torch
from scipy.optimize import minimize

from .gp import GP

__all__ = ["fit_map"]

# Random restarts are drawn uniformly in log space over lengthscales [1e-2, 1e1]:
# the plausible range for inputs normalised to [0, 1]^d (a subset of the box).
_RESTART_BOX = (math.log(1e-2), math.log(1e1))


def fit_map(gp: GP, num_restarts: int = 3, max_iter: int = 100, seed: Optional[int] = None) -> GP:
    """Set gp's lengthscales to the MAP estimate: argmax_θ log p(y | θ) + log p(θ).

    θ are log-lengthscales in the box ``gp.log_lengthscale_bounds`` (lengthscales in [1e-3, 1e2],
    or from the GP's ``lengthscale_floor`` up),
    found by SciPy's L-BFGS-B with the closed-form gradient of
    :meth:`GP.log_posterior_with_gradient` (float64, no autograd: about a tenth of the cost of a
    torch L-BFGS with autograd at n = 100). The first start is the current sample with the highest
    log posterior (warm start from the previous fit, which is already near the optimum when one
    point was added); the other ``num_restarts − 1`` are uniform in log space over lengthscales
    [1e-2, 1e1] (from the floor, where that is higher). The best of all end points and starts is kept, so the log posterior never
    decreases. Afterwards m = 1.

    Args:
        gp: the model, modified in place.
        num_restarts: total number of starts (>= 1), the warm start included.
        max_iter: L-BFGS-B iterations per start.
        seed: seed for the random starts (None: torch's global generator).

    Returns:
        gp, with ``gp.kernel.lengthscale`` of shape `1 x d`.
    """
    if int(num_restarts) != num_restarts or num_restarts < 1:
        raise ValueError(f"num_restarts must be a positive integer, got {num_restarts!r}")
    if int(max_iter) != max_iter or max_iter < 1:
        raise ValueError(f"max_iter must be a positive integer, got {max_iter!r}")
    lower, upper = gp.log_lengthscale_bounds
    lo, hi = torch.tensor(lower, dtype=torch.float64), torch.tensor(upper, dtype=torch.float64)
    generator = None if seed is None else torch.Generator().manual_seed(int(seed))

    with torch.no_grad():
        current = gp.kernel.raw_lengthscale.detach().to(torch.float64).clamp(lo, hi)
        warm = current[torch.nan_to_num(gp.log_posterior_of(current), nan=-math.inf).argmax()]
        r_lo = lo.clamp(min=_RESTART_BOX[0], max=_RESTART_BOX[1])
        r_hi = _RESTART_BOX[1]
        random = r_lo + (r_hi - r_lo) * torch.rand(
            int(num_restarts) - 1, gp.dim, generator=generator, dtype=torch.float64
        )
        starts = torch.cat([warm.unsqueeze(0), random]).numpy()

    value_and_gradient = gp.log_posterior_with_gradient()

    def negative(theta: np.ndarray):
        value, gradient = value_and_gradient(theta)
        if not math.isfinite(value):  # a failed Cholesky: a wall the line search backs off from
            return 1e300, np.zeros_like(theta)
        return -value, -gradient

    box = list(zip(lower, upper))
    ends = [minimize(negative, start, jac=True, method="L-BFGS-B", bounds=box,
                     options={"maxiter": int(max_iter)}).x for start in starts]

    with torch.no_grad():
        candidates = torch.from_numpy(np.concatenate([starts, np.stack(ends)]))
        # A diverged run (NaN end point) must not reach the Cholesky; starts are finite.
        candidates = candidates[torch.isfinite(candidates).all(-1)].clamp(lo, hi)
        values = torch.nan_to_num(gp.log_posterior_of(candidates), nan=-math.inf)
        best = candidates[values.argmax()]
    gp.kernel.lengthscale = best.exp().unsqueeze(0)
    return gp

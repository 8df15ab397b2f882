"""Maximise an acquisition over a box: raw quasi-random candidates, best starts, batched L-BFGS-B.

All restarts advance together: the objective handed to L-BFGS-B is the SUM of the acquisition over
the restarts, so one forward (and one autograd backward) per step evaluates every start, and the
gradient block of each start is its own acquisition gradient (the starts are independent).
"""
from __future__ import annotations

import math
from typing import Callable, Optional, Tuple

import numpy as np
import torch
from scipy.optimize import minimize
from torch import Tensor

from ..design import sobol

__all__ = ["check_bounds", "optimize_acquisition", "optimize_acquisition_direct", "polish", "raw_chunk_for"]


def check_bounds(bounds: Tensor, name: str = "bounds") -> Tensor:
    """Validate a 2 x d box (row 0 lower, row 1 upper) and return it as a float tensor."""
    bounds = torch.as_tensor(bounds)
    bounds = bounds if bounds.is_floating_point() else bounds.double()
    if bounds.dim() != 2 or bounds.shape[0] != 2 or bounds.shape[1] < 1:
        raise ValueError(f"{name} must have shape 2 x d (lower, upper), got {tuple(bounds.shape)}")
    if not torch.isfinite(bounds).all():
        raise ValueError(f"{name} must be finite, got {bounds.tolist()}")
    if (bounds[0] >= bounds[1]).any():
        bad = torch.nonzero(bounds[0] >= bounds[1]).flatten().tolist()
        raise ValueError(f"{name} must have lower < upper in every dimension; violated in dimensions {bad}")
    return bounds


def optimize_acquisition(
    acquisition: Callable[[Tensor], Tensor],
    bounds: Tensor,
    num_restarts: int = 10,
    raw_samples: int = 512,
    seed: Optional[int] = None,
    max_iter: int = 200,
    raw_chunk: int = 64,
) -> Tuple[Tensor, Tensor]:
    """Maximise ``acquisition`` over the box ``bounds``.

    Steps: evaluate ``raw_samples`` scrambled-Sobol points (batched calls of ``raw_chunk``), start from the
    ``num_restarts`` best, run L-BFGS-B on all starts together with autograd gradients, and return
    the best point found (never worse than the best raw sample). Bounds hold exactly.

    Args:
        acquisition: ``forward(X: b x 1 x d) -> b``, differentiable in X.
        bounds: 2 x d box.
        num_restarts: number of gradient-based starts.
        raw_samples: number of initial quasi-random candidates.
        seed: seed of the Sobol scrambling (None: random).
        max_iter: L-BFGS-B iteration limit.
        raw_chunk: raw candidates per acquisition call (:func:`raw_chunk_for` picks one from the
            work per candidate); it changes the speed, not the values beyond rounding.

    Returns:
        (x: d, value: 0-d tensor) the maximiser and its acquisition value.
    """
    bounds = check_bounds(bounds)
    if int(num_restarts) < 1 or int(raw_samples) < 1:
        raise ValueError(f"num_restarts and raw_samples must be >= 1, got {num_restarts}, {raw_samples}")
    if int(raw_chunk) != raw_chunk or raw_chunk < 1:
        raise ValueError(f"raw_chunk must be a positive integer, got {raw_chunk!r}")
    dtype = bounds.dtype
    lower, width = bounds[0], bounds[1] - bounds[0]
    d = bounds.shape[1]

    raw = lower + width * sobol(int(raw_samples), d, seed=seed, dtype=dtype)
    raw_values = _evaluate_in_chunks(acquisition, raw, int(raw_chunk))
    finite = torch.where(torch.isfinite(raw_values), raw_values, torch.full_like(raw_values, -float("inf")))
    k = min(int(num_restarts), raw.shape[0])
    starts = raw[finite.topk(k).indices]

    candidates, values = _lbfgsb(acquisition, starts, bounds, max_iter)
    best = values.argmax()
    if values[best] < finite.max():  # the line search of a joint problem can leave a start worse
        index = finite.argmax()
        return raw[index], finite[index]
    return candidates[best], values[best]


def polish(acquisition: Callable[[Tensor], Tensor], starts: Tensor, bounds: Tensor,
           max_iter: int = 200) -> Tuple[Tensor, Tensor]:
    """L-BFGS-B from the given starts (no random candidates): the best end point and its value.

    Args:
        acquisition: ``forward(X: b x 1 x d) -> b``, differentiable in X.
        starts: k x d points inside ``bounds``.
        bounds: 2 x d box.
        max_iter: L-BFGS-B iteration limit.

    Returns:
        (x: d, value: 0-d tensor), never worse than the best start.
    """
    bounds = check_bounds(bounds)
    starts = torch.as_tensor(starts, dtype=bounds.dtype).reshape(-1, bounds.shape[1])
    start_values = _evaluate_in_chunks(acquisition, starts, starts.shape[0])
    candidates, values = _lbfgsb(acquisition, starts, bounds, max_iter)
    best = values.argmax()
    if not values[best] >= start_values.max():
        index = start_values.argmax()
        return starts[index], start_values[index]
    return candidates[best], values[best]


def raw_chunk_for(entries_per_candidate: int) -> int:
    """Raw candidates per acquisition call for a GP acquisition: about 2^16 kernel entries per call.

    A GP acquisition with P integration points, m hyperparameter samples and n data builds
    m x (chunk P) x n intermediates; kept near 2^16 entries they stay in cache (measured at
    n = 100: with m = 10, P = 5 chunks of 16 take 40 ms for 512 candidates, chunks of 64 take
    59 ms and one call 81 ms; with m = 1, P = 5 chunks of 128 are fastest).

    Args:
        entries_per_candidate: P * m * n.

    Returns:
        A power of two in [16, 512].
    """
    chunk = 2 ** int(math.floor(math.log2(max(1.0, 65536 / max(1, int(entries_per_candidate))))))
    return int(min(512, max(16, chunk)))


def _evaluate_in_chunks(acquisition: Callable[[Tensor], Tensor], raw: Tensor, chunk: int = 64) -> Tensor:
    """acquisition at the b x d candidates ``raw``, ``chunk`` per call, without autograd; returns b.

    Candidates are independent under the ``b x 1 x d -> b`` convention, so the chunks' values are
    the values of one call over all of them (up to rounding).
    """
    values = []
    with torch.no_grad():
        for part in raw.split(chunk):
            value = acquisition(part.unsqueeze(-2))
            if value.shape != (part.shape[0],):
                raise ValueError(f"acquisition must map b x 1 x d to b, got output shape {tuple(value.shape)} "
                                 f"for b = {part.shape[0]}")
            values.append(value)
    return values[0] if len(values) == 1 else torch.cat(values)


def optimize_acquisition_direct(
    acquisition: Callable[[Tensor], Tensor],
    bounds: Tensor,
    max_evaluations: Optional[int] = None,
    polish: bool = True,
) -> Tuple[Tensor, Tensor]:
    """Maximise ``acquisition`` the authors' way: DIRECT-L globally, then a local polish.

    BayesOpt (REFERENCE section 2) runs DIRECT-L for 90% of 500 d evaluations and polishes the
    result with derivative-free local searches; here scipy's locally biased DIRECT gets the same
    budget and L-BFGS-B (autograd gradients) polishes from its point. Deterministic.

    Args:
        acquisition: ``forward(X: b x 1 x d) -> b``.
        bounds: 2 x d box.
        max_evaluations: DIRECT's budget (None: 0.9 * 500 d).
        polish: refine DIRECT's point with L-BFGS-B.

    Returns:
        (x: d, value: 0-d tensor) the maximiser and its acquisition value.
    """
    from scipy.optimize import direct

    bounds = check_bounds(bounds)
    dtype, d = bounds.dtype, bounds.shape[1]
    budget = int(max_evaluations if max_evaluations is not None else 0.9 * 500 * d)

    def negative(x: np.ndarray) -> float:
        with torch.no_grad():
            value = acquisition(torch.tensor(x, dtype=dtype).reshape(1, 1, d)).item()
        return -value if np.isfinite(value) else 1e300

    box = list(zip(bounds[0].tolist(), bounds[1].tolist()))
    found = direct(negative, box, maxfun=budget, locally_biased=True)
    start = torch.tensor(found.x, dtype=dtype).reshape(1, d)
    with torch.no_grad():
        start_value = acquisition(start.unsqueeze(-2)).reshape(())
    if not polish:
        return start[0], start_value
    candidates, values = _lbfgsb(acquisition, start, bounds, max_iter=200)
    if not values[0] > start_value:  # keep DIRECT's point unless the polish improves on it
        return start[0], start_value
    return candidates[0], values[0]


def _lbfgsb(acquisition: Callable[[Tensor], Tensor], starts: Tensor, bounds: Tensor,
            max_iter: int) -> Tuple[Tensor, Tensor]:
    """L-BFGS-B from k starts (k x d) together; returns the k end points and their values."""
    k, d = starts.shape
    dtype = bounds.dtype

    def objective(flat: np.ndarray) -> Tuple[float, np.ndarray]:
        X = torch.tensor(flat, dtype=dtype).reshape(k, 1, d).requires_grad_(True)
        values = acquisition(X)
        total = -values.sum()
        (grad,) = torch.autograd.grad(total, X)
        grad = torch.nan_to_num(grad, nan=0.0, posinf=0.0, neginf=0.0)
        loss = total.item()
        return (loss if np.isfinite(loss) else 1e300), grad.reshape(-1).double().numpy()

    box = list(zip(bounds[0].repeat(k).tolist(), bounds[1].repeat(k).tolist()))
    solution = minimize(objective, starts.reshape(-1).double().numpy(), jac=True, method="L-BFGS-B", bounds=box,
                        options={"maxiter": int(max_iter)})
    candidates = torch.tensor(solution.x, dtype=dtype).reshape(k, d)
    candidates = torch.max(torch.min(candidates, bounds[1]), bounds[0])
    with torch.no_grad():
        values = acquisition(candidates.unsqueeze(-2))
    return candidates, torch.where(torch.isfinite(values), values, torch.full_like(values, -float("inf")))

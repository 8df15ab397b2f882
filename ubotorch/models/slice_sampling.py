"""Slice sampling (Neal 2003) of GP log-lengthscales, the paper's hyperparameter method.

Coordinate-wise univariate slice sampling with stepping out and shrinkage; the
interval widths are tuned during burn-in and then frozen. The scalar bookkeeping
is plain Python; the log density is called on small batches (the two interval
ends of a stepping-out round together) and, for the GP, on plain lists through
its NumPy/LAPACK path (no tensor per call), which keeps one BO iteration's 110
sweeps cheap.
"""

from __future__ import annotations

import math
from typing import Callable, List, Optional, Sequence, Tuple, Union

import torch
from torch import Tensor

from .gp import GP

__all__ = ["slice_sample", "sample_hyperparameters"]

#: A bound of the sampled box: one float for every axis, or one per axis.
Bound = Union[float, Sequence[float]]


def _per_axis(value: Union[float, Sequence[float]], d: int) -> List[float]:
    """One float for every axis, or one per axis, as a list of floats (its length unchecked)."""
    return [float(value)] * d if isinstance(value, (int, float)) else [float(v) for v in value]

_BLOCK = 512  # uniforms drawn per call to the generator


class _Uniforms:
    """Stream of U[0, 1) floats drawn from a torch generator in blocks (fewer calls)."""

    def __init__(self, generator: Optional[torch.Generator]):
        self._generator = generator
        self._values: List[float] = []

    def __call__(self) -> float:
        if not self._values:
            block = torch.rand(_BLOCK, generator=self._generator, dtype=torch.float64)
            self._values = block.tolist()[::-1]
        return self._values.pop()


def slice_sample(
    log_prob: Callable[[Tensor], Tensor],
    x0: Tensor,
    num_samples: int,
    burn_in: int = 0,
    step_size: Union[float, Sequence[float]] = 1.0,
    generator: Optional[torch.Generator] = None,
    max_steps_out: int = 10,
    thin: int = 1,
    bounds: Optional[Tuple[Bound, Bound]] = None,
    tune: bool = True,
) -> Tensor:
    """Draw a Markov chain from exp(log_prob) by coordinate-wise slice sampling.

    One sweep updates each coordinate in turn: slice level log y = log p(x) − E,
    E ~ Exp(1); an interval of width w placed at random around x_i and stepped
    out by w (at most ``max_steps_out`` steps in all) until both ends leave the
    slice; then uniform proposals, shrinking the interval towards x_i on rejection.

    Args:
        log_prob: batched unnormalised log density, `k x d -> k` (may return -inf).
        x0: `d` starting point with a finite log density.
        num_samples: number of samples returned.
        burn_in: sweeps discarded before the first sample.
        step_size: initial interval width w, a float or one per dimension.
        generator: torch generator for reproducibility (None: the global one).
        max_steps_out: limit on stepping-out steps per update (>= 1).
        thin: sweeps per returned sample after burn-in.
        bounds: optional (lower, upper) box, each a float or one per dimension: points
            outside get -inf without a call to log_prob.
        tune: adapt each width during burn-in to three times the mean absolute move
            (floored at 1e-3 · step_size), then keep it fixed.

    Returns:
        `num_samples x d` samples (dtype and device of x0); the last row is the
        chain's final state, from which a later call can continue.
    """
    def log_prob_rows(rows: List[List[float]]) -> List[float]:
        # One tensor construction from Python lists: the cheapest way per call.
        return log_prob(torch.tensor(rows, dtype=x0.dtype, device=x0.device)).tolist()

    return _slice_sample(log_prob_rows, x0, num_samples, burn_in, step_size, generator, max_steps_out, thin,
                         bounds, tune)


def _slice_sample(
    log_prob_rows: Callable[[List[List[float]]], List[float]],
    x0: Tensor,
    num_samples: int,
    burn_in: int,
    step_size: Union[float, Sequence[float]],
    generator: Optional[torch.Generator],
    max_steps_out: int,
    thin: int,
    bounds: Optional[Tuple[Bound, Bound]],
    tune: bool,
) -> Tensor:
    """:func:`slice_sample` with the log density on rows of Python floats (`k` lists of d -> `k` floats).

    The chain's bookkeeping is plain Python, so a density that takes lists directly (the GP's
    NumPy path) saves a tensor round trip per evaluation; the chain is the same either way.
    """
    if not isinstance(x0, Tensor) or x0.dim() != 1 or not x0.is_floating_point():
        raise ValueError(f"x0 must be a 1-D floating tensor of shape d, got {x0!r}")
    for name, value, least in (("num_samples", num_samples, 1), ("burn_in", burn_in, 0),
                               ("max_steps_out", max_steps_out, 1), ("thin", thin, 1)):
        if int(value) != value or value < least:
            raise ValueError(f"{name} must be an integer >= {least}, got {value!r}")
    d = x0.shape[0]
    widths = _per_axis(step_size, d)
    if len(widths) != d or not all(math.isfinite(w) and w > 0 for w in widths):
        raise ValueError(f"step_size must be positive, a float or {d} values, got {step_size!r}")
    min_width = [1e-3 * w for w in widths]
    lower, upper = ([-math.inf] * d, [math.inf] * d) if bounds is None else (_per_axis(bounds[0], d),
                                                                           _per_axis(bounds[1], d))
    if len(lower) != d or len(upper) != d:
        raise ValueError(f"bounds must hold a float or {d} values per side, got {bounds!r}")

    x = x0.detach().clone()
    point = x.tolist()
    uniform = _Uniforms(generator)

    def evaluate(i: int, values: List[float]) -> List[float]:
        """log_prob at copies of the current point with coordinate i set to each value."""
        low, high = lower[i], upper[i]
        inside = [v for v in values if low <= v <= high]
        if inside:
            out = iter(log_prob_rows([point[:i] + [v] + point[i + 1:] for v in inside]))
        return [next(out) if low <= v <= high else -math.inf for v in values]

    if not all(low <= v <= high for low, v, high in zip(lower, point, upper)):
        raise ValueError(f"x0 = {point} lies outside bounds {bounds}")
    logp = float(log_prob_rows([list(point)])[0])
    if not math.isfinite(logp):
        raise ValueError(f"log_prob(x0) must be finite, got {logp} at x0 = {point}")

    samples = x.new_empty(int(num_samples), d)
    total = int(burn_in) + int(num_samples) * int(thin)
    moved = [0.0] * d  # Σ |Δx_i| over the burn-in sweeps so far
    for sweep in range(total):
        for i in range(d):
            old = point[i]
            point[i], logp = _update_coordinate(evaluate, i, old, logp, widths[i], int(max_steps_out), uniform)
            if tune and sweep < burn_in:
                # Width ← 3 · mean |Δx_i|: about the slice's extent, so few steps
                # out and few shrinkages (2 and 4 cost slightly more evaluations).
                # Frozen after burn-in: the kept chain is time-homogeneous.
                moved[i] += abs(point[i] - old)
                widths[i] = max(3.0 * moved[i] / (sweep + 1), min_width[i])
        done = sweep + 1 - int(burn_in)
        if done > 0 and done % int(thin) == 0:
            samples[done // int(thin) - 1] = torch.tensor(point, dtype=x.dtype)
    return samples


def _update_coordinate(
    evaluate: Callable[[int, List[float]], List[float]],
    i: int,
    xi: float,
    logp: float,
    width: float,
    max_steps_out: int,
    uniform: _Uniforms,
) -> Tuple[float, float]:
    """One univariate slice-sampling update of coordinate i (Neal 2003, figs. 3 and 5)."""
    log_y = logp + math.log1p(-uniform())  # log p(x) − Exp(1); 1 − U lies in (0, 1]
    left = xi - width * uniform()
    right = left + width
    steps_left = math.floor(max_steps_out * uniform())
    steps_right = max_steps_out - 1 - steps_left
    # Stepping out: both ends are probed in one batched call per round; the result
    # is the same as Neal's sequential loops, which are independent of each other.
    while steps_left > 0 or steps_right > 0:
        probe = ([left] if steps_left > 0 else []) + ([right] if steps_right > 0 else [])
        values = evaluate(i, probe)
        if steps_left > 0:
            if values.pop(0) > log_y:
                left -= width
                steps_left -= 1
            else:
                steps_left = 0
        if steps_right > 0:
            if values.pop(0) > log_y:
                right += width
                steps_right -= 1
            else:
                steps_right = 0
    # Shrinkage. x_i itself is in the slice, so the loop ends; the width test only
    # guards against log_y == log p(x) exactly (U = 0), where nothing else qualifies.
    while right - left > 1e-12 * max(1.0, abs(xi)):
        proposal = left + (right - left) * uniform()
        value = evaluate(i, [proposal])[0]
        if value > log_y:
            return proposal, value
        if proposal < xi:
            left = proposal
        else:
            right = proposal
    return xi, logp


def sample_hyperparameters(
    gp: GP, num_samples: int = 10, burn_in: int = 100, seed: Optional[int] = None, thin: int = 1
) -> Tensor:
    """Slice-sample the log-lengthscale posterior and store the samples in gp.

    Target: log p(y | θ) + log p(θ) (``gp.log_posterior_of``) in float64, -inf
    outside ``gp.log_lengthscale_bounds`` (``LOG_LENGTHSCALE_BOUNDS``, raised per axis by the GP's
    ``lengthscale_floor``). The chain starts from gp's last current
    lengthscale sample (clamped into the box), so calling this again after new data
    continues the chain, as in the authors' code; nothing else is kept between calls.

    Args:
        gp: the model; afterwards ``gp.kernel.lengthscale`` holds the samples (m = num_samples).
        num_samples: number of samples kept.
        burn_in: sweeps discarded first.
        seed: seed of a private torch generator (None: the global generator).
        thin: sweeps per kept sample.

    Returns:
        `num_samples x d` lengthscale samples (not logs), in gp's dtype.
    """
    lo, hi = gp.log_lengthscale_bounds
    generator = None if seed is None else torch.Generator().manual_seed(int(seed))
    with torch.no_grad():
        x0 = gp.kernel.raw_lengthscale[-1].detach().to(torch.float64).clamp(torch.tensor(lo), torch.tensor(hi))
        # The GP's NumPy/LAPACK density on lists (same values as gp.log_posterior_of, no tensors).
        log_theta = _slice_sample(gp.log_posterior_rows(), x0, num_samples, burn_in, 1.0, generator, 10, thin,
                                  (lo, hi), True)
        gp.kernel.lengthscale = log_theta.exp()
    return gp.kernel.lengthscale.detach()

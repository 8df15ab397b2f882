"""Exact GP regression with m hyperparameter samples evaluated in one batch.

Conventions (as in BayesOpt, the authors' library):

- outputs are standardised internally, y = (Y − mean(Y)) / std(Y), with std := 1 when
  n = 1 or Y is constant; the prior mean is 0 on that scale (``prior_mean="zero"``: y = Y / std(Y),
  a prior mean of 0 in the units of Y, as the authors fix it);
- the prior covariance is s · (C + σ² I): C the unit-variance correlation matrix of
  the kernel, s the fixed ``outputscale`` and σ² the relative nugget ``noise``;
- log-lengthscales have an independent Normal(loc, scale) prior per dimension.

Posterior predictions come back in the original units of Y, for the latent f.
"""

from __future__ import annotations

import math
from types import SimpleNamespace
from typing import List, Optional, Sequence, Tuple, Union

import numpy as np
import torch
from torch import Tensor, nn

from .evidence import GPEvidence
from .kernels import Matern52Kernel, StationaryKernel
from .linalg import psd_cholesky, quad_and_half_logdet_lapack
from .moments import posterior_moments

__all__ = ["GP", "LOG_LENGTHSCALE_BOUNDS", "psd_cholesky"]

#: Box for log-lengthscales used by ``fit_map`` and ``sample_hyperparameters``:
#: lengthscales in [1e-3, 1e2], sensible for inputs normalised to the unit cube.
LOG_LENGTHSCALE_BOUNDS: Tuple[float, float] = (math.log(1e-3), math.log(1e2))


def _check_finite(name: str, value: Tensor) -> None:
    """Raise ValueError naming the first NaN/inf entry, e.g. "train_Y[3] is nan"."""
    bad = ~torch.isfinite(value)
    if bool(bad.any()):
        idx = tuple(int(i) for i in bad.nonzero()[0])
        raise ValueError(f"{name}[{', '.join(map(str, idx))}] is {float(value[idx])}")


def _checked_floor(floor, d: int) -> Optional[Tuple[float, ...]]:
    """``lengthscale_floor`` as d floats in [0, 1e2) (None stays None)."""
    if floor is None:
        return None
    values = [floor] * d if isinstance(floor, (int, float)) else list(torch.as_tensor(floor).reshape(-1).tolist())
    hi = math.exp(LOG_LENGTHSCALE_BOUNDS[1])
    if len(values) != d or not all(isinstance(v, (int, float)) and math.isfinite(v) and 0 <= v < hi for v in values):
        raise ValueError(f"lengthscale_floor must be None or {d} finite floats in [0, {hi:g}), got {floor!r}")
    return tuple(float(v) for v in values)


def _validate_train_data(train_X: Tensor, train_Y: Tensor) -> Tuple[Tensor, Tensor]:
    """Check shapes and values; return (`n x d` floating X, `n` Y in X's dtype)."""
    if not isinstance(train_X, Tensor):
        raise TypeError(f"train_X must be a torch.Tensor of shape n x d, got {type(train_X).__name__}")
    if not isinstance(train_Y, Tensor):
        raise TypeError(f"train_Y must be a torch.Tensor of shape n, got {type(train_Y).__name__}")
    if train_X.dim() != 2 or train_X.shape[0] < 1 or train_X.shape[1] < 1:
        raise ValueError(f"train_X must have shape n x d with n, d >= 1, got {tuple(train_X.shape)}")
    n = train_X.shape[0]
    if train_Y.dim() == 2 and train_Y.shape[1] == 1:
        train_Y = train_Y.squeeze(-1)
    if train_Y.shape != (n,):
        raise ValueError(f"train_Y must have shape n = {n} (or n x 1), got {tuple(train_Y.shape)}")
    if not train_X.is_floating_point():
        train_X = train_X.to(torch.get_default_dtype())
    train_Y = train_Y.to(dtype=train_X.dtype, device=train_X.device)
    _check_finite("train_X", train_X)
    _check_finite("train_Y", train_Y)
    # Copies: the model must not alias (and later see edits to) the caller's tensors.
    return train_X.detach().clone(), train_Y.detach().clone()


class GP(GPEvidence, nn.Module):
    """Exact GP regression, batched over m lengthscale samples.

    Prediction for sample i (paper eq. 1 on the standardised scale, latent f), with
    cᵢ = kᵢ(X, x) and Cᵢ = kᵢ(X, X) unit-variance correlations:
    μᵢ = cᵢᵀ (Cᵢ + σ² I)⁻¹ y,  σᵢ² = s (1 − cᵢᵀ (Cᵢ + σ² I)⁻¹ cᵢ).

    Args:
        train_X: `n x d` training inputs.
        train_Y: `n` (or `n x 1`) training outputs.
        noise: nugget σ² added to the diagonal of the unit-variance correlation
            matrix (relative to the signal variance, as in BayesOpt).
        kernel: a :class:`StationaryKernel` of dimension d (default
            ``Matern52Kernel(d)``); converted in place to train_X's dtype/device.
        outputscale: fixed signal variance s on the standardised scale.
        lengthscale_prior: (loc, scale) of the Normal prior on each log-lengthscale,
            or None for a flat prior.
        signal_variance: optional fixed signal variance in the ORIGINAL units of Y (the
            authors' ``sigma_s``); it overrides ``outputscale`` with s = signal_variance /
            std(Y)^2, so the prior spread no longer follows where the samples happen to lie.
        prior_mean: "empirical" (the prior mean is mean(Y): y is centred) or "zero" (the
            authors' constant mean fixed at 0: y = Y / std(Y), not centred).
        lengthscale_floor: None, or the shortest lengthscale the fits may reach, one float or
            one per dimension (above ``LOG_LENGTHSCALE_BOUNDS``' 1e-3 to count): a robust
            objective averages away structure shorter than its input noise, so its std is
            the natural floor (``LoopConfig.lengthscale_floor``).
    """

    def __init__(
        self,
        train_X: Tensor,
        train_Y: Tensor,
        noise: float = 1e-6,
        kernel: Optional[StationaryKernel] = None,
        outputscale: float = 1.0,
        lengthscale_prior: Optional[Tuple[float, float]] = (0.0, 10.0),
        signal_variance: Optional[float] = None,
        prior_mean: str = "empirical",
        lengthscale_floor: Union[float, Sequence[float], None] = None,
    ):
        super().__init__()
        if prior_mean not in ("empirical", "zero"):
            raise ValueError(f"prior_mean must be 'empirical' or 'zero', got {prior_mean!r}")
        train_X, train_Y = _validate_train_data(train_X, train_Y)
        d = train_X.shape[-1]
        if kernel is None:
            kernel = Matern52Kernel(d)
        if not isinstance(kernel, StationaryKernel):
            raise TypeError(f"kernel must be a StationaryKernel, got {type(kernel).__name__}")
        if kernel.dim != d:
            raise ValueError(f"kernel has dim {kernel.dim} but train_X has d = {d} columns")
        if not (math.isfinite(noise) and noise >= 0):
            raise ValueError(f"noise must be finite and >= 0, got {noise!r}")
        if not (math.isfinite(outputscale) and outputscale > 0):
            raise ValueError(f"outputscale must be finite and > 0, got {outputscale!r}")
        if signal_variance is not None and not (math.isfinite(signal_variance) and signal_variance > 0):
            raise ValueError(f"signal_variance must be finite and > 0, got {signal_variance!r}")
        if lengthscale_prior is not None:
            loc, scale = (float(v) for v in lengthscale_prior)
            if not (math.isfinite(loc) and math.isfinite(scale) and scale > 0):
                raise ValueError(f"lengthscale_prior must be (loc, scale > 0), got {lengthscale_prior!r}")
            lengthscale_prior = (loc, scale)
        self.lengthscale_floor = _checked_floor(lengthscale_floor, d)
        self.kernel = kernel.to(dtype=train_X.dtype, device=train_X.device)
        self.noise = float(noise)
        self._outputscale = float(outputscale)
        self.signal_variance = None if signal_variance is None else float(signal_variance)
        self.lengthscale_prior = lengthscale_prior
        self.prior_mean = prior_mean
        self.register_buffer("train_X", train_X)
        self.register_buffer("train_Y", train_Y)
        self._train_cache: Optional[SimpleNamespace] = None
        self._pred_cache: Optional[SimpleNamespace] = None

    @property
    def dim(self) -> int:
        """Input dimension d."""
        return self.train_X.shape[-1]

    @property
    def log_lengthscale_bounds(self) -> Tuple[List[float], List[float]]:
        """(lower, upper) log-lengthscales per dimension (two lists of d) that fits and samplers keep
        to: ``LOG_LENGTHSCALE_BOUNDS``, the lower one raised to ``log(lengthscale_floor)``."""
        lo, hi = LOG_LENGTHSCALE_BOUNDS
        floor = self.lengthscale_floor or (0.0,) * self.dim
        return [max(lo, math.log(v)) if v > 0 else lo for v in floor], [hi] * self.dim

    @property
    def outputscale(self) -> float:
        """Signal variance s on the standardised scale (from ``signal_variance`` when that is set)."""
        if self.signal_variance is None:
            return self._outputscale
        return self.signal_variance / float(self.train_state().std) ** 2

    @property
    def num_samples(self) -> int:
        """Number m of lengthscale samples (leading dimension of every output)."""
        return self.kernel.num_samples

    def set_train_data(self, train_X: Tensor, train_Y: Tensor) -> None:
        """Replace the training data, keeping the hyperparameters (warm start).

        Args:
            train_X: `n x d` inputs (same d), cast to the model's dtype and device.
            train_Y: `n` outputs.
        """
        train_X, train_Y = _validate_train_data(train_X, train_Y)
        if train_X.shape[-1] != self.dim:
            raise ValueError(f"train_X must have shape n x {self.dim}, got {tuple(train_X.shape)}")
        self.train_X = train_X.to(self.train_X)
        self.train_Y = train_Y.to(self.train_Y)

    # ----------------------------------------------------------------- caches
    def train_state(self) -> SimpleNamespace:
        """Standardisation and per-dimension squared distances of the current data.

        Cached against a copy of the data and compared by value, so in-place edits,
        ``set_train_data`` and ``.to()`` all invalidate it.
        """
        X, Y = self.train_X, self.train_Y
        c = self._train_cache
        if (
            c is not None
            and c.X.dtype == X.dtype
            and c.X.device == X.device
            and torch.equal(c.X, X)
            and torch.equal(c.Y, Y)
        ):
            return c
        with torch.no_grad():
            n = Y.shape[0]
            mean = Y.mean() if self.prior_mean == "empirical" else torch.zeros((), dtype=Y.dtype, device=Y.device)
            std = Y.std() if n > 1 else torch.ones((), dtype=Y.dtype, device=Y.device)
            if not bool(std >= 1e-12):
                std = torch.ones_like(std)
            diff = X.T.unsqueeze(-1) - X.T.unsqueeze(-2)  # d x n x n
            c = SimpleNamespace(
                X=X.clone(),
                Y=Y.clone(),
                mean=mean,
                std=std,
                y=(Y - mean) / std,
                sqdist=diff * diff,
                by_dtype={},
            )
        self._train_cache = c
        return c

    def _data_in(self, dtype: torch.dtype) -> Tuple[Tensor, Tensor]:
        """(`d x n x n` squared distances per dimension, `n` standardised y) in dtype."""
        c = self.train_state()
        if dtype not in c.by_dtype:
            c.by_dtype[dtype] = (c.sqdist.to(dtype), c.y.to(dtype))
        return c.by_dtype[dtype]

    def _gram_of(self, log_lengthscale: Tensor, sqdist: Tensor) -> Tensor:
        """`k x n x n` matrices C + σ² I for `k x d` log-lengthscales."""
        # r² = Σ_j D_j / ℓ_j², accumulated elementwise: a BLAS matmul here is far
        # slower for these sizes once BLAS threads compete for the cores.
        inv_sq = torch.exp(-2.0 * log_lengthscale)[:, :, None, None]  # k x d x 1 x 1
        r2 = sqdist[0] * inv_sq[:, 0]
        for j in range(1, sqdist.shape[0]):
            r2 = torch.addcmul(r2, sqdist[j], inv_sq[:, j])
        C = self.kernel.from_scaled_sqdist(r2)
        if C.requires_grad:
            # Out of place: the kernel's last op may have saved C for backward (exp does).
            n = C.shape[-1]
            return C + self.noise * torch.eye(n, dtype=C.dtype, device=C.device)
        # No autograd (the prediction cache): add the nugget in place, no identity matrix.
        C.diagonal(dim1=-2, dim2=-1).add_(self.noise)
        return C

    def _lml_terms_numpy(
        self, log_lengthscale: np.ndarray, sqdist: np.ndarray, y: np.ndarray
    ) -> Tuple[np.ndarray, np.ndarray]:
        """(yᵀ K⁻¹ y, ½ log det K), K = C + σ² I, in NumPy/LAPACK: the sampler's hot path.

        Torch's CPU kernels (exp, sqrt, Cholesky) enter OpenMP parallel regions even
        at these sizes, which costs milliseconds per call when the cores are busy;
        NumPy ufuncs and these LAPACK calls stay single-threaded.
        """
        inv_sq = np.exp(-2.0 * log_lengthscale)  # k x d
        r2 = sqdist[0] * inv_sq[:, 0, None, None]
        for j in range(1, sqdist.shape[0]):
            r2 += sqdist[j] * inv_sq[:, j, None, None]
        C = self.kernel.from_scaled_sqdist_numpy(r2)
        diag = np.arange(C.shape[-1])
        C[:, diag, diag] += self.noise  # fancy indexing: in place whatever C's layout
        return quad_and_half_logdet_lapack(C, y)

    def pred_state(self) -> SimpleNamespace:
        """Cholesky factors and K⁻¹y for the current lengthscales (cached by value)."""
        train = self.train_state()
        raw = self.kernel.raw_lengthscale.detach()
        c = self._pred_cache
        if (
            c is not None
            and c.train is train
            and c.raw.dtype == raw.dtype
            and c.raw.shape == raw.shape
            and torch.equal(c.raw, raw)
            and c.noise == self.noise
            and c.outputscale == self.outputscale
        ):
            return c
        with torch.no_grad():
            sqdist, y = self._data_in(raw.dtype)
            L = psd_cholesky(self._gram_of(raw, sqdist))
            # Kernel matrix is s (C + σ² I); s cancels in the mean: μ = k*ᵀ (C + σ² I)⁻¹ y.
            alpha = torch.cholesky_solve(y.expand(L.shape[0], -1).unsqueeze(-1), L).squeeze(-1)
        c = SimpleNamespace(
            train=train, raw=raw.clone(), noise=self.noise, outputscale=self.outputscale, L=L, alpha=alpha,
        )
        self._pred_cache = c
        return c

    # ------------------------------------------------------------- prediction
    def posterior(self, X: Tensor) -> Tuple[Tensor, Tensor]:
        """Posterior mean and variance of the latent f for all m samples at once.

        Gradients flow to X; the hyperparameters are treated as constants here
        (use :meth:`log_marginal_likelihood` for hyperparameter gradients).

        Args:
            X: `... x d` query points (cast to the model's dtype).

        Returns:
            (mean, variance), each `m x ...`, in the original units of Y:
            μ = mean(Y) + std(Y) μ_s and σ² = std(Y)² max(σ_s², 1e-12 s).
        """
        if not isinstance(X, Tensor):
            raise TypeError(f"X must be a torch.Tensor of shape ... x {self.dim}, got {type(X).__name__}")
        if X.dim() < 1 or X.shape[-1] != self.dim:
            raise ValueError(f"X must have shape ... x {self.dim}, got {tuple(X.shape)}")
        train = self.train_state()
        state = self.pred_state()
        X = X.to(dtype=self.train_X.dtype, device=self.train_X.device)
        batch_shape = X.shape[:-1]
        mean, var = posterior_moments(X.reshape(-1, self.dim), self.train_X, state.raw.exp(), state.L, state.alpha,
                                      self.outputscale, self.kernel.from_scaled_sqdist,
                                      self.kernel.value_and_slope)  # m x N each
        var = var.clamp_min(1e-12 * self.outputscale)
        m = state.L.shape[0]
        mean = train.mean + train.std * mean
        var = train.std.square() * var
        return mean.reshape((m,) + batch_shape), var.reshape((m,) + batch_shape)

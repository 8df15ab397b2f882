"""The (unscented) Bayesian optimisation loop: ask / tell, run, JSON-lines log and exact resume.

The loop works in the unit cube [0, 1]^d whatever the user's bounds; the input noise is
N(0, diag(sigma_x^2)) in those normalised units (isotropic as in the paper, or one sigma per
axis), or a given covariance; noise leaving the box follows ``LoopConfig.boundary``. One iteration: ask
(the acquisition's argmax), evaluate, tell (add the data, refit the GP, choose the incumbent,
append one :class:`~ubotorch.loop.records.EvaluationRecord` to the log). Every random choice is
seeded by (seed, evaluation index, stream) (``ubotorch.loop.seeding``), so
``BayesianOptimizer.resume(log_path)`` continues a killed run with exactly the proposals an
uninterrupted run would have made.
"""
from __future__ import annotations

import os
import time
from typing import Any, Callable, List, Optional, Union

import torch
from torch import Tensor, nn

from ..acquisition import Unscented, UnscentedOutcome, build_acquisition
from ..models import GP, Matern52Kernel, RBFKernel, fit_map, sample_hyperparameters
from ..rules import make_rule
from ..unscented import IntegrationRule
from .config import LoopConfig
from .covariance_log import logged_covariance, restored_covariance
from .optim import check_bounds, optimize_acquisition, optimize_acquisition_direct, polish, raw_chunk_for
from .protocol import Loop
from .records import EvaluationRecord, JsonLines
from .result import Result
from .seeding import Stream, stream_seed

__all__ = ["BayesianOptimizer", "Result"]

_KERNELS = {"matern52": Matern52Kernel, "rbf": RBFKernel}
_FORMAT_VERSION = 1
# Points of the box at which a covariance that depends on x sets the lengthscale floor.
_FLOOR_POINTS = 64


class BayesianOptimizer(Loop):
    """Bayesian optimisation with unscented acquisitions and the unscented-outcome incumbent (a ``Loop``).

    Args:
        bounds: 2 x d box of the search space (user units).
        config: the run's :class:`~ubotorch.loop.config.LoopConfig` (e.g. ``PRESETS["ubo"]``); a
            registry name or acquisition class here is taken as ``acquisition``.
        log_path: JSON-lines log; every ``tell`` appends a line (see ``resume``).
        input_covariance: the input noise in the unit cube instead of the isotropic
            ``input_noise_std``: a fixed d x d covariance, or a callable ``X: ... x d -> ... x d x d``
            (each candidate's own covariance, heteroscedastic noise). A matrix is written to the
            log's config line and ``resume`` restores it; a callable is logged by name and must
            be passed to ``resume`` again.
        **options: any ``LoopConfig`` option (acquisition, input_noise_std, incumbent,
            hyperparameters, n_init, seed, ...), applied on top of ``config``.

    Attributes:
        config: the validated configuration.
        model: the current GP (None before the first fit); ``transform`` the acquisition's
            integration rule of the input noise in the unit cube (``config.rule``; by default the
            unscented transform up to d = 3, spherical cubature above), ``incumbent_transform`` the unscented outcome's
            (``config.incumbent_rule``; the same object by default).
    """

    def __init__(
        self,
        bounds: Tensor,
        config: Union[LoopConfig, str, Callable[..., nn.Module], None] = None,
        *,
        log_path: Optional[Union[str, os.PathLike]] = None,
        input_covariance: Union[Tensor, Callable[[Tensor], Tensor], None] = None,
        **options: Any,
    ) -> None:
        if config is not None and not isinstance(config, LoopConfig):
            options = {"acquisition": config, **options}
            config = None
        try:
            self.config = (config or LoopConfig()).replace(**options)
        except TypeError as error:
            raise TypeError(f"BayesianOptimizer: {error}") from None
        self.bounds = check_bounds(bounds).double()
        self.dim = self.bounds.shape[1]
        std = self.config.input_noise_std
        if isinstance(std, tuple) and len(std) != self.dim:
            raise ValueError(f"input_noise_std must be one float or {self.dim} of them (one per axis), got {list(std)}")
        self._unit_box = torch.stack([torch.zeros(self.dim), torch.ones(self.dim)]).double()
        # The sigma points follow the boundary model of the unit cube (reset / clip), or leave it.
        box = self._unit_box
        self.transform = self._rule(self.config.rule, box, input_covariance)
        # The unscented outcome's rule (the answer): the acquisition's unless one is named.
        incumbent_rule = self.config.incumbent_rule
        self.incumbent_transform = (self.transform if incumbent_rule is None
                                    else self._rule(incumbent_rule, box, input_covariance))
        self.input_covariance = input_covariance
        self._lengthscale_floor = self._noise_floor(input_covariance)
        self.model: Optional[GP] = None
        self._continuous: Optional[tuple] = None  # (data size, fit count, unit point) of "continuous"
        self._fits = 0
        self._outcomes: Optional[Tensor] = None  # _observed_outcomes of the current model
        self._start(self.config, None if log_path is None else os.fspath(log_path),
                    lambda: {"type": "config", "version": _FORMAT_VERSION, "bounds": self.bounds.tolist(),
                             **self.config.to_dict(), "input_covariance": logged_covariance(input_covariance)})

    # ----------------------------------------------------------------------------------------
    # public API (ask, tell and run: ubotorch.loop.protocol.Loop)
    def _propose(self, index: int) -> Tensor:
        """The acquisition's argmax on the current GP (unit cube, d)."""
        config = self.config
        model = self._current_model()
        best = max(self._Y) if config.best_f == "observed" else float(self._observed_outcomes().max())
        acquisition = build_acquisition(config.acquisition, model=model, best_f=best + config.ei_bias,
                                        transform=self.transform, maximize=True, beta=config.beta)
        if config.optimizer == "direct":
            x_unit, _ = optimize_acquisition_direct(acquisition, self._unit_box)
        else:
            # Kernel entries per raw candidate set the chunk size (speed only).
            points = acquisition.transform.num_points if isinstance(acquisition, Unscented) else 1
            entries = points * self.model.num_samples * self.model.train_X.shape[0]
            x_unit, _ = optimize_acquisition(acquisition, self._unit_box, num_restarts=config.num_restarts,
                                             raw_samples=config.raw_samples,
                                             seed=stream_seed(config.seed, index, Stream.ACQUISITION),
                                             raw_chunk=raw_chunk_for(entries))
        return x_unit

    def incumbent(self) -> Tensor:
        """The current answer (user units): argmax UO over observed points (or over the box, for
        ``incumbent="continuous"``), or the best observation."""
        if not self._Y:
            raise RuntimeError("no successful evaluation yet: the incumbent is undefined")
        return self._to_user(self._incumbent_unit())

    def unscented_outcome(self, X: Tensor) -> Tensor:
        """The unscented outcome (UO, the model's expected value under the input noise) at ``X``.

        Args:
            X: n x d points in user units.

        Returns:
            n values, in the objective's sense (negated back when minimising).

        Raises:
            RuntimeError: before the first fit.
        """
        if self.model is None:
            raise RuntimeError("the model is not fitted yet: the unscented outcome is undefined")
        X_unit = torch.stack([self._to_unit(x) for x in torch.as_tensor(X, dtype=torch.float64)])
        return self._unscented_outcome(X_unit) * self._sign

    def result(self) -> Result:
        """The run's ``Result`` so far."""
        X = torch.stack([self._to_user(x) for x in self._X]) if self._X else torch.zeros(0, self.dim)
        Y = torch.tensor(self._Y, dtype=torch.float64) * self._sign
        if not self._Y:
            return Result(torch.full((self.dim,), float("nan")), X, Y, list(self.history))
        outcomes = None if self.model is None else self._observed_outcomes() * self._sign
        index = self._incumbent_index()
        return Result(self._to_user(self._incumbent_unit()), X, Y, list(self.history), index, outcomes)

    @classmethod
    def resume(
        cls, log_path: Union[str, os.PathLike], acquisition: Optional[Callable[..., nn.Module]] = None,
        input_covariance: Union[Tensor, Callable[[Tensor], Tensor], None] = None,
    ) -> "BayesianOptimizer":
        """Rebuild an optimiser from its JSON-lines log, ready to continue where it stopped.

        A last line cut short by a kill is dropped (that evaluation is redone, with the same
        proposal). The model is restored from the logged hyperparameter samples, so the next
        proposals equal those of an uninterrupted run with the same seed.

        Args:
            log_path: the log written by a previous optimiser.
            acquisition: the class or factory, required when the run used one (not a name).
            input_covariance: the run's ``input_covariance``: needed again for a callable; a matrix
                is read from the log (one passed must equal it).

        Raises:
            ValueError: ``input_covariance`` differs from the logged one, or a callable is missing.
        """
        log_path = os.fspath(log_path)
        log = JsonLines(log_path)
        if not log.existing_path().exists():  # plain, or compacted to log_path + ".xz"
            raise FileNotFoundError(f"log_path {log_path!r} does not exist")
        entries = log.read(repair=True)
        if not entries or not isinstance(entries[0], dict) or entries[0].get("type") != "config":
            raise ValueError(f"log_path {log_path!r} does not start with a config line")
        saved = {k: v for k, v in entries[0].items() if k not in ("type", "version", "bounds", "input_covariance")}
        if "input_covariance" in entries[0]:  # older logs did not write it: take what is passed
            input_covariance = restored_covariance(entries[0]["input_covariance"], input_covariance, log_path)
        try:
            config = LoopConfig.from_dict(saved, acquisition)
        except ValueError as error:
            raise ValueError(f"{error} (log {log_path!r})") from None
        optimizer = cls(torch.tensor(entries[0]["bounds"], dtype=torch.float64), config, log_path=log_path,
                        input_covariance=input_covariance)
        optimizer._replay(entries[1:])
        fitted = [r for r in entries[1:] if r.raw_lengthscales is not None]
        if fitted:
            optimizer._restore_model(fitted[-1].raw_lengthscales)
        return optimizer

    # ----------------------------------------------------------------------------------------
    # internals
    def _rule(self, name: str, box: Optional[Tensor], input_covariance) -> "IntegrationRule":
        """The integration rule ``name`` (``ubotorch.rules``) of the run's input noise."""
        if input_covariance is None:
            noise = dict(std=self.config.input_noise_std)
        elif isinstance(input_covariance, Tensor):
            noise = dict(covariance=input_covariance.double())
        else:
            noise = dict(covariance_fn=input_covariance)
        return make_rule(name, self.dim, kappa=self.config.kappa, bounds=box, seed=self.config.seed,
                         boundary=self.config.sigma_point_model, **noise)

    def _told(self, index: int, x_unit: Tensor, value: Optional[float], failed: bool,
              error: Optional[str]) -> EvaluationRecord:
        # The model is fitted from the end of the initial design on, unless a skipped failure
        # left the data as they were.
        skipped = failed and self.config.on_failure == "skip"
        refit = index + 1 >= self.config.n_init and self._Y and not skipped
        fit_seconds = self._refit(index) if refit else 0.0
        return self._record(index, x_unit, value, failed, error, fit_seconds)

    def _record(self, index: int, x_unit: Tensor, value: Optional[float], failed: bool, error: Optional[str],
                fit_seconds: float) -> EvaluationRecord:
        incumbent, incumbent_uo = None, None
        if self._Y:
            answer = self._incumbent_unit()
            incumbent = self._to_user(answer).tolist()
            if self.model is not None:
                # An observed answer's outcome is in the batch the incumbent came from.
                outcome = (self._unscented_outcome(answer.unsqueeze(0))[0] if self.config.incumbent == "continuous"
                           else self._observed_outcomes()[self._incumbent_index()])
                incumbent_uo = self._sign * float(outcome)
        kernel = None if self.model is None else self.model.kernel
        record = EvaluationRecord(
            index=index,
            phase=self._phase(index),
            x=self._to_user(x_unit).tolist(),
            x_unit=x_unit.tolist(),
            y=None if failed else value,
            failed=bool(failed),
            error=error,
            incumbent=incumbent,
            incumbent_uo=incumbent_uo,
            best_observed=self._sign * max(self._Y) if self._Y else None,
            fit_seconds=fit_seconds,
            acq_seconds=self._pending_acq_seconds,
            lengthscales=None if kernel is None else kernel.lengthscale.tolist(),
            # the chain's exact state (log-lengthscales): exp/log round trips are not bit-exact
            raw_lengthscales=None if kernel is None else kernel.raw_lengthscale.tolist(),
        )
        return record

    def _refit(self, index: int) -> float:
        """Fit the GP to the current data (continuing the hyperparameter chain). Returns seconds."""
        start, config = time.perf_counter(), self.config
        self._outcomes = None
        self._update_model_data()
        seed = stream_seed(config.seed, index, Stream.HYPERPARAMETERS)
        if config.hyperparameters == "mcmc":
            sample_hyperparameters(self.model, num_samples=config.num_samples, burn_in=config.burn_in, seed=seed)
        elif config.hyperparameters == "map":
            fit_map(self.model, seed=seed)
        self._fits += 1
        return time.perf_counter() - start

    def _update_model_data(self) -> None:
        X, Y = torch.stack(self._X), torch.tensor(self._Y, dtype=torch.float64)
        if self.model is None:
            self.model = self._new_model(X, Y)
        else:
            self.model.set_train_data(X, Y)

    def _new_model(self, X: Tensor, Y: Tensor) -> GP:
        config = self.config
        return GP(X, Y, noise=config.noise, kernel=_KERNELS[config.kernel](self.dim),
                  signal_variance=config.signal_variance, prior_mean=config.prior_mean,
                  lengthscale_prior=config.lengthscale_prior_params(self.dim),
                  lengthscale_floor=self._lengthscale_floor)

    def _noise_floor(self, input_covariance) -> Optional[List[float]]:
        """The GP's ``lengthscale_floor`` (unit cube, one per axis) for ``config.lengthscale_floor``."""
        if self.config.lengthscale_floor == "none":
            return None
        if input_covariance is None:
            std = self.config.input_noise_std
            return list(std) if isinstance(std, tuple) else [std] * self.dim
        if isinstance(input_covariance, Tensor):
            return input_covariance.double().diagonal().clamp(min=0.0).sqrt().tolist()
        # A covariance that depends on x has no single std per axis: the smallest on each axis over
        # a fixed Sobol sample of the box, so the floor stays below the noise wherever it was seen.
        points = torch.quasirandom.SobolEngine(self.dim).draw(_FLOOR_POINTS, dtype=torch.float64)
        covariance = torch.as_tensor(input_covariance(points), dtype=torch.float64)
        if covariance.shape != (_FLOOR_POINTS, self.dim, self.dim):
            raise ValueError(f"input_covariance(X: n x {self.dim}) must return n x {self.dim} x {self.dim}, "
                             f"got {tuple(covariance.shape)}")
        return covariance.diagonal(dim1=-2, dim2=-1).clamp(min=0.0).sqrt().min(dim=0).values.tolist()

    def _current_model(self) -> GP:
        if self.model is None or self.model.train_X.shape[0] != len(self._X):
            self._refit(self.num_evaluations)
        return self.model

    def _unscented_outcome(self, X_unit: Tensor) -> Tensor:
        with torch.no_grad():
            return UnscentedOutcome(self.model, self.incumbent_transform)(X_unit.unsqueeze(-2))

    def _observed_outcomes(self) -> Tensor:
        """The UO at every observed point, computed once per model: the incumbent, its logged
        value and ``result()`` share one batch (``_refit`` and ``_restore_model`` drop it)."""
        if self._outcomes is None or self._outcomes.shape[0] != len(self._X):
            self._outcomes = self._unscented_outcome(torch.stack(self._X))
        return self._outcomes

    def _incumbent_index(self) -> int:
        if self.config.incumbent == "best" or self.model is None:
            return int(torch.tensor(self._Y).argmax())
        return int(self._observed_outcomes().argmax())

    def _incumbent_unit(self) -> Tensor:
        """The answer in the unit cube: an observed point, or for "continuous" the box's argmax of UO."""
        index = self._incumbent_index()
        if self.config.incumbent != "continuous" or self.model is None:
            return self._X[index]
        key = (len(self._X), self._fits)
        if self._continuous is None or self._continuous[:2] != key:
            self._continuous = (*key, self._continuous_argmax(self._X[index]))
        return self._continuous[2]

    def _continuous_argmax(self, observed: Tensor) -> Tensor:
        """The unscented outcome's argmax over the unit cube near the data: L-BFGS-B from the
        ``num_restarts`` observed points with the highest outcome (a start from anywhere else
        follows the directions a fit found flat, to answers the data do not support)."""
        X = torch.stack(self._X)
        values = self._observed_outcomes()
        starts = X[values.topk(min(self.config.num_restarts, X.shape[0])).indices]
        x_unit, value = polish(UnscentedOutcome(self.model, self.incumbent_transform), starts, self._unit_box)
        return x_unit.detach() if float(value) > float(values.max()) else observed

    def _restore_model(self, raw_lengthscales: List[List[float]]) -> None:
        """Rebuild the GP with the last logged hyperparameter samples (every fit logs them)."""
        self._fits += 1
        self.model = self._new_model(torch.stack(self._X), torch.tensor(self._Y, dtype=torch.float64))
        self._outcomes = None
        raw = torch.tensor(raw_lengthscales, dtype=torch.float64)
        self.model.kernel.lengthscale = raw.exp()  # sets m
        with torch.no_grad():
            self.model.kernel.raw_lengthscale.copy_(raw)

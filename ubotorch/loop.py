"""The (unscented) Bayesian optimisation loop: ask / tell, run, JSON-lines log and exact resume.

The loop works in the unit cube [0, 1]^d whatever the user's bounds; the input noise is
isotropic N(0, sigma_x^2 I) in those normalised units, as in the paper. Every ``tell`` appends
one JSON line (flushed), and every random choice is seeded by (seed, evaluation index), so
``BayesianOptimizer.resume(log_path)`` continues a killed run with exactly the proposals an
uninterrupted run would have made.
"""
from __future__ import annotations

import json
import math
import os
import time
from dataclasses import dataclass, field
from typing import Any, Callable, Dict, List, Optional, Union

import torch
from torch import Tensor, nn

from .acquisition import UnscentedOutcome, build_acquisition, get_acquisition
from .design import latin_hypercube, sobol
from .models import GP, Matern52Kernel, RBFKernel, fit_map, sample_hyperparameters
from .optim import check_bounds, optimize_acquisition
from .unscented import UnscentedTransform

__all__ = ["BayesianOptimizer", "Result"]

_KERNELS = {"matern52": Matern52Kernel, "rbf": RBFKernel}
_FORMAT_VERSION = 1


@dataclass
class Result:
    """Outcome of a run.

    Attributes:
        x_best: d, the incumbent (user units): argmax of the unscented outcome over the observed
            points, or the best observation, as the optimiser's ``incumbent`` rule says.
        X: n x d evaluated points that entered the model (user units).
        Y: n their values.
        history: one dict per evaluation (failures included): index, phase ("init", "bo", or
            "explore" for a space-filling point while the data hold no information), x, y,
            failed, error, incumbent, incumbent_uo, best_observed, fit_seconds, acq_seconds,
            lengthscales.
    """

    x_best: Tensor
    X: Tensor
    Y: Tensor
    history: List[Dict[str, Any]] = field(default_factory=list)

    @property
    def failures(self) -> List[Dict[str, Any]]:
        """The history entries of failed evaluations."""
        return [h for h in self.history if h["failed"]]


def _seed_for(seed: int, index: int, stream: int) -> int:
    """A distinct, reproducible seed per (run seed, evaluation index, random stream)."""
    return (int(seed) * 1_000_003 + int(index) * 7_919 + stream) % (2**63 - 1)


class BayesianOptimizer:
    """Bayesian optimisation with unscented acquisitions and the unscented-outcome incumbent.

    Args:
        bounds: 2 x d box of the search space (user units).
        acquisition: a registry name ("uei", "ei", ...), a class or a factory; built with the
            keyword arguments it declares among model, best_f, transform, maximize, beta.
        input_noise_std: sigma_x of the isotropic input noise, in normalised units (>= 0).
        incumbent: "unscented" (argmax UO over observed points, the paper) or "best".
        hyperparameters: "mcmc" (slice sampling, the paper), "map" or "fixed".
        n_init: number of Latin-hypercube initial points (>= 1).
        seed: seed of every random choice of the run.
        maximize: maximise (True) or minimise the objective.
        noise: GP nugget (relative to the signal variance, as in BayesOpt).
        signal_variance: fixed GP signal variance in the objective's units (the authors'
            ``sigma_s``); None uses the variance of the observations.
        log_path: JSON-lines log; every ``tell`` appends a line (see ``resume``).
        on_failure: an objective that raises or returns a non-finite value is recorded as a
            failure and then "raise" re-raises, "skip" leaves the point out of the model, and a
            float enters the model as that point's value.
        num_samples: hyperparameter samples m for "mcmc".
        burn_in: slice-sampling burn-in at every refit (the chain continues between refits).
        kernel: "matern52" or "rbf".
        kappa: unscented-transform kappa (None: 3 - d).
        beta: UCB exploration weight (for "ucb", "uucb").
        num_restarts, raw_samples: acquisition optimiser settings.
    """

    def __init__(
        self,
        bounds: Tensor,
        acquisition: Union[str, Callable[..., nn.Module]] = "uei",
        input_noise_std: float = 0.01,
        incumbent: str = "unscented",
        hyperparameters: str = "mcmc",
        n_init: int = 5,
        seed: int = 0,
        maximize: bool = True,
        noise: float = 1e-6,
        signal_variance: Optional[float] = None,
        log_path: Optional[Union[str, os.PathLike]] = None,
        on_failure: Union[str, float] = "raise",
        num_samples: int = 10,
        burn_in: int = 100,
        kernel: str = "matern52",
        kappa: Optional[float] = None,
        beta: float = 2.0,
        num_restarts: int = 10,
        raw_samples: int = 512,
    ) -> None:
        self.bounds = check_bounds(bounds).double()
        self.dim = self.bounds.shape[1]
        if isinstance(acquisition, str):
            try:
                get_acquisition(acquisition)
            except KeyError as error:
                raise ValueError(f"acquisition: {error.args[0]}") from None
        elif not callable(acquisition):
            raise ValueError(f"acquisition must be a registry name, a class or a factory, got {acquisition!r}")
        if not (isinstance(input_noise_std, (int, float)) and math.isfinite(input_noise_std) and input_noise_std >= 0):
            raise ValueError(f"input_noise_std must be a finite float >= 0, got {input_noise_std!r}")
        if incumbent not in ("unscented", "best"):
            raise ValueError(f"incumbent must be 'unscented' or 'best', got {incumbent!r}")
        if hyperparameters not in ("mcmc", "map", "fixed"):
            raise ValueError(f"hyperparameters must be 'mcmc', 'map' or 'fixed', got {hyperparameters!r}")
        if not isinstance(n_init, int) or n_init < 1:
            raise ValueError(f"n_init must be an int >= 1, got {n_init!r}")
        if not (isinstance(noise, (int, float)) and noise >= 0 and math.isfinite(noise)):
            raise ValueError(f"noise must be a finite float >= 0, got {noise!r}")
        if not (on_failure in ("raise", "skip") or (isinstance(on_failure, (int, float)) and math.isfinite(on_failure))):
            raise ValueError(f"on_failure must be 'raise', 'skip' or a finite float, got {on_failure!r}")
        if signal_variance is not None and not (
            isinstance(signal_variance, (int, float)) and math.isfinite(signal_variance) and signal_variance > 0
        ):
            raise ValueError(f"signal_variance must be None or a finite float > 0, got {signal_variance!r}")
        if kernel not in _KERNELS:
            raise ValueError(f"kernel must be one of {sorted(_KERNELS)}, got {kernel!r}")
        if int(num_samples) < 1 or int(burn_in) < 0:
            raise ValueError(f"num_samples must be >= 1 and burn_in >= 0, got {num_samples}, {burn_in}")

        self.acquisition = acquisition
        self.input_noise_std = float(input_noise_std)
        self.incumbent_rule = incumbent
        self.hyperparameters = hyperparameters
        self.n_init = n_init
        self.seed = int(seed)
        self.maximize = bool(maximize)
        self.noise = float(noise)
        self.signal_variance = None if signal_variance is None else float(signal_variance)
        self.on_failure = on_failure
        self.num_samples = int(num_samples)
        self.burn_in = int(burn_in)
        self.kernel = kernel
        self.kappa = kappa
        self.beta = float(beta)
        self.num_restarts = int(num_restarts)
        self.raw_samples = int(raw_samples)
        # Sigma points stay in the unit cube, as the evaluation protocol's perturbations do.
        unit_box = torch.stack([torch.zeros(self.dim), torch.ones(self.dim)]).double()
        self.transform = UnscentedTransform(self.dim, std=self.input_noise_std, kappa=kappa, bounds=unit_box)

        self._init_design = latin_hypercube(n_init, self.dim, seed=_seed_for(self.seed, 0, 0))
        self._X: List[Tensor] = []  # unit-cube points that entered the model
        self._Y: List[float] = []  # their values, sign flipped when minimising
        self.history: List[Dict[str, Any]] = []
        self.model: Optional[GP] = None
        self._pending_acq_seconds = 0.0
        self._pending_phase = "bo"  # how the point being evaluated was chosen (set by ask)
        self.log_path = None if log_path is None else os.fspath(log_path)
        if self.log_path is not None and not os.path.exists(self.log_path):
            self._write_line({"type": "config", "version": _FORMAT_VERSION, **self._config()})

    # ----------------------------------------------------------------------------------------
    # public API
    @property
    def num_evaluations(self) -> int:
        """Evaluations told so far, failures included."""
        return len(self.history)

    def ask(self) -> Tensor:
        """Next point to evaluate (user units): the LHS design first, then the acquisition's argmax.

        While every value so far is equal or failed, the acquisition has nothing to work with; the
        point is then the one of ``raw_samples`` Sobol candidates farthest from all points tried.

        Returns:
            d tensor.
        """
        index = self.num_evaluations
        start = time.perf_counter()
        self._pending_phase = "bo"
        if index < self.n_init:
            x_unit = self._init_design[index]
        elif not self._Y or max(self._Y) == min(self._Y):
            # Nothing tells where to go: every evaluation failed, or all values are equal (no
            # grasp touched the object). A GP on constant data goes flat and EI drifts to the
            # corners, so look where nothing has been tried yet.
            self._pending_phase = "explore"
            x_unit = self._farthest_candidate(index)
        else:
            model = self._current_model()
            acquisition = build_acquisition(
                self.acquisition,
                model=model,
                best_f=max(self._Y),
                transform=self.transform,
                maximize=True,
                beta=self.beta,
            )
            x_unit, _ = optimize_acquisition(
                acquisition,
                torch.stack([torch.zeros(self.dim), torch.ones(self.dim)]).double(),
                num_restarts=self.num_restarts,
                raw_samples=self.raw_samples,
                seed=_seed_for(self.seed, index, 2),
            )
        self._pending_acq_seconds = time.perf_counter() - start
        return self._to_user(x_unit.detach())

    def _farthest_candidate(self, index: int) -> Tensor:
        """Of ``raw_samples`` scrambled Sobol points, the one farthest from every point tried (d)."""
        candidates = sobol(self.raw_samples, self.dim, seed=_seed_for(self.seed, index, 1))
        tried = torch.tensor([r["x_unit"] for r in self.history], dtype=torch.float64)
        return candidates[torch.cdist(candidates, tried).min(dim=-1).values.argmax()]

    def tell(self, x: Tensor, y: Union[float, Tensor, None], error: Optional[str] = None) -> Dict[str, Any]:
        """Record an evaluation. A missing or non-finite ``y`` is a failure (see ``on_failure``).

        Args:
            x: d point in user units.
            y: its value (float or 0-d tensor); None or NaN marks a failure.
            error: the failure's message, if any.

        Returns:
            The history record appended (also written to the log).

        Raises:
            RuntimeError: for a failure when ``on_failure="raise"`` (after it is recorded).
        """
        record = self._tell(x, y, error)
        if record["failed"] and self.on_failure == "raise":
            raise RuntimeError(f"evaluation {record['index']} at x = {record['x']} failed: {record['error']}")
        return record

    def _tell(self, x: Tensor, y: Union[float, Tensor, None], error: Optional[str]) -> Dict[str, Any]:
        x_unit = self._to_unit(x)
        value = None
        if y is not None:
            y_tensor = torch.as_tensor(y, dtype=torch.float64).detach()
            if y_tensor.numel() != 1:
                raise ValueError(f"y must be a float or a 0-d tensor, got shape {tuple(y_tensor.shape)}")
            value = float(y_tensor.reshape(()))
        failed = value is None or not math.isfinite(value)
        if failed and error is None:
            error = f"objective returned {value!r}"
        if not failed:
            self._add_data(x_unit, value)
        elif self.on_failure not in ("raise", "skip"):
            self._add_data(x_unit, float(self.on_failure))
        return self._record(x_unit, value, failed, error)

    def run(
        self,
        objective: Callable[[Tensor], Union[float, Tensor]],
        n_iter: int,
        progress: bool = True,
        callback: Optional[Callable[["BayesianOptimizer", Dict[str, Any]], None]] = None,
    ) -> Result:
        """Evaluate until n_init + n_iter evaluations exist (so a resumed run finishes the rest).

        Args:
            objective: takes one point (d tensor, user units), returns a float or 0-d tensor.
            n_iter: number of BO iterations after the initial design.
            progress: show a progress bar.
            callback: called as ``callback(optimizer, record)`` after every evaluation.

        Returns:
            The ``Result``.
        """
        from threadpoolctl import threadpool_limits
        from tqdm.auto import tqdm

        if not isinstance(n_iter, int) or n_iter < 0:
            raise ValueError(f"n_iter must be an int >= 0, got {n_iter!r}")
        total = self.n_init + n_iter
        # The loop's matrices are small: a threaded BLAS spends more time waking threads than
        # computing (L-BFGS-B steps ran 8x slower with OpenBLAS threads on a 2-core machine).
        with threadpool_limits(limits=1, user_api="blas"), tqdm(
            total=total, initial=min(self.num_evaluations, total), disable=not progress, desc="BO"
        ) as bar:
            while self.num_evaluations < total:
                x = self.ask()
                try:
                    y, error, cause = objective(x), None, None
                except Exception as exc:  # a failed evaluation is recorded, never lost
                    y, error, cause = None, f"{type(exc).__name__}: {exc}", exc
                record = self._tell(x, y, error)
                if record["failed"] and self.on_failure == "raise":
                    raise RuntimeError(f"evaluation {record['index']} at x = {record['x']} failed: {error}") from cause
                bar.update(1)
                if record["incumbent_uo"] is not None:
                    bar.set_postfix(best=f"{record['best_observed']:.4g}", uo=f"{record['incumbent_uo']:.4g}")
                if callback is not None:
                    callback(self, record)
        return self.result()

    def incumbent(self) -> Tensor:
        """The current answer (user units): argmax UO over observed points, or the best observation."""
        if not self._Y:
            raise RuntimeError("no successful evaluation yet: the incumbent is undefined")
        return self._to_user(self._X[self._incumbent_index()])

    def result(self) -> Result:
        """The run's ``Result`` so far."""
        X = torch.stack([self._to_user(x) for x in self._X]) if self._X else torch.zeros(0, self.dim)
        Y = torch.tensor(self._Y, dtype=torch.float64) * (1.0 if self.maximize else -1.0)
        x_best = self.incumbent() if self._Y else torch.full((self.dim,), float("nan"))
        return Result(x_best=x_best, X=X, Y=Y, history=list(self.history))

    @classmethod
    def resume(
        cls, log_path: Union[str, os.PathLike], acquisition: Optional[Callable[..., nn.Module]] = None
    ) -> "BayesianOptimizer":
        """Rebuild an optimiser from its JSON-lines log, ready to continue where it stopped.

        A last line cut short by a kill is dropped (that evaluation is redone, with the same
        proposal). The model is restored from the logged hyperparameter samples, so the next
        proposals equal those of an uninterrupted run with the same seed.

        Args:
            log_path: the log written by a previous optimiser.
            acquisition: the class or factory, required when the run used one (not a name).
        """
        log_path = os.fspath(log_path)
        if not os.path.exists(log_path):
            raise FileNotFoundError(f"log_path {log_path!r} does not exist")
        with open(log_path, "r", encoding="utf-8") as handle:
            raw = handle.read()
        complete = raw.split("\n")[:-1]  # the text after the last newline is empty or torn
        entries = [json.loads(line) for line in complete if line.strip()]
        if len(raw) and not raw.endswith("\n"):  # a torn last line: cut it off the file
            with open(log_path, "w", encoding="utf-8") as handle:
                handle.write("".join(line + "\n" for line in complete))
        if not entries or entries[0].get("type") != "config":
            raise ValueError(f"log_path {log_path!r} does not start with a config line")
        config = {k: v for k, v in entries[0].items() if k not in ("type", "version")}
        if config.pop("acquisition_is_name"):
            acquisition = acquisition or config["acquisition"]
        elif acquisition is None:
            raise ValueError(
                f"the run in {log_path!r} used a custom acquisition ({config['acquisition']}); pass it as acquisition="
            )
        config["acquisition"] = acquisition
        config["bounds"] = torch.tensor(config["bounds"], dtype=torch.float64)
        optimizer = cls(log_path=log_path, **config)
        for entry in entries[1:]:
            optimizer._replay(entry)
        fitted = [e for e in entries[1:] if e.get("raw_lengthscales") is not None]
        if fitted:
            optimizer._restore_model(fitted[-1]["raw_lengthscales"])
        return optimizer

    # ----------------------------------------------------------------------------------------
    # internals
    def _config(self) -> Dict[str, Any]:
        is_name = isinstance(self.acquisition, str)
        name = self.acquisition if is_name else f"{self.acquisition.__module__}.{getattr(self.acquisition, '__qualname__', repr(self.acquisition))}"
        return {
            "bounds": self.bounds.tolist(),
            "acquisition": name,
            "acquisition_is_name": is_name,
            "input_noise_std": self.input_noise_std,
            "incumbent": self.incumbent_rule,
            "hyperparameters": self.hyperparameters,
            "n_init": self.n_init,
            "seed": self.seed,
            "maximize": self.maximize,
            "noise": self.noise,
            "signal_variance": self.signal_variance,
            "on_failure": self.on_failure,
            "num_samples": self.num_samples,
            "burn_in": self.burn_in,
            "kernel": self.kernel,
            "kappa": self.kappa,
            "beta": self.beta,
            "num_restarts": self.num_restarts,
            "raw_samples": self.raw_samples,
        }

    def _to_unit(self, x: Tensor) -> Tensor:
        x = torch.as_tensor(x, dtype=torch.float64)
        if x.shape != (self.dim,):
            raise ValueError(f"x must have shape ({self.dim},), got {tuple(x.shape)}")
        if not torch.isfinite(x).all():
            raise ValueError(f"x must be finite, got {x.tolist()}")
        unit = (x - self.bounds[0]) / (self.bounds[1] - self.bounds[0])
        if ((unit < -1e-9) | (unit > 1 + 1e-9)).any():
            raise ValueError(f"x = {x.tolist()} lies outside bounds {self.bounds.tolist()}")
        return unit.clamp(0.0, 1.0)

    def _to_user(self, x_unit: Tensor) -> Tensor:
        return self.bounds[0] + x_unit * (self.bounds[1] - self.bounds[0])

    def _add_data(self, x_unit: Tensor, value: float) -> None:
        self._X.append(x_unit)
        self._Y.append(value if self.maximize else -value)

    def _record(self, x_unit: Tensor, value: Optional[float], failed: bool, error: Optional[str]) -> Dict[str, Any]:
        index = self.num_evaluations
        # The model is fitted from the end of the initial design on, whenever the data changed.
        data_changed = not (failed and self.on_failure == "skip")
        fit_seconds = self._refit(index) if (index + 1 >= self.n_init and self._Y and data_changed) else 0.0
        sign = 1.0 if self.maximize else -1.0
        incumbent, incumbent_uo = None, None
        if self._Y:
            best = self._incumbent_index()
            incumbent = self._to_user(self._X[best]).tolist()
            if self.model is not None:
                incumbent_uo = sign * float(self._unscented_outcome(torch.stack(self._X[best:best + 1]))[0])
        record = {
            "type": "evaluation",
            "index": index,
            "phase": self._pending_phase if index >= self.n_init else "init",
            "x": self._to_user(x_unit).tolist(),
            "x_unit": x_unit.tolist(),
            "y": value if (value is not None and math.isfinite(value)) else None,
            "failed": bool(failed),
            "error": error,
            "incumbent": incumbent,
            "incumbent_uo": incumbent_uo,
            "best_observed": sign * max(self._Y) if self._Y else None,
            "fit_seconds": fit_seconds,
            "acq_seconds": self._pending_acq_seconds,
            "lengthscales": None if self.model is None else self.model.kernel.lengthscale.tolist(),
            # the chain's exact state (log-lengthscales): exp/log round trips are not bit-exact
            "raw_lengthscales": None if self.model is None else self.model.kernel.raw_lengthscale.tolist(),
        }
        self._pending_acq_seconds, self._pending_phase = 0.0, "bo"
        self.history.append(record)
        self._write_line(record)
        return record

    def _refit(self, index: int) -> float:
        """Fit the GP to the current data (continuing the hyperparameter chain). Returns seconds."""
        start = time.perf_counter()
        self._update_model_data()
        if self.hyperparameters == "mcmc":
            sample_hyperparameters(
                self.model, num_samples=self.num_samples, burn_in=self.burn_in, seed=_seed_for(self.seed, index, 3)
            )
        elif self.hyperparameters == "map":
            fit_map(self.model, seed=_seed_for(self.seed, index, 3))
        return time.perf_counter() - start

    def _update_model_data(self) -> None:
        X, Y = torch.stack(self._X), torch.tensor(self._Y, dtype=torch.float64)
        if self.model is None:
            self.model = self._new_model(X, Y)
        else:
            self.model.set_train_data(X, Y)

    def _new_model(self, X: Tensor, Y: Tensor) -> GP:
        return GP(X, Y, noise=self.noise, kernel=_KERNELS[self.kernel](self.dim), signal_variance=self.signal_variance)

    def _current_model(self) -> GP:
        if self.model is None or self.model.train_X.shape[0] != len(self._X):
            self._refit(self.num_evaluations)
        return self.model

    def _unscented_outcome(self, X_unit: Tensor) -> Tensor:
        with torch.no_grad():
            return UnscentedOutcome(self.model, self.transform)(X_unit.unsqueeze(-2))

    def _incumbent_index(self) -> int:
        if self.incumbent_rule == "best" or self.model is None:
            return int(torch.tensor(self._Y).argmax())
        return int(self._unscented_outcome(torch.stack(self._X)).argmax())

    def _replay(self, entry: Dict[str, Any]) -> None:
        """Re-apply one logged evaluation without re-fitting."""
        x_unit = torch.tensor(entry["x_unit"], dtype=torch.float64)
        if not entry["failed"]:
            self._add_data(x_unit, entry["y"])
        elif self.on_failure not in ("raise", "skip"):
            self._add_data(x_unit, float(self.on_failure))
        self.history.append(entry)

    def _restore_model(self, raw_lengthscales: List[List[float]]) -> None:
        """Rebuild the GP with the last logged hyperparameter samples (every fit logs them)."""
        self.model = self._new_model(torch.stack(self._X), torch.tensor(self._Y, dtype=torch.float64))
        raw = torch.tensor(raw_lengthscales, dtype=torch.float64)
        self.model.kernel.lengthscale = raw.exp()  # sets m
        with torch.no_grad():
            self.model.kernel.raw_lengthscale.copy_(raw)

    def _write_line(self, entry: Dict[str, Any]) -> None:
        if self.log_path is None:
            return
        with open(self.log_path, "a", encoding="utf-8") as handle:
            handle.write(json.dumps(entry) + "\n")
            handle.flush()

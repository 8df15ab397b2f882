"""BoTorch's risk-averse BO under input noise, as its tutorial runs it, behind the runner's loop interface.

One iteration (the tutorial "Risk averse Bayesian optimization with input perturbations"):
a ``SingleTaskGP`` (``Standardize``) with the input transform ``InputPerturbation`` (n_w scaled
Sobol-normal perturbations, drawn once per run; perturbed points leaving the unit cube follow
``config.boundary``: reset, clamped as BoTorch does, or left beyond),
fitted by ``fit_gpytorch_mll`` (MAP) on all data (``config.hyperparameters = "mcmc"``: BoTorch's
fully Bayesian ``FullyBayesianSingleTaskGP`` instead, its Matern prior sampled by NUTS with the
settings of BoTorch's SAASBO tutorial, 256 warm-up steps, 128 samples, every 16th kept, and the
acquisition averaged over the 8 models), then ``optimize_acqf`` of
``qNoisyExpectedImprovement`` with the risk measure ``Expectation(n_w)`` or ``VaR(alpha, n_w)``
as its objective (128 Sobol samples, ``prune_baseline=True``; for memory, the raw candidates
scored and the restarts differentiated one at a time, ``BatchwiseAcquisition``: the same values,
the same gradients to rounding). For speed the GPs are ``ubotorch.botorch``'s lazy-covariance
twins of BoTorch's (``LazySingleTaskGP``, ``LazyFullyBayesianSingleTaskGP``, ``ScalarStandardize``,
``lazy_kernels``): the same posterior, to rounding, without evaluating the whole joint kernel
at every candidate. The answer after every evaluation is the evaluated point with the best risk measure of the posterior mean, rho(mu(x + w_1..n_w))
(fully Bayesian: of the mean over the sampled models).

:class:`BoTorchRobustLoop` implements the loop protocol of ``BayesianOptimizer``
(``ubotorch.loop.protocol.Loop``: ask / tell, ``run``, the failure policy, the exploration while
every value is equal, the JSON-lines log of ``EvaluationRecord``s and ``resume``). The initial
design is ubotorch's (the same Latin hypercube for the same seed), and every
random choice is seeded by (seed, evaluation, stream), so a resumed run continues with the
proposals of an uninterrupted one, up to rounding: BoTorch's fit and optimiser are not bit for
bit the same across process histories (ubotorch's own loop is), and where qNEI has several
optima a rounding difference can pick another.
"""
from __future__ import annotations

import os
import time
import warnings
from typing import Any, Optional, Union

import torch
from torch import Tensor

from ubotorch.loop.config import LoopConfig
from ubotorch.loop.protocol import Loop
from ubotorch.loop.records import EvaluationRecord, JsonLines
from ubotorch.loop.result import Result
from ubotorch.loop.seeding import Stream, stream_seed

__all__ = ["BoTorchRobustLoop", "GRADIENT_BATCH_LIMIT", "INIT_BATCH_LIMIT", "NUTS_SETTINGS", "make_optimizer"]

#: Raw candidates qNEI is evaluated on at once when ``optimize_acqf`` picks its starts. gpytorch
#: evaluates the kernel over the perturbed baseline and candidates jointly, so memory grows with
#: their number squared: proposing the 4-D peak's 79th evaluation (n_w = 32, 8 sampled models,
#: 61-66 of 78 points kept in the baseline) 4 at a time peaked at 5.6 GB in use, 1 at a time at
#: 2.3 GB, in the same time per candidate; the values equal those at once to rounding.
INIT_BATCH_LIMIT = 1
#: Restarts differentiated at once while L-BFGS-B runs (``BatchwiseAcquisition``): 0.15 GB for 1
#: against 4.5 GB for all 10 there; the gradients equal the joint ones to rounding (1e-12).
GRADIENT_BATCH_LIMIT = 1
#: NUTS of the fully Bayesian GP (BoTorch's SAASBO tutorial): warm-up steps, samples, thinning.
NUTS_SETTINGS = {"warmup_steps": 256, "num_samples": 128, "thinning": 16}


class BoTorchRobustLoop(Loop):
    """InputPerturbation + qNEI on a risk measure, one point per iteration (the ``Loop`` protocol).

    Args:
        bounds: 2 x d box (user units).
        config: the shared options (n_init, seed, input_noise_std, noise, on_failure, maximize,
            num_restarts, raw_samples, hyperparameters: ``"map"`` or ``"mcmc"``).
        n_w: perturbations per point (an int, or ``"2d+1"``).
        risk: ``"expectation"`` or ``"var"``.
        alpha: the VaR level (``risk="var"``).
        log_path: JSON-lines log (a config line, then one record per evaluation).
        mc_samples: Sobol samples of qNEI.
    """

    def __init__(self, bounds: Tensor, config: LoopConfig, n_w: Union[int, str] = 32, risk: str = "expectation",
                 alpha: float = 0.8, log_path: Optional[Union[str, os.PathLike]] = None, mc_samples: int = 128) -> None:
        from botorch.utils.sampling import draw_sobol_normal_samples

        if not config.maximize:
            raise ValueError("config.maximize must be True (the risk measures assume maximisation)")
        if risk not in ("expectation", "var"):
            raise ValueError(f"risk must be 'expectation' or 'var', got {risk!r}")
        if config.hyperparameters not in ("map", "mcmc"):
            raise ValueError(f"config.hyperparameters must be 'map' or 'mcmc', got {config.hyperparameters!r}")
        self.bounds = torch.as_tensor(bounds, dtype=torch.float64)
        self.config, self.risk, self.alpha, self.mc_samples = config, risk, float(alpha), int(mc_samples)
        self.dim = self.bounds.shape[1]
        self.n_w = 2 * self.dim + 1 if n_w == "2d+1" else int(n_w)
        self._unit = torch.stack([torch.zeros(self.dim), torch.ones(self.dim)]).double()
        std = config.input_noise_std  # a float, or one per axis
        std = std if isinstance(std, float) else torch.tensor(std, dtype=torch.float64)
        self.perturbations = std * draw_sobol_normal_samples(
            self.dim, self.n_w, seed=stream_seed(config.seed, 0, Stream.ACQUISITION) % (2**31)).double()
        self._model, self._model_size = None, -1
        self._start(config, None if log_path is None else os.fspath(log_path),
                    lambda: {"type": "config", "driver": "botorch", "bounds": self.bounds.tolist(), "n_w": self.n_w,
                             "risk": risk, "alpha": self.alpha, "mc_samples": self.mc_samples, **config.to_dict()})

    @classmethod
    def resume(cls, log_path: Union[str, os.PathLike], config: LoopConfig, **options: Any) -> "BoTorchRobustLoop":
        """Continue from a log written by a loop of the same ``config`` and options."""
        entries = JsonLines(log_path).read(repair=True)
        if not entries or entries[0].get("type") != "config" or entries[0].get("driver") != "botorch":
            raise ValueError(f"log_path {os.fspath(log_path)!r} does not start with a BoTorch config line")
        loop = cls(torch.tensor(entries[0]["bounds"], dtype=torch.float64), config, log_path=log_path, **options)
        loop._replay(entries[1:])
        return loop

    # ---------------------------------------------------------------------------------------
    def _propose(self, index: int) -> Tensor:
        """qNEI's argmax (unit cube, d)."""
        from botorch.acquisition import qNoisyExpectedImprovement
        from botorch.optim import optimize_acqf
        from botorch.sampling import SobolQMCNormalSampler

        from ubotorch.botorch import lazy_kernels

        model = self._fitted(index)
        X = torch.stack(self._X)
        sampler = SobolQMCNormalSampler(torch.Size([self.mc_samples]), seed=stream_seed(self.config.seed, index,
                                                                                        Stream.ACQUISITION) % (2**31))
        with warnings.catch_warnings(), lazy_kernels():
            warnings.simplefilter("ignore")
            acquisition = qNoisyExpectedImprovement(model, X, sampler=sampler, objective=self._risk_measure(),
                                                    prune_baseline=True)
            torch.manual_seed(stream_seed(self.config.seed, index, Stream.ACQUISITION) % (2**63))
            # The raw candidates and the restarts in chunks: evaluated at once, qNEI's joint
            # posterior over the n_w perturbations of the baseline and of 512 candidates took
            # 16 GB at n = 45; the restarts' gradients held 4.5 GB at n = 31 (see the limits).
            candidate, _ = optimize_acqf(acquisition, self._unit, q=1, num_restarts=self.config.num_restarts,
                                         raw_samples=self.config.raw_samples,
                                         options={"init_batch_limit": INIT_BATCH_LIMIT},
                                         gen_candidates=_gen_candidates_batchwise)
        return candidate.detach().reshape(-1).clamp(0.0, 1.0)

    def _told(self, index: int, x_unit: Tensor, value: Optional[float], failed: bool,
              error: Optional[str]) -> EvaluationRecord:
        fit_start = time.perf_counter()
        incumbent, incumbent_uo, lengthscales = None, None, None
        if self._Y:
            best = int(torch.tensor(self._Y).argmax())
            if index + 1 >= self.config.n_init and max(self._Y) > min(self._Y):
                model = self._fitted(index + 1)
                rho = self._answer_values(model)
                best, incumbent_uo = int(rho.argmax()), float(rho.max())
                lengthscales = model.covar_module.lengthscale.detach().reshape(-1, self.dim).tolist()
            incumbent = self._to_user(self._X[best]).tolist()
        return EvaluationRecord(
            index=index, phase=self._phase(index), x=self._to_user(x_unit).tolist(), x_unit=x_unit.tolist(),
            y=None if failed else value, failed=bool(failed), error=error, incumbent=incumbent,
            incumbent_uo=incumbent_uo, best_observed=max(self._Y) if self._Y else None,
            fit_seconds=time.perf_counter() - fit_start, acq_seconds=self._pending_acq_seconds,
            lengthscales=lengthscales, raw_lengthscales=None)

    def result(self) -> Result:
        """The run's ``Result`` (the answer: the last record's incumbent)."""
        X = torch.stack([self._to_user(x) for x in self._X]) if self._X else torch.zeros(0, self.dim)
        Y = torch.tensor(self._Y, dtype=torch.float64)
        last = next((r.incumbent for r in reversed(self.history) if r.incumbent is not None), None)
        x_best = torch.full((self.dim,), float("nan")) if last is None else torch.tensor(last, dtype=torch.float64)
        index = -1 if last is None else int(torch.cdist(x_best.unsqueeze(0), X).argmin())
        return Result(x_best, X, Y, list(self.history), index, None)

    # ---------------------------------------------------------------------------------------
    def _risk_measure(self):
        from botorch.acquisition.risk_measures import VaR, Expectation

        return Expectation(n_w=self.n_w) if self.risk == "expectation" else VaR(alpha=self.alpha, n_w=self.n_w)

    def _fitted(self, size: int):
        """The GP on the first ``size`` evaluations' data (fitted once per data set)."""
        from ubotorch.botorch import LazyFullyBayesianSingleTaskGP, LazySingleTaskGP, ScalarStandardize
        from ubotorch.botorch.boundary_perturbation import BoundaryInputPerturbation

        if self._model is not None and self._model_size == len(self._X):
            return self._model
        X, Y = torch.stack(self._X), torch.tensor(self._Y, dtype=torch.float64).unsqueeze(-1)
        seed = stream_seed(self.config.seed, size - 1, Stream.HYPERPARAMETERS)
        perturbation = BoundaryInputPerturbation(self.perturbations, bounds=self._unit, boundary=self.config.boundary)
        transforms = dict(input_transform=perturbation,
                          outcome_transform=ScalarStandardize(m=1))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            torch.manual_seed(seed % (2**63))
            if self.config.hyperparameters == "mcmc":
                from botorch.fit import fit_fully_bayesian_model_nuts

                model = LazyFullyBayesianSingleTaskGP(X, Y, **transforms)
                fit_fully_bayesian_model_nuts(model, **NUTS_SETTINGS, disable_progbar=True, seed=seed % (2**31))
            else:
                from botorch.fit import fit_gpytorch_mll
                from gpytorch.mlls import ExactMarginalLogLikelihood

                model = LazySingleTaskGP(X, Y, **transforms)
                fit_gpytorch_mll(ExactMarginalLogLikelihood(model.likelihood, model))
        self._model, self._model_size = model, len(self._X)
        # The first posterior builds the model's prediction caches; build them the same way
        # whether the model serves an answer first (a live run) or a proposal (a resumed one).
        self._answer_values(model)
        return model

    def _answer_values(self, model) -> Tensor:
        """rho(mu(x_i + w_1..n_w)) at every evaluated point: n."""
        from ubotorch.botorch import lazy_kernels

        with torch.no_grad(), lazy_kernels():
            posterior = model.posterior(torch.stack(self._X))
            mean = getattr(posterior, "mixture_mean", posterior.mean)  # (n n_w) x 1, over the sampled models
            return self._risk_measure()(mean.unsqueeze(0)).reshape(-1)


def _gen_candidates_batchwise(initial_conditions: Tensor, acquisition_function, **kwargs: Any):
    """BoTorch's ``gen_candidates_scipy`` on the acquisition differentiated ``GRADIENT_BATCH_LIMIT`` restarts at a time."""
    from botorch.generation.gen import gen_candidates_scipy

    from ubotorch.botorch import BatchwiseAcquisition

    return gen_candidates_scipy(initial_conditions, BatchwiseAcquisition(acquisition_function, GRADIENT_BATCH_LIMIT),
                                **kwargs)


def make_optimizer(spec, problem, log, **options: Any) -> BoTorchRobustLoop:
    """The runner's builder for a BoTorch method: new, or resumed from its log.

    Args:
        spec: the run's ``RunSpec`` (its loop gives the shared options).
        problem: the ``Problem`` (its bounds).
        log: the run's loop log (``JsonLines``).
        **options: the method's options (``Method.options``: n_w, risk, alpha).
    """
    if problem.input_covariance is not None:
        raise ValueError(f"{spec.method} takes the isotropic input_noise_std only, not a problem's input_covariance")
    if log.exists():
        return BoTorchRobustLoop.resume(log.path, spec.loop, **options)
    log.path.unlink(missing_ok=True)
    return BoTorchRobustLoop(problem.bounds, spec.loop, log_path=log.path, **options)

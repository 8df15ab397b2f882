"""One BO iteration, ubotorch against BoTorch, on the same data, interleaved in one process.

Each contender is run as its own library's loop runs it:

- ubotorch (``BayesianOptimizer``, UBO: unscented EI, unscented-outcome incumbent): one
  iteration is ``ask`` (Sobol raw samples, the best starts, batched L-BFGS-B) and ``tell`` (add
  the point, refit, choose the incumbent, log the record). The GP is kept between iterations:
  MAP restarts from the previous estimate (plus random restarts), slice sampling continues its
  chain (10 samples after 20 burn-in sweeps, the library's default, or the authors' 100:
  ``"ubo-mcmc-100"``). ``"ubo-default"`` is ``LoopConfig()`` as a user gets it (the rule by
  dimension, the continuous answer polished at every iteration, the lengthscale floor, slice
  sampling).
- BoTorch: a fresh ``SingleTaskGP`` (``Standardize``) fitted by ``fit_gpytorch_mll`` at every
  iteration, then ``optimize_acqf``. ``"botorch-logei"`` is plain ``LogExpectedImprovement``;
  ``"botorch-ip-<n_w>"`` is BoTorch's risk-averse tutorial: ``InputPerturbation`` with n_w
  scaled Sobol-normal perturbations (drawn once), ``qNoisyExpectedImprovement`` with
  ``Expectation(n_w)`` and 128 QMC samples, ``prune_baseline=True``.

All use the same restarts and raw samples, start from the same n points and add one point per
iteration; the contenders take turns, so a change of machine load hits them alike.
"""
from __future__ import annotations

import dataclasses
import math
import statistics
import warnings
from typing import Callable, Dict, List, Sequence

import torch
from torch import Tensor

from .timing import seconds_of

__all__ = ["IterationSettings", "METHODS", "objective", "make_loop", "ratio", "time_iterations"]

#: The contenders, in the order of the tables.
METHODS = ("ubo-map", "ubo-mcmc", "ubo-mcmc-100", "ubo-default", "botorch-logei", "botorch-ip-2d+1", "botorch-ip-32")


@dataclasses.dataclass(frozen=True)
class IterationSettings:
    """What every contender shares.

    Attributes:
        num_restarts: L-BFGS-B starts of the acquisition optimiser.
        raw_samples: quasi-random candidates the starts are picked from.
        input_noise_std: sigma_x of the input noise (unit cube).
        mc_samples: QMC samples of BoTorch's qNEI.
        num_samples: ubotorch's slice-sampled hyperparameter samples.
        burn_in: ubotorch's slice-sampling burn-in sweeps per refit ("ubo-mcmc"; the library's
            default); "ubo-mcmc-100" runs the authors' 100.
    """

    num_restarts: int = 10
    raw_samples: int = 512
    input_noise_std: float = 0.05
    mc_samples: int = 128
    num_samples: int = 10
    burn_in: int = 20


def objective(X: Tensor) -> Tensor:
    """A cheap smooth test function on [0, 1]^d (a bump plus ripples): `n x d -> n`."""
    X = torch.as_tensor(X, dtype=torch.float64)
    return -((X - 0.3) ** 2).sum(-1) + 0.1 * torch.cos(8.0 * X).sum(-1)


class _UbotorchLoop:
    """ubotorch's loop, fed the n initial points through ``tell`` (one fit, at the last)."""

    def __init__(self, X: Tensor, hyperparameters: str, settings: IterationSettings, seed: int, preset: str = "ubo"):
        from ubotorch import PRESETS, BayesianOptimizer, LoopConfig

        d = X.shape[-1]
        bounds = torch.stack([torch.zeros(d), torch.ones(d)]).double()
        config = LoopConfig() if preset == "default" else PRESETS[preset]
        self.optimizer = BayesianOptimizer(
            bounds, config, hyperparameters=hyperparameters, n_init=X.shape[0], seed=seed,
            input_noise_std=settings.input_noise_std, num_restarts=settings.num_restarts,
            raw_samples=settings.raw_samples, num_samples=settings.num_samples, burn_in=settings.burn_in)
        for x in X:
            self.optimizer.tell(x, float(objective(x)))

    def iterate(self) -> None:
        x = self.optimizer.ask()
        self.optimizer.tell(x, float(objective(x)))


class _BoTorchLoop:
    """BoTorch's loop: a fresh SingleTaskGP per iteration, LogEI or InputPerturbation + qNEI."""

    def __init__(self, X: Tensor, n_w: int, settings: IterationSettings, seed: int):
        self.X, self.Y = X.clone(), objective(X).unsqueeze(-1)
        self.n_w, self.settings, self.seed, self.iteration = n_w, settings, seed, 0
        d = X.shape[-1]
        self.bounds = torch.stack([torch.zeros(d), torch.ones(d)]).double()
        if n_w:
            from botorch.utils.sampling import draw_sobol_normal_samples

            self.perturbations = settings.input_noise_std * draw_sobol_normal_samples(d, n_w, seed=seed).double()

    def iterate(self) -> None:
        from botorch.acquisition import LogExpectedImprovement, qNoisyExpectedImprovement
        from botorch.acquisition.risk_measures import Expectation
        from botorch.fit import fit_gpytorch_mll
        from botorch.models import SingleTaskGP
        from botorch.models.transforms import Standardize
        from botorch.models.transforms.input import InputPerturbation
        from botorch.optim import optimize_acqf
        from botorch.sampling import SobolQMCNormalSampler
        from gpytorch.mlls import ExactMarginalLogLikelihood

        settings = self.settings
        torch.manual_seed(self.seed + self.iteration)  # BoTorch's fit and raw samples draw from it
        self.iteration += 1
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")  # its numerics notes would repeat at every iteration
            transform = InputPerturbation(self.perturbations, bounds=self.bounds) if self.n_w else None
            model = SingleTaskGP(self.X, self.Y, input_transform=transform, outcome_transform=Standardize(m=1))
            fit_gpytorch_mll(ExactMarginalLogLikelihood(model.likelihood, model))
            if self.n_w:
                sampler = SobolQMCNormalSampler(torch.Size([settings.mc_samples]), seed=self.seed)
                acquisition = qNoisyExpectedImprovement(model, self.X, sampler=sampler,
                                                        objective=Expectation(n_w=self.n_w), prune_baseline=True)
            else:
                acquisition = LogExpectedImprovement(model, best_f=self.Y.max())
            x, _ = optimize_acqf(acquisition, self.bounds, q=1, num_restarts=settings.num_restarts,
                                 raw_samples=settings.raw_samples)
        self.X = torch.cat([self.X, x.detach()])
        self.Y = torch.cat([self.Y, objective(x.detach()).unsqueeze(-1)])


def make_loop(method: str, X: Tensor, settings: IterationSettings, seed: int = 0):
    """The loop of one contender (an object with ``iterate()``), started from the points X.

    Args:
        method: one of :data:`METHODS`.
        X: `n x d` initial points in [0, 1]^d.
        settings: the shared settings.
        seed: seed of the contender's random choices.

    Raises:
        ValueError: for an unknown method.
        ImportError: for a BoTorch method when BoTorch is not installed.
    """
    if method == "ubo-map":
        return _UbotorchLoop(X, "map", settings, seed)
    if method == "ubo-mcmc":
        return _UbotorchLoop(X, "mcmc", settings, seed)
    if method == "ubo-mcmc-100":
        return _UbotorchLoop(X, "mcmc", dataclasses.replace(settings, burn_in=100), seed)
    if method == "ubo-default":
        return _UbotorchLoop(X, "mcmc", settings, seed, preset="default")
    if method == "botorch-logei":
        return _BoTorchLoop(X, 0, settings, seed)
    if method.startswith("botorch-ip-"):
        tail = method[len("botorch-ip-"):]
        n_w = 2 * X.shape[-1] + 1 if tail == "2d+1" else int(tail)
        return _BoTorchLoop(X, n_w, settings, seed)
    raise ValueError(f"unknown method {method!r}; the methods are {list(METHODS)}")


def time_iterations(
    d: int,
    n: int,
    methods: Sequence[str],
    repeats: int,
    settings: IterationSettings = IterationSettings(),
    seed: int = 0,
    log: Callable[[str], None] = lambda message: None,
) -> Dict[str, float]:
    """Median seconds of one iteration of each method at dimension d and n data points.

    Every method starts from the same n scrambled-Sobol points, runs one untimed warm-up
    iteration, then ``repeats`` timed ones, the methods taking turns (so the data grow from
    n + 1 to n + repeats points alike).

    Args:
        d: input dimension.
        n: number of data points at the start.
        methods: names from :data:`METHODS`.
        repeats: timed iterations per method (the median is returned).
        settings: shared settings.
        seed: seed of the initial points and of the contenders.
        log: called with a line per method as it is set up.

    Returns:
        method -> median seconds per iteration.
    """
    from ubotorch import sobol

    if int(repeats) < 1:
        raise ValueError(f"repeats must be >= 1, got {repeats!r}")
    X = sobol(int(n), int(d), seed=seed)
    loops = {}
    for method in methods:
        log(f"  d = {d}, n = {n}: setting up {method}")
        loops[method] = make_loop(method, X, settings, seed)
        loops[method].iterate()  # warm-up (first-call costs stay out of the median)
    samples: Dict[str, List[float]] = {method: [] for method in methods}
    for _ in range(int(repeats)):
        for method, loop in loops.items():
            samples[method].append(seconds_of(loop.iterate))
    return {method: statistics.median(values) for method, values in samples.items()}


def ratio(numerator: float, denominator: float) -> float:
    """numerator / denominator, NaN when either is missing or the denominator is 0."""
    if numerator is None or denominator is None or not denominator > 0 or math.isnan(numerator):
        return float("nan")
    return numerator / denominator

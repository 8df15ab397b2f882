"""BoTorch's risk-averse qNEI per candidate: its own GP classes against ubotorch's lazy-covariance twins.

Usage: ``python benchmarks/lazy_qnei.py [--n 20,40,80] [--models 8] [--repeats 3]``. The set-up of
the robust study's n_w = 32 fully Bayesian methods on the 4-D narrow peak (d = 4, n_w = 32, 128
Sobol samples, cached root, 8 sampled models with fixed hyperparameters instead of NUTS), on n
points: for each n it times one qNEI value (no gradient) and one value with its gradient, with
BoTorch's classes and with ``LazyFullyBayesianSingleTaskGP`` + ``ScalarStandardize`` inside
``lazy_kernels()``, in the same process, one thread, and prints the times, the ratio and the
largest relative difference of the values.
"""
from __future__ import annotations

import argparse
import contextlib
import time
import warnings

import torch
from botorch.acquisition import qNoisyExpectedImprovement
from botorch.acquisition.risk_measures import Expectation
from botorch.models.fully_bayesian import FullyBayesianSingleTaskGP
from botorch.models.transforms.input import InputPerturbation
from botorch.models.transforms.outcome import Standardize
from botorch.sampling import SobolQMCNormalSampler

from ubotorch.botorch import LazyFullyBayesianSingleTaskGP, ScalarStandardize, lazy_kernels

D, N_W = 4, 32


def _acquisition(n: int, models: int, lazy: bool):
    generator = torch.Generator().manual_seed(n)
    X = torch.rand(n, D, generator=generator, dtype=torch.float64)
    Y = -((X - 0.5) ** 2).sum(-1, keepdim=True)
    unit = torch.stack([torch.zeros(D), torch.ones(D)]).double()
    perturbations = 0.05 * torch.randn(N_W, D, generator=generator, dtype=torch.float64)
    cls, standardize = (LazyFullyBayesianSingleTaskGP, ScalarStandardize) if lazy else (FullyBayesianSingleTaskGP, Standardize)
    model = cls(X, Y, input_transform=InputPerturbation(perturbations, bounds=unit), outcome_transform=standardize(m=1))
    model.load_mcmc_samples({
        "lengthscale": 0.2 + torch.rand(models, 1, D, generator=generator, dtype=torch.float64),
        "outputscale": torch.ones(models, dtype=torch.float64),
        "noise": torch.full((models, 1), 1e-4, dtype=torch.float64),
        "mean": torch.zeros(models, dtype=torch.float64)})
    model.eval()
    candidates = 0.5 + 0.05 * torch.randn(1 + 2 * 3, 1, 1, D, generator=generator, dtype=torch.float64)
    acquisition = qNoisyExpectedImprovement(model, X, sampler=SobolQMCNormalSampler(torch.Size([128]), seed=1),
                                            objective=Expectation(n_w=N_W), prune_baseline=False)
    return acquisition, candidates


def _time(n: int, models: int, lazy: bool, repeats: int):
    with warnings.catch_warnings(), (lazy_kernels() if lazy else contextlib.nullcontext()):
        warnings.simplefilter("ignore")
        acquisition, candidates = _acquisition(n, models, lazy)
        with torch.no_grad():
            acquisition(candidates[0])  # the prediction caches
            start = time.perf_counter()
            values = torch.cat([acquisition(x) for x in candidates[1:1 + repeats]])
            value_seconds = (time.perf_counter() - start) / repeats
        start = time.perf_counter()
        for x in candidates[1 + repeats:1 + 2 * repeats]:
            x = x.clone().requires_grad_(True)
            acquisition(x).sum().backward()
        gradient_seconds = (time.perf_counter() - start) / repeats
    return values, value_seconds, gradient_seconds


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--n", default="20,40,80", help="comma-separated numbers of points")
    parser.add_argument("--models", type=int, default=8, help="sampled models")
    parser.add_argument("--repeats", type=int, default=3, help="candidates timed per case (at most 3)")
    args = parser.parse_args()
    repeats = min(max(args.repeats, 1), 3)
    torch.set_num_threads(1)
    print(f"d = {D}, n_w = {N_W}, {args.models} models, 128 samples, one thread; seconds per candidate")
    print("| n | value: BoTorch | lazy | ratio | value + gradient: BoTorch | lazy | ratio | max rel. difference |")
    print("|---|---|---|---|---|---|---|---|")
    for n in (int(v) for v in args.n.split(",")):
        stock_values, stock_value, stock_gradient = _time(n, args.models, False, repeats)
        lazy_values, lazy_value, lazy_gradient = _time(n, args.models, True, repeats)
        difference = ((lazy_values - stock_values).abs() / stock_values.abs().clamp_min(1e-300)).max().item()
        print(f"| {n} | {stock_value:.3f} | {lazy_value:.3f} | {stock_value / lazy_value:.1f} | {stock_gradient:.3f} | "
              f"{lazy_gradient:.3f} | {stock_gradient / lazy_gradient:.1f} | {difference:.1e} |", flush=True)


if __name__ == "__main__":
    main()

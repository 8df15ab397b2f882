"""``ubotorch reproduce synthetic``: the paper's RKHS and G-Mix experiments (REFERENCE section 4).

BO (EI, best observation as the answer) against UBO (unscented EI, unscented-outcome answer),
both with slice-sampled GP hyperparameters, 100 paired runs per function; after every iteration
the answer's robustness is measured with 100 Monte Carlo samples of the true function.

Also runnable as ``python -m ubotorch.experiments.synthetic``.
"""
from __future__ import annotations

import argparse
import sys
from typing import Dict, List, Optional, Sequence

from ubotorch.experiments.runner import METHODS, Problem, RunSpec, run_all
from ubotorch.test_functions import RKHS, GaussianMixture

__all__ = ["PROTOCOLS", "make_problem", "make_specs", "configure_parser", "main"]

# REFERENCE section 4 (the paper's protocol) and section 2 (the authors' nugget and fixed signal
# variance sigma_s per function). A fixed sigma_s matters: with the variance of the observations
# instead, the GP's prior spread shrinks as samples pile up on the broad peak, and plain BO stops
# exploring before it finds the narrow one.
PROTOCOLS: Dict[str, Dict[str, float]] = {
    "rkhs": {"n_init": 5, "n_iter": 45, "input_noise_std": 0.01, "noise": 1e-6, "signal_variance": 3.93},
    "gmix": {"n_init": 30, "n_iter": 90, "input_noise_std": 0.1, "noise": 1e-10, "signal_variance": 0.0642},
}
_FUNCTIONS = {"rkhs": (RKHS, "RKHS"), "gmix": (GaussianMixture, "G-Mix")}
# Spelled out, not __name__: under ``python -m`` this module runs as __main__, which workers cannot import.
_FACTORY = "ubotorch.experiments.synthetic:make_problem"


def make_problem(name: str) -> Problem:
    """The synthetic problem ``name`` (``"rkhs"`` or ``"gmix"``): noise-free, so objective = truth."""
    cls, label = _FUNCTIONS[name]
    function = cls()
    return Problem(name=name, bounds=cls.bounds, objective=function, true_objective=function, label=label)


def make_specs(
    functions: Sequence[str],
    runs: int,
    n_init: Optional[int] = None,
    n_iter: Optional[int] = None,
    base_seed: int = 0,
) -> List[RunSpec]:
    """BO and UBO specs for ``runs`` paired runs of each function, the paper's protocol.

    Args:
        functions: names in :data:`PROTOCOLS`.
        runs: runs per function and method.
        n_init: override of the initial design size (smoke tests only).
        n_iter: override of the number of BO iterations (smoke tests only).
        base_seed: draws a different set of runs.

    Returns:
        Specs ordered function by function, run by run, BO before UBO.
    """
    specs = []
    for name in functions:
        protocol = dict(PROTOCOLS[name])
        loop_options = {"signal_variance": protocol.pop("signal_variance")}
        protocol["n_init"] = int(n_init if n_init is not None else protocol["n_init"])
        protocol["n_iter"] = int(n_iter if n_iter is not None else protocol["n_iter"])
        for run in range(runs):
            for method in METHODS:
                specs.append(
                    RunSpec(
                        problem=name,
                        method=method,
                        run=run,
                        factory=_FACTORY,
                        robustness_samples=100,
                        final_robustness_samples=100,
                        hyperparameters="mcmc",
                        base_seed=base_seed,
                        loop_options=loop_options,
                        **protocol,
                    )
                )
    return specs


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Options of ``ubotorch reproduce synthetic``."""
    parser.add_argument("--function", choices=[*PROTOCOLS, "all"], default="all", help="which function (default: all)")
    parser.add_argument("--runs", type=int, default=100, help="paired runs per function (default: 100)")
    parser.add_argument("--workers", type=int, default=2, help="local worker processes (default: 2)")
    parser.add_argument("--out", default="results/synthetic", help="output folder (default: results/synthetic)")
    parser.add_argument("--init", type=int, default=None, help="override the initial design size (smoke tests)")
    parser.add_argument("--iters", type=int, default=None, help="override the number of BO iterations (smoke tests)")
    parser.add_argument("--seed", type=int, default=0, help="base seed of the set of runs (default: 0)")
    parser.add_argument("--ray", default=None, metavar="ADDRESS", help="run on a Ray cluster (needs ubotorch[ray])")
    parser.add_argument("--no-report", action="store_true", help="skip the table and figures at the end")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")


def main(args: argparse.Namespace) -> int:
    """Run (or resume) the synthetic experiments, then write the report; 1 if any run failed."""
    functions = list(PROTOCOLS) if args.function == "all" else [args.function]
    if args.runs < 1:
        raise SystemExit("--runs must be >= 1")
    specs = make_specs(functions, args.runs, n_init=args.init, n_iter=args.iters, base_seed=args.seed)
    outcomes = run_all(specs, args.out, workers=args.workers, ray_address=args.ray, progress=not args.quiet)
    failed = [s.stem for s, o in zip(specs, outcomes) if o["status"] == "failed"]
    if failed:
        print(f"{len(failed)} run(s) failed (see their run files; rerun to resume): {', '.join(failed)}")
    if not args.no_report:
        from ubotorch.experiments.report import figure_functions, make_report

        make_report(args.out)
        figure_functions(args.out)
        print(f"report written to {args.out}/table.md")
    return 1 if failed else 0


if __name__ == "__main__":
    _parser = argparse.ArgumentParser(
        prog="python -m ubotorch.experiments.synthetic", description="Reproduce the RKHS / G-Mix results (BO vs UBO)."
    )
    configure_parser(_parser)
    sys.exit(main(_parser.parse_args()))

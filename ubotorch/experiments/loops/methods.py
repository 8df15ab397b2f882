"""The methods a run can name, beyond the core presets: the robust study's table.

A run's ``method`` is a key of ``ubotorch.loop.config.PRESETS`` (run by ``BayesianOptimizer``) or of
:data:`METHODS` here: a ``LoopConfig`` preset for ubotorch's loop with the integration rules and
hyperparameter treatment of the study, or a BoTorch method, run by the driver of
``ubotorch.experiments.loops.botorch_loop`` (which reads from the preset only what it shares: the
initial design size, seed, input noise, nugget and failure policy). Everything is named once, here:
the runner calls :func:`method_driver`, the spec :func:`method_preset`.
"""
from __future__ import annotations

import dataclasses
import functools
import importlib.util
from typing import Any, Callable, Dict, List, Optional, Tuple

from ubotorch.loop.config import PRESETS, LoopConfig

__all__ = ["METHODS", "Method", "method_driver", "method_names", "method_preset", "missing_requirements"]


@dataclasses.dataclass(frozen=True)
class Method:
    """One method of the table.

    Attributes:
        label: display name.
        preset: the loop options (ubotorch's loop), or the shared ones (BoTorch's driver).
        driver: ``"ubotorch"`` or ``"botorch"``.
        options: the driver's own options (BoTorch: ``n_w`` (int or ``"2d+1"``), ``risk``
            (``"expectation"`` or ``"var"``), ``alpha``).
        requires: the optional packages (import names) the method runs on.
        extra: the ``ubotorch[...]`` extra that installs them.
    """

    label: str
    preset: LoopConfig
    driver: str = "ubotorch"
    options: Dict[str, Any] = dataclasses.field(default_factory=dict)
    requires: Tuple[str, ...] = ()
    extra: Optional[str] = None


def _ubotorch_methods() -> Dict[str, Method]:
    rules = {
        "bo": ("BO (EI, best observation)", PRESETS["bo"]),
        "ubo": ("UBO (UT, kappa = 3 - d)", PRESETS["ubo"]),
        "ubo-sc": ("UBO, spherical cubature", PRESETS["ubo"].replace(rule="cubature")),
        "ubo-gh": ("UBO, Gauss-Hermite 5 per axis", PRESETS["ubo"].replace(rule="gh-5")),
        "ubo-qmc": ("UBO, QMC 32", PRESETS["ubo"].replace(rule="qmc-32")),
        "ubo-incqmc": ("UBO, UT acquisition + QMC 256 incumbent", PRESETS["ubo"].replace(incumbent_rule="qmc-256")),
        "ubo-sc-incqmc": ("UBO, cubature acquisition + QMC 256 incumbent",
                          PRESETS["ubo"].replace(rule="cubature", incumbent_rule="qmc-256")),
        "ubo-auto": ("UBO, the library's rule (UT to d = 3, cubature above)", PRESETS["ubo"].replace(rule="auto")),
        "ubo-auto-cont": ("UBO, the library's rule, continuous answer",
                          PRESETS["ubo"].replace(rule="auto", incumbent="continuous")),
        "ubo-auto-cont-ds": ("UBO, the library's rule, continuous answer, dimension-scaled prior",
                             PRESETS["ubo"].replace(rule="auto", incumbent="continuous",
                                                    lengthscale_prior="dim-scaled")),
        "ubo-auto-floor": ("UBO, the library's rule, lengthscales no shorter than the noise",
                           PRESETS["ubo"].replace(rule="auto", lengthscale_floor="noise")),
        "ubo-auto-cont-floor": ("UBO, the library's rule, continuous answer, lengthscales no shorter than the noise",
                                PRESETS["ubo"].replace(rule="auto", incumbent="continuous",
                                                       lengthscale_floor="noise")),
        "ubo-auto-cont-ds-floor": ("UBO, the library's rule, continuous answer, dimension-scaled prior, "
                                   "lengthscales no shorter than the noise",
                                   PRESETS["ubo"].replace(rule="auto", incumbent="continuous",
                                                          lengthscale_prior="dim-scaled", lengthscale_floor="noise")),
    }
    table = {}
    for name, (label, preset) in rules.items():
        for hyper, text in (("map", "MAP"), ("mcmc", "slice sampling")):
            table[f"{name}-{hyper}"] = Method(f"{label}, {text}", preset.replace(hyperparameters=hyper))
    return table


def _botorch_methods() -> Dict[str, Method]:
    # The tutorial's risk-averse BO: InputPerturbation(n_w) + qNEI on a risk measure, on a MAP fit
    # of SingleTaskGP ("botorch-exp-32") or, "-mcmc", on BoTorch's fully Bayesian GP
    # (FullyBayesianSingleTaskGP, its Matern prior, sampled by NUTS in NumPyro).
    table = {}
    for risk, text in (("exp", "Expectation"), ("var", "VaR 0.8")):
        for n_w in (32, "2d+1"):
            tail = "2d1" if n_w == "2d+1" else str(n_w)
            options = {"n_w": n_w, "risk": "expectation" if risk == "exp" else "var", "alpha": 0.8}
            label = f"BoTorch qNEI, InputPerturbation n_w = {n_w}, {text}"
            table[f"botorch-{risk}-{tail}"] = Method(label, PRESETS["bo"].replace(hyperparameters="map"), "botorch",
                                                     options, requires=("botorch",), extra="botorch")
            table[f"botorch-{risk}-{tail}-mcmc"] = Method(
                f"{label}, fully Bayesian (NUTS)", PRESETS["bo"].replace(hyperparameters="mcmc"), "botorch", options,
                requires=("botorch", "numpyro", "jax"), extra="botorch-mcmc")
    return table


#: The robust study's methods, by name.
METHODS: Dict[str, Method] = {**_ubotorch_methods(), **_botorch_methods()}


def method_names() -> List[str]:
    """Every method a run may name: the core presets and :data:`METHODS`."""
    return sorted({*PRESETS, *METHODS})


def method_preset(name: str) -> LoopConfig:
    """The ``LoopConfig`` a run of method ``name`` starts from (the protocol's options go on top).

    Raises:
        ValueError: ``name`` is not a method.
    """
    if name in PRESETS:
        return PRESETS[name]
    if name in METHODS:
        return METHODS[name].preset
    raise ValueError(f"method must be one of {method_names()}, got {name!r}")


def missing_requirements(name: str) -> Optional[str]:
    """What method ``name`` needs that is not installed, as an install hint (None: nothing)."""
    method = METHODS.get(name)
    if method is None:
        return None
    missing = [package for package in method.requires if importlib.util.find_spec(package) is None]
    if not missing:
        return None
    return f"{name} needs {', '.join(missing)} (pip install 'ubotorch[{method.extra}]')"


def method_driver(name: str) -> Optional[Callable]:
    """The loop builder of a method that ubotorch's loop does not run (None: ``BayesianOptimizer``).

    The builder is called as ``builder(spec, problem, log)`` and returns an object with the
    ``history`` and ``run`` of ``BayesianOptimizer``.
    """
    method = METHODS.get(name)
    if method is None or method.driver == "ubotorch":
        return None
    from .botorch_loop import make_optimizer  # imports BoTorch

    return functools.partial(make_optimizer, **method.options)

"""The loop's options, defined once: a frozen, validated :class:`LoopConfig`, and the paper's presets.

``BayesianOptimizer`` takes a ``LoopConfig`` (or the same options as keywords), its log writes
the config as its first line and ``resume`` reads it back, and the experiment runner builds its
runs from :data:`PRESETS`, so every option is named, defaulted and checked here only.
"""
from __future__ import annotations

import dataclasses
import math
import numbers
from typing import Any, Callable, Dict, Optional, Tuple, Union

from torch import nn

from ..boundary import BOUNDARIES

__all__ = ["KERNELS", "LENGTHSCALE_FLOORS", "LENGTHSCALE_PRIORS", "LoopConfig", "PRESETS"]

#: Kernel names the loop accepts (built by ``ubotorch.models``).
KERNELS = ("matern52", "rbf")
#: Lengthscale priors the loop accepts (``LoopConfig.lengthscale_prior``).
LENGTHSCALE_PRIORS = ("normal", "dim-scaled")
#: Lengthscale floors the loop accepts (``LoopConfig.lengthscale_floor``).
LENGTHSCALE_FLOORS = ("none", "noise")

AcquisitionLike = Union[str, Callable[..., nn.Module]]


def _finite(value: Any) -> bool:
    return isinstance(value, numbers.Real) and not isinstance(value, bool) and math.isfinite(value)


def _whole(value: Any) -> bool:
    return isinstance(value, numbers.Integral) and not isinstance(value, bool)


def _noise_std(value: Any) -> bool:
    if _finite(value):
        return value >= 0
    return (isinstance(value, (list, tuple)) and len(value) >= 1
            and all(_finite(v) and v >= 0 for v in value))


def _rule_name(value: Any) -> bool:
    from ..rules import parse_rule  # imports torch; the names are checked there only

    try:
        parse_rule(value)
    except ValueError:
        return False
    return True


@dataclasses.dataclass(frozen=True)
class LoopConfig:
    """Every option of one (unscented) BO run.

    Attributes:
        acquisition: a registry name ("uei", "ei", ...), a class or a factory; built with the
            keyword arguments it declares among model, best_f, transform, maximize, beta.
        input_noise_std: sigma_x of the input noise in normalised units (a fraction of each
            parameter's range, >= 0): one value for every axis, or one per axis (a tuple of d;
            ``docs/boundary.md`` says how to give it in user units).
        incumbent: "continuous" (argmax of the unscented outcome, the robust posterior mean,
            over the box: L-BFGS-B from the observed points with the highest outcome, so the
            answer need not be a point tried; the default), "unscented" (its argmax over the
            observed points, the paper and every preset) or "best" (the best observation).
        hyperparameters: "mcmc" (slice sampling, the paper), "map" or "fixed".
        n_init: number of Latin-hypercube initial points (>= 1).
        seed: seed of every random choice of the run.
        maximize: maximise (True) or minimise the objective.
        noise: GP nugget (relative to the signal variance, as in BayesOpt).
        signal_variance: fixed GP signal variance in the objective's units (the authors'
            ``sigma_s``); None uses the variance of the observations.
        on_failure: an evaluation that raises or returns a non-finite value is recorded as a
            failure and then "raise" re-raises, "skip" leaves the point out of the model, and a
            float enters the model as that point's value.
        num_samples: hyperparameter samples m for "mcmc".
        burn_in: slice-sampling burn-in sweeps at every refit (the chain continues between refits;
            the authors run 100, the ablation found no difference at 20, FAITHFULNESS.md).
        kernel: "matern52" or "rbf".
        kappa: unscented-transform kappa (None: 3 - d).
        beta: UCB exploration weight (for "ucb", "uucb").
        num_restarts: L-BFGS-B starts of the acquisition optimiser.
        raw_samples: Sobol candidates the starts are picked from.
        sigma_point_boundary: None (the sigma points follow ``boundary``), "reset" (a sigma point
            coordinate leaving the unit cube is reset to the centre's, the robustness protocol's
            rule), "clip", or "none" (the paper's eq. 4 and the authors' ``criteria_uei.cpp``:
            sigma points may leave the cube, though the authors' robustness figures reset).
        prior_mean: "empirical" (GP prior mean = mean of the observations) or "zero" (the
            authors' constant mean fixed at 0).
        lengthscale_prior_loc: mean of the Normal(loc, 10) prior on each log-lengthscale
            (the authors' configuration's 1; 0 was ours until the ablation found no difference).
        best_f: what an improvement is measured from: "observed" (the best observation, the
            paper's EI and UEI; the default) or "unscented" (the best unscented outcome at the
            observed points, the answer's value: UEI then asks for a better robust value).
        ei_bias: added to the best observation before the improvement is computed (the
            authors' biased EI, ``cBEI``); 0 is plain EI.
        optimizer: "lbfgs" (Sobol starts + batched L-BFGS-B) or "direct" (the authors' DIRECT-L
            then a local polish).
        rule: the acquisition's integration rule of the input noise (``ubotorch.rules.make_rule``):
            "auto" (the default, the robust study's recommendation: "ut" up to d = 3 or where
            ``kappa`` is given, "cubature" from d = 4 on), "ut" (the unscented transform with
            ``kappa``, the paper and every preset), "cubature", "gh-N" (Gauss-Hermite, N nodes
            per axis), "qmc-N" or "mc-N" (N points).
        incumbent_rule: the unscented outcome's rule (the answer, ``incumbent="unscented"``), by
            the same names; None uses ``rule``. The outcome is only computed at the observed
            points, so a rule with many points costs little there.
        boundary: where input noise that leaves the box lands (``ubotorch.boundary``): "extend"
            (evaluated where it lands, beyond the box: the default), "reset" (the authors'
            protocol: that coordinate goes back to the query's; every preset) or "clip" (to the
            edge). The sigma points and the unscented outcome follow it (unless
            ``sigma_point_boundary`` says otherwise), and so do the robustness figures and the
            exact robust values of the experiments.
        lengthscale_prior: "normal" (Normal(``lengthscale_prior_loc``, 10) on each
            log-lengthscale) or "dim-scaled" (Hvarfner et al. 2024, BoTorch's default since
            0.12: Normal(sqrt(2) + log(d) / 2, sqrt(3)), longer lengthscales as d grows).
        lengthscale_floor: "noise" (no lengthscale shorter than the input noise's std on its
            axis, ``input_noise_std`` or the square root of ``input_covariance``'s diagonal, for a
            covariance that depends on x its smallest over a Sobol sample of the box; the
            default) or "none" (lengthscales from 1e-3; every preset): the robust objective
            averages away anything narrower, and a fit that reaches below it (in 4-D and up, two
            axes at 1e-3 and two at 1e2 were seen) turns the unscented outcome into noise.

    The switches after ``raw_samples`` exist for the ablations of FAITHFULNESS.md. The defaults
    of ``incumbent``, ``rule``, ``boundary`` and ``lengthscale_floor`` are the robust study's
    choice (``results/robust_extend``); the committed reproductions run the presets, which pin
    the paper's (``incumbent="unscented"``, rule "ut", boundary "reset", no floor).
    """

    acquisition: AcquisitionLike = "uei"
    input_noise_std: Union[float, Tuple[float, ...]] = 0.01
    incumbent: str = "continuous"
    hyperparameters: str = "mcmc"
    n_init: int = 5
    seed: int = 0
    maximize: bool = True
    noise: float = 1e-6
    signal_variance: Optional[float] = None
    on_failure: Union[str, float] = "raise"
    num_samples: int = 10
    burn_in: int = 20
    kernel: str = "matern52"
    kappa: Optional[float] = None
    beta: float = 2.0
    num_restarts: int = 10
    raw_samples: int = 512
    sigma_point_boundary: Optional[str] = None
    prior_mean: str = "empirical"
    lengthscale_prior_loc: float = 1.0
    ei_bias: float = 0.0
    best_f: str = "observed"
    optimizer: str = "lbfgs"
    rule: str = "auto"
    incumbent_rule: Optional[str] = None
    boundary: str = "extend"
    lengthscale_prior: str = "normal"
    lengthscale_floor: str = "noise"

    def __post_init__(self) -> None:
        problems = [f"{name} must be {expected}, got {getattr(self, name)!r}"
                    for name, valid, expected in self._rules() if not valid(getattr(self, name))]
        if isinstance(self.acquisition, str) and not problems:
            from ..acquisition import get_acquisition  # the registry knows the names

            try:
                get_acquisition(self.acquisition)
            except KeyError as error:
                problems.append(f"acquisition: {error.args[0]}")
        if problems:
            raise ValueError("; ".join(problems))
        # Store plain Python numbers, so the log and a resumed run see the same values.
        if isinstance(self.input_noise_std, (list, tuple)):
            object.__setattr__(self, "input_noise_std", tuple(float(v) for v in self.input_noise_std))
        else:
            object.__setattr__(self, "input_noise_std", float(self.input_noise_std))
        for name in ("noise", "beta", "lengthscale_prior_loc", "ei_bias"):
            object.__setattr__(self, name, float(getattr(self, name)))
        for name in ("seed", "num_samples", "burn_in", "num_restarts", "raw_samples"):
            object.__setattr__(self, name, int(getattr(self, name)))
        object.__setattr__(self, "maximize", bool(self.maximize))
        if self.signal_variance is not None:
            object.__setattr__(self, "signal_variance", float(self.signal_variance))

    @staticmethod
    def _rules():
        """(option, check, what it must be): one line per option."""
        return (
            ("acquisition", lambda v: isinstance(v, str) or callable(v), "a registry name, a class or a factory"),
            ("input_noise_std", _noise_std, "a finite float >= 0 or a tuple of them (one per axis)"),
            ("incumbent", lambda v: v in ("unscented", "best", "continuous"), "'unscented', 'best' or 'continuous'"),
            ("hyperparameters", lambda v: v in ("mcmc", "map", "fixed"), "'mcmc', 'map' or 'fixed'"),
            ("n_init", lambda v: _whole(v) and v >= 1, "an int >= 1"),
            ("seed", lambda v: _whole(v), "an int"),
            ("maximize", lambda v: isinstance(v, bool), "a bool"),
            ("noise", lambda v: _finite(v) and v >= 0, "a finite float >= 0"),
            ("signal_variance", lambda v: v is None or (_finite(v) and v > 0), "None or a finite float > 0"),
            ("on_failure", lambda v: v in ("raise", "skip") or _finite(v), "'raise', 'skip' or a finite float"),
            ("num_samples", lambda v: _whole(v) and v >= 1, "an int >= 1"),
            ("burn_in", lambda v: _whole(v) and v >= 0, "an int >= 0"),
            ("kernel", lambda v: v in KERNELS, f"one of {list(KERNELS)}"),
            ("kappa", lambda v: v is None or _finite(v), "None or a finite float"),
            ("beta", lambda v: _finite(v) and v >= 0, "a finite float >= 0"),
            ("num_restarts", lambda v: _whole(v) and v >= 1, "an int >= 1"),
            ("raw_samples", lambda v: _whole(v) and v >= 1, "an int >= 1"),
            ("sigma_point_boundary", lambda v: v in (None, "reset", "clip", "none"), "None, 'reset', 'clip' or 'none'"),
            ("prior_mean", lambda v: v in ("empirical", "zero"), "'empirical' or 'zero'"),
            ("lengthscale_prior_loc", _finite, "a finite float"),
            ("ei_bias", lambda v: _finite(v) and v >= 0, "a finite float >= 0"),
            ("best_f", lambda v: v in ("observed", "unscented"), "'observed' or 'unscented'"),
            ("optimizer", lambda v: v in ("lbfgs", "direct"), "'lbfgs' or 'direct'"),
            ("rule", _rule_name, "'auto', 'ut', 'cubature', 'gh-N', 'qmc-N' or 'mc-N'"),
            ("incumbent_rule", lambda v: v is None or _rule_name(v),
             "None, 'auto', 'ut', 'cubature', 'gh-N', 'qmc-N' or 'mc-N'"),
            ("boundary", lambda v: v in BOUNDARIES, f"one of {list(BOUNDARIES)}"),
            ("lengthscale_prior", lambda v: v in LENGTHSCALE_PRIORS, f"one of {list(LENGTHSCALE_PRIORS)}"),
            ("lengthscale_floor", lambda v: v in LENGTHSCALE_FLOORS, f"one of {list(LENGTHSCALE_FLOORS)}"),
        )

    def replace(self, **changes: Any) -> "LoopConfig":
        """A copy with ``changes`` applied (validated); unknown option names are an error."""
        unknown = sorted(set(changes) - {f.name for f in dataclasses.fields(self)})
        if unknown:
            raise TypeError(f"unknown loop option(s) {unknown}; the options are {[f.name for f in dataclasses.fields(self)]}")
        return dataclasses.replace(self, **changes)

    @property
    def sigma_point_model(self) -> str:
        """The boundary model of the sigma points: ``sigma_point_boundary``'s, else ``boundary``."""
        if self.sigma_point_boundary is None:
            return self.boundary
        return "extend" if self.sigma_point_boundary == "none" else self.sigma_point_boundary

    def lengthscale_prior_params(self, dim: int) -> Tuple[float, float]:
        """(loc, scale) of the Normal prior on each log-lengthscale in ``dim`` dimensions."""
        if self.lengthscale_prior == "dim-scaled":
            return math.sqrt(2.0) + 0.5 * math.log(dim), math.sqrt(3.0)
        return self.lengthscale_prior_loc, 10.0

    @property
    def acquisition_is_name(self) -> bool:
        """Whether ``acquisition`` is a registry name (a resumed run can rebuild it alone)."""
        return isinstance(self.acquisition, str)

    def to_dict(self) -> Dict[str, Any]:
        """JSON form (the log's config line); a custom acquisition is written as its import path."""
        data = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        if not self.acquisition_is_name:
            acquisition = self.acquisition
            data["acquisition"] = f"{acquisition.__module__}.{getattr(acquisition, '__qualname__', repr(acquisition))}"
        return {"acquisition": data.pop("acquisition"), "acquisition_is_name": self.acquisition_is_name, **data}

    @classmethod
    def from_dict(cls, data: Dict[str, Any], acquisition: Optional[AcquisitionLike] = None) -> "LoopConfig":
        """Inverse of :meth:`to_dict`; a run with a custom acquisition needs it passed again.

        Raises:
            ValueError: the run used a custom acquisition and ``acquisition`` is None.
        """
        data = dict(data)
        if data.pop("acquisition_is_name"):
            acquisition = acquisition or data["acquisition"]
        elif acquisition is None:
            raise ValueError(f"the run used a custom acquisition ({data['acquisition']}); pass it as acquisition=")
        data["acquisition"] = acquisition
        data.setdefault("rule", "ut")  # a log older than the option: the unscented transform ran
        data.setdefault("boundary", "reset")  # older than the option: the protocol reset
        data.setdefault("lengthscale_prior", "normal")  # older than these: no other existed
        data.setdefault("lengthscale_floor", "none")
        data.setdefault("best_f", "observed")
        if isinstance(data.get("input_noise_std"), list):
            data["input_noise_std"] = tuple(data["input_noise_std"])
        return cls(**data)


#: The paper's two contenders: BO = EI with the best observation as the answer; UBO = unscented
#: EI with the argmax of the unscented outcome over the observed points as the answer.
#: "paper" and "paper-bo" follow the authors' code as far as it is known (FAITHFULNESS.md): sigma
#: points may leave the cube, GP prior mean 0, log-lengthscale prior mean 1, DIRECT-L, 100 burn-in sweeps; their RKHS
#: configuration further reads kappa = 0 and biases EI by 0.01 / sigma_s (``kappa``, ``ei_bias``).
_AUTHORS = dict(sigma_point_boundary="none", prior_mean="zero", lengthscale_prior_loc=1.0, optimizer="direct",
                burn_in=100)
#: Every preset keeps the paper's unscented transform (rule "ut"), its boundary model (the
#: protocol's reset, sigma points included) and its lengthscales (no floor), whatever
#: ``LoopConfig``'s defaults.
_PAPER = dict(rule="ut", boundary="reset", lengthscale_floor="none")
PRESETS: Dict[str, LoopConfig] = {
    "bo": LoopConfig(acquisition="ei", incumbent="best", sigma_point_boundary="reset", **_PAPER),
    "ubo": LoopConfig(acquisition="uei", incumbent="unscented", sigma_point_boundary="reset", **_PAPER),
    "paper-bo": LoopConfig(acquisition="ei", incumbent="best", **_PAPER, **_AUTHORS),
    "paper": LoopConfig(acquisition="uei", incumbent="unscented", **_PAPER, **_AUTHORS),
}

"""What a run is: the problem it optimises and its :class:`RunSpec` (method, index, protocol).

A run's loop options are a :class:`~ubotorch.loop.config.LoopConfig`: the method's preset
(``PRESETS["bo"]`` or ``PRESETS["ubo"]``) with the protocol's options on top and the seed derived
from (problem, run, base seed), so BO and UBO of one index share their initial design.
"""
from __future__ import annotations

import dataclasses
import functools
import importlib
from typing import TYPE_CHECKING, Any, Callable, Dict, List, Optional, Sequence

from torch import Tensor

from ubotorch.loop.config import LoopConfig
from ubotorch.loop.seeding import derive_seed

from ubotorch.experiments.loops.methods import method_preset

if TYPE_CHECKING:  # the framework imports no study at run time
    from ubotorch.experiments.studies.protocols import Protocol

__all__ = ["Problem", "RunSpec", "canonical_path", "load_function", "load_problem", "make_specs", "same_spec"]

# The package each module of ``ubotorch.experiments`` moved to when the flat modules became
# sub-packages: committed run files keep the ``factory`` their spec line was written with
# ("ubotorch.experiments.synthetic:make_problem"), and those paths still resolve.
_EXPERIMENTS = "ubotorch.experiments"
_MOVED_MODULES = {
    **dict.fromkeys(("spec", "runs", "runner"), "framework"),
    **dict.fromkeys(("report", "robust_report"), "reporting"),
    **dict.fromkeys(("protocols", "synthetic", "grasp", "ablation", "beyond", "physical", "robust", "rule_accuracy"),
                    "studies"),
    **dict.fromkeys(("grasp_options", "grasp_job", "grasp_plots", "grasp_cli", "landscape"), "job"),
    **dict.fromkeys(("validate", "validate_plots", "validate_cli"), "validation"),
    **dict.fromkeys(("methods", "botorch_loop"), "loops"),
}

# Loop options a run file's spec line stores as fields of their own; the others that differ
# from the method's preset go to its ``loop_options`` (the layout of the committed run files).
_FLAT_OPTIONS = ("n_init", "input_noise_std", "noise", "hyperparameters")


@dataclasses.dataclass
class Problem:
    """What a run optimises.

    Attributes:
        name: short identifier used in file names and summaries (``"rkhs"``, ``"bottle"``).
        bounds: 2 x d box of the objective's inputs (user units).
        objective: what the BO loop evaluates: one point (d, user units) -> float.
        true_objective: what robustness is measured on (the noise-free function of a benchmark,
            a failure-tolerant simulator); defaults to ``objective``.
        label: display name for tables and figures; defaults to ``name``.
        input_covariance: the loop's input noise instead of the isotropic ``input_noise_std``
            (``BayesianOptimizer``'s ``input_covariance``: d x d, or a callable per point).
        robustness: ``(u: d in [0, 1]^d, num_samples, seed) -> {"mean", "worst", "std", ...}``
            replacing the normalised-units measure (e.g. the physical 6-DoF pose noise).
        pose_noise: the physical noise (a ``--noise`` string such as ``"joints:0.5deg"``) under which
            ``ubotorch validate`` lifts and shakes the answer of a grasp problem (None: the run's
            isotropic ``input_noise_std`` in the parameters).
    """

    name: str
    bounds: Tensor
    objective: Callable[[Tensor], Any]
    true_objective: Optional[Callable[[Tensor], Any]] = None
    label: Optional[str] = None
    input_covariance: Optional[Any] = None
    robustness: Optional[Callable[[Tensor, int, int], Dict[str, Any]]] = None
    pose_noise: Optional[str] = None


@dataclasses.dataclass(frozen=True)
class RunSpec:
    """One run of one method on one problem, with its protocol.

    Attributes:
        problem: problem name, passed to ``factory``.
        method: a preset name (``"bo"`` or ``"ubo"``, ``ubotorch.loop.config.PRESETS``) or a method of
            ``ubotorch.experiments.loops.methods.METHODS`` (the robust study's).
        run: run index; with ``problem`` and ``base_seed`` it fixes the seed.
        factory: ``"module:function"``; ``function(problem) -> Problem`` is called in the worker
            (problems such as simulators need not be picklable).
        n_iter: BO iterations after the initial design.
        loop: the loop's configuration; its seed is set from (problem, run, base_seed).
        robustness_samples: Monte Carlo samples of the robustness measure at every iteration.
        final_robustness_samples: samples at the last iteration (the table's figures).
        base_seed: offsets every derived seed, to draw a fresh set of runs.
        seed_problem: the problem name the seeds derive from (None: ``problem``); an ablation
            variant names its base problem, so its runs pair with the base's run by run.
    """

    problem: str
    method: str
    run: int
    factory: str
    n_iter: int
    loop: LoopConfig
    robustness_samples: int = 100
    final_robustness_samples: int = 100
    base_seed: int = 0
    seed_problem: Optional[str] = None

    def __post_init__(self) -> None:
        method_preset(self.method)  # raises for an unknown method
        if ":" not in self.factory:
            raise ValueError(f"factory must read 'module:function', got {self.factory!r}")
        object.__setattr__(self, "factory", canonical_path(self.factory))
        object.__setattr__(self, "loop", self.loop.replace(seed=self.seed))

    @classmethod
    def create(cls, problem: str, method: str, run: int, factory: str, n_iter: int, base_seed: int = 0,
               robustness_samples: int = 100, final_robustness_samples: int = 100, seed_problem: Optional[str] = None,
               **options: Any) -> "RunSpec":
        """A spec whose loop is the method's preset with ``options`` (``LoopConfig`` fields) on top.

        Raises:
            ValueError: ``method`` is not one of ``method_names()``.
        """
        return cls(problem, method, run, factory, n_iter, method_preset(method).replace(**options),
                   robustness_samples, final_robustness_samples, base_seed, seed_problem)

    @property
    def stem(self) -> str:
        """File name stem of this run, e.g. ``rkhs-ubo-007``."""
        return f"{self.problem}-{self.method}-{self.run:03d}"

    @property
    def seed(self) -> int:
        """Seed of the BO loop: a function of (problem, run, base_seed) only, not of the method."""
        return derive_seed(self.seed_key, self.run, self.base_seed)

    @property
    def seed_key(self) -> str:
        """The problem name every seed of the run derives from."""
        return self.seed_problem or self.problem

    @property
    def evaluations(self) -> int:
        """Total number of objective evaluations of the run."""
        return self.loop.n_init + self.n_iter

    def to_dict(self) -> Dict[str, Any]:
        """JSON form (the run file's first line); :meth:`from_dict` inverts it."""
        preset = method_preset(self.method)
        extra = {f.name: getattr(self.loop, f.name) for f in dataclasses.fields(LoopConfig)
                 if f.name not in (*_FLAT_OPTIONS, "seed") and getattr(self.loop, f.name) != getattr(preset, f.name)}
        if "acquisition" in extra and not self.loop.acquisition_is_name:
            raise ValueError("a run spec needs a registry name as acquisition (it is written to the run file)")
        loop = self.loop
        return {
            "problem": self.problem, "method": self.method, "run": self.run, "factory": self.factory,
            "n_init": loop.n_init, "n_iter": self.n_iter,
            # one sigma per axis is a tuple: written as the list JSON reads back
            "input_noise_std": list(loop.input_noise_std) if isinstance(loop.input_noise_std, tuple)
            else loop.input_noise_std,
            "noise": loop.noise, "robustness_samples": self.robustness_samples,
            "final_robustness_samples": self.final_robustness_samples, "hyperparameters": loop.hyperparameters,
            "base_seed": self.base_seed, "loop_options": extra,
            **({} if self.seed_problem is None else {"seed_problem": self.seed_problem}),
        }

    @classmethod
    def from_dict(cls, data: Dict[str, Any]) -> "RunSpec":
        """The spec of a run file's first line."""
        data = dict(data)
        options = {**{name: data.pop(name) for name in _FLAT_OPTIONS}, **data.pop("loop_options")}
        return cls.create(**data, **options)


def canonical_path(path: str) -> str:
    """``path`` (``"module:function"``) with a module of ``ubotorch.experiments`` that moved into a
    sub-package named where it is now; any other path is returned as it is."""
    module, colon, function = path.partition(":")
    package, _, name = module.rpartition(".")
    if package == _EXPERIMENTS and name in _MOVED_MODULES:
        module = f"{package}.{_MOVED_MODULES[name]}.{name}"
    return module + colon + function


def same_spec(recorded: Dict[str, Any], spec: "RunSpec") -> bool:
    """Whether a run file's spec line ``recorded`` describes ``spec`` (its factory read through
    :func:`canonical_path`, so a run written before the modules moved still resumes)."""
    factory = recorded.get("factory")
    recorded = {**recorded, "factory": canonical_path(factory)} if isinstance(factory, str) else recorded
    return recorded == spec.to_dict()


@functools.lru_cache(maxsize=None)
def load_function(path: str) -> Callable[..., Any]:
    """The function a ``"module:function"`` string names (a factory, a study's report or figures),
    read through :func:`canonical_path`."""
    module_name, function_name = canonical_path(path).split(":", 1)
    return getattr(importlib.import_module(module_name), function_name)


def load_problem(factory: str, name: str) -> Problem:
    """Build (once per process) the problem ``name`` with ``factory`` (``"module:function"``)."""
    problem = load_function(factory)(name)
    if not isinstance(problem, Problem):
        raise TypeError(f"{factory}({name!r}) must return a Problem, got {type(problem).__name__}")
    return problem


def make_specs(protocols: Dict[str, Protocol], factory: str, problems: Sequence[str], runs: int,
               n_init: Optional[int] = None, n_iter: Optional[int] = None, base_seed: int = 0,
               methods: Optional[Sequence[str]] = None) -> List[RunSpec]:
    """BO and UBO specs for ``runs`` paired runs of each problem under its protocol.

    Args:
        protocols: problem name -> protocol (``ubotorch.experiments.studies.protocols``).
        factory: ``"module:function"`` that builds a problem by name.
        problems: names in ``protocols``.
        runs: runs per problem and method.
        n_init: override of the initial design size (smoke tests only).
        n_iter: override of the number of BO iterations (smoke tests only).
        base_seed: draws a different set of runs.
        methods: run only these of each protocol's methods (None: all); a run's seeds do not
            depend on which others run, so a subset pairs with the full set.

    Returns:
        Specs ordered run by run, problem by problem, method by method (the protocol's, BO
        before UBO): a reproduction stopped part
        way has the same number of finished pairs for every problem.
    """
    unknown = [name for name in problems if name not in protocols]
    if unknown:
        raise ValueError(f"problems must be among {sorted(protocols)}, got {unknown}")
    specs = []
    for run in range(runs):
        for name in problems:
            protocol = protocols[name]
            options = dict(protocol.loop)
            if n_init is not None:
                options["n_init"] = int(n_init)
            for method in protocol.methods:
                if methods is not None and method not in methods:
                    continue
                specs.append(RunSpec.create(
                    name, method, run, factory, int(protocol.n_iter if n_iter is None else n_iter), base_seed,
                    protocol.robustness_samples, protocol.final_robustness_samples, protocol.seed_problem,
                    **options))
    return specs

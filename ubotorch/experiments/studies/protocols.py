"""The experiments' protocols and the paper's numbers, as data (REFERENCE sections 2 and 4).

Everything that defines a reproduction lives here once: per problem, the loop options on top of
the method's preset (``ubotorch.loop.config.PRESETS``), the budget and the robustness measure; the
studies (``ubotorch reproduce NAME``) that run them; and the paper's Table 1.
"""
from __future__ import annotations

import dataclasses
import math
from typing import Any, Dict, Optional, Tuple

from simulators.objects.catalog import MESH_OBJECTS, OBJECT_NAMES

__all__ = ["BEYOND", "GRASP", "GRASP_EXTEND_METHODS", "GRASP_OBJECTS", "HOLD", "HOLD_OBJECTS", "HOLD_RULE", "LIBRARY_DEFAULT_METHOD", "PAPER_TABLE1", "PHYSICAL",
           "PHYSICAL_NOISE", "Protocol", "ROBUST", "ROBUST_EXTEND", "ROBUST_GRASP_EXTEND", "ROBUST_SMOKE", "STUDIES",
           "SYNTHETIC", "Study"]


@dataclasses.dataclass(frozen=True)
class Protocol:
    """How one problem is run and measured.

    Attributes:
        label: display name in tables and figures.
        n_iter: BO iterations after the initial design.
        loop: ``LoopConfig`` options on top of the method's preset (n_init, input noise, ...).
        robustness_samples: Monte Carlo samples of the incumbent's robustness per iteration.
        final_robustness_samples: samples at the last iteration (the table's figures).
        methods: the presets run on it (``ubotorch.loop.config.PRESETS``), paired by run index.
        seed_problem: the problem whose seeds its runs share (None: its own name).
        simulator: ``GraspObjective`` keyword arguments (grasp problems only).
    """

    label: str
    n_iter: int
    loop: Dict[str, Any]
    robustness_samples: int
    final_robustness_samples: int
    methods: Tuple[str, ...] = ("bo", "ubo")
    seed_problem: Optional[str] = None
    simulator: Dict[str, Any] = dataclasses.field(default_factory=dict)


# A fixed sigma_s matters: with the variance of the observations instead, the GP's prior spread
# shrinks as samples pile up on the broad peak, and plain BO stops exploring before it finds the
# narrow one.
# The authors' RKHS criterion (FAITHFULNESS.md, row 8): criteria_uei.cpp reads kappa = 0 from their
# parameter vector, and their cBEI biases EI by 0.01 / sigma_s. An ablation variant, not the
# protocol: on the settled defaults ours (kappa = 3 - d, plain EI) measured better for UBO.
_AUTHORS_RKHS = {"kappa": 0.0, "ei_bias": 0.01 / 3.93}
SYNTHETIC: Dict[str, Protocol] = {
    "rkhs": Protocol("RKHS", 45, dict(n_init=5, input_noise_std=0.01, noise=1e-6, signal_variance=3.93,
                                      hyperparameters="mcmc"), 100, 100),
    "gmix": Protocol("G-Mix", 90, dict(n_init=30, input_noise_std=0.1, noise=1e-10, signal_variance=0.0642,
                                       hyperparameters="mcmc"), 100, 100),
}

#: The paper's grasp protocol: 40 LHS + 60 iterations, sigma_x = 0.03, sigma_y = 1e-4; a failed
#: simulation enters the model, and the robustness measure, as quality 0.
GRASP_LOOP: Dict[str, Any] = dict(n_init=40, input_noise_std=0.03, noise=1e-4, on_failure=0.0, hyperparameters="mcmc")
GRASP_OBJECTS: Tuple[str, ...] = tuple(OBJECT_NAMES)
GRASP: Dict[str, Protocol] = {name: Protocol(name.capitalize(), 60, GRASP_LOOP, 20, 100) for name in GRASP_OBJECTS}


@dataclasses.dataclass(frozen=True)
class Study:
    """A reproduction: which problems, how to build them, where its results go.

    Attributes:
        name: the ``ubotorch reproduce`` sub-command.
        protocols: problem name -> protocol.
        factory: ``"module:function"`` building a problem by name in each worker.
        problem_flag: the option that picks problems (``--function``, ``--objects``).
        default_runs: paired runs per problem.
        default_out: output folder (outside the tracked ``results/``, which the README names).
        figures: ``"module:function"`` drawing the study's own figures after the report,
            called as ``function(out_dir, args)``, or None.
        suites: ``--suite`` name -> protocols, for a study with more than one (the first is
            the default and is ``protocols``); None: no ``--suite`` option.
        report: ``"module:function"`` writing the study's report, ``function(out_dir)``, instead
            of ``report.make_report`` (None); it returns its summary, with a ``"problems"``
            mapping. ``ubotorch reproduce report`` finds it by ``factory``.
    """

    name: str
    protocols: Dict[str, Protocol]
    factory: str
    problem_flag: str
    default_runs: int
    default_out: str
    figures: Optional[str] = None
    suites: Optional[Dict[str, Dict[str, Protocol]]] = None
    report: Optional[str] = None


#: The paper's Table 1 (BO, UBO) at the last iteration.
PAPER_TABLE1: Dict[str, Dict[str, Tuple[float, float]]] = {
    "rkhs": {"mean": (4.863, 4.934), "worst": (2.881, 4.657), "std": (0.554, 0.065)},
    "gmix": {"mean": (0.080, 0.093), "worst": (0.023, 0.053), "std": (0.027, 0.014)},
    "bottle": {"mean": (0.550, 0.567), "worst": (0.390, 0.430), "std": (0.077, 0.065)},
    "mug": {"mean": (0.119, 0.114), "worst": (0.051, 0.059), "std": (0.029, 0.027)},
    "glass": {"mean": (0.421, 0.452), "worst": (0.080, 0.252), "std": (0.184, 0.087)},
    "drill": {"mean": (0.101, 0.108), "worst": (0.050, 0.068), "std": (0.030, 0.018)},
}


# --- Ablations of FAITHFULNESS.md: each variant is its base problem's protocol with a switch
# flipped, run with the base's seeds (so run i of a variant pairs with run i of the base). Where the
# default follows the authors, the variant is our former setting.
_PAPER_SWITCHES = {"sigma_point_boundary": "none", "prior_mean": "zero", "optimizer": "direct", "burn_in": 100}
#: (base problem, variant) -> (label, loop options, methods, simulator options)
ABLATION_VARIANTS: Dict[Tuple[str, str], Tuple[str, Dict[str, Any], Tuple[str, ...], Dict[str, Any]]] = {
    ("rkhs", "ours"): ("RKHS, as reproduced", {}, ("bo", "ubo"), {}),
    ("rkhs", "no-reset"): ("RKHS, sigma points may leave the cube", {"sigma_point_boundary": "none"}, ("ubo",), {}),
    ("rkhs", "zero-mean"): ("RKHS, GP prior mean 0", {"prior_mean": "zero"}, ("bo", "ubo"), {}),
    ("rkhs", "prior-loc-0"): ("RKHS, log-lengthscale prior mean 0", {"lengthscale_prior_loc": 0.0}, ("bo", "ubo"), {}),
    ("rkhs", "authors-criterion"): ("RKHS, kappa 0 and EI bias 0.01/sigma_s", _AUTHORS_RKHS, ("bo", "ubo"), {}),
    ("rkhs", "direct"): ("RKHS, DIRECT-L + polish", {"optimizer": "direct"}, ("bo", "ubo"), {}),
    ("rkhs", "paper"): ("RKHS, all of the authors' settings", {**_PAPER_SWITCHES, **_AUTHORS_RKHS}, ("bo", "ubo"), {}),
    ("rkhs", "burn-in-100"): ("RKHS, 100 burn-in sweeps", {"burn_in": 100}, ("bo", "ubo"), {}),
    ("gmix", "ours"): ("G-Mix, as reproduced", {}, ("bo", "ubo"), {}),
    ("gmix", "no-reset"): ("G-Mix, sigma points may leave the cube", {"sigma_point_boundary": "none"}, ("ubo",), {}),
    ("gmix", "paper"): ("G-Mix, all of the authors' settings", _PAPER_SWITCHES, ("bo", "ubo"), {}),
    ("gmix", "burn-in-100"): ("G-Mix, 100 burn-in sweeps", {"burn_in": 100}, ("bo", "ubo"), {}),
    ("gmix", "zero-mean"): ("G-Mix, GP prior mean 0", {"prior_mean": "zero"}, ("bo", "ubo"), {}),
    ("bottle", "step-0.02"): ("Bottle, closing step 0.02 rad", {}, ("bo", "ubo"), {"step": 0.02}),
    ("glass", "step-0.02"): ("Glass, closing step 0.02 rad", {}, ("bo", "ubo"), {"step": 0.02}),
    ("bottle", "zero-mean"): ("Bottle, GP prior mean 0", {"prior_mean": "zero"}, ("bo", "ubo"), {}),
    ("glass", "zero-mean"): ("Glass, GP prior mean 0", {"prior_mean": "zero"}, ("bo", "ubo"), {}),
    # Untuned placements: a seeded draw of (object, facet, thumb), at the object-independent
    # reach, lateral offset and stand-off of simulators.objects.catalog.Placement().
    # (random.Random(0): choice of the object, randrange(6) facet, randrange(4) thumb, twice.)
    ("drill", "untuned-f3t0"): ("Drill, facet 3, thumb 0, untuned", {}, ("bo", "ubo"), {"untuned": (3, 0)}),
    ("glass", "untuned-f4t3"): ("Glass, facet 4, thumb 3, untuned", {}, ("bo", "ubo"), {"untuned": (4, 3)}),
}


def _ablation(base: str, variant: str) -> Protocol:
    label, loop, methods, simulator = ABLATION_VARIANTS[base, variant]
    protocol = SYNTHETIC.get(base) or GRASP[base]
    return dataclasses.replace(protocol, label=label, loop={**protocol.loop, **loop}, methods=methods,
                               seed_problem=base, simulator=simulator)


ABLATIONS: Dict[str, Protocol] = {f"{base}~{variant}": _ablation(base, variant) for base, variant in ABLATION_VARIANTS}

# --- Physical pose noise: per object, BO and UBO with the paper's isotropic sigma_x and
# UBO with the arm's encoder noise mapped into the grasp parameters (fixed at the facet centre; and
# per grasp, "physical-pp"), all on the object's seeds and all measured under the same physical
# 6-DoF noise. simulator: the noise model and which covariance the loop uses (None: isotropic).
#: The encoder noise of the study: 0.5 degrees on every torso and arm joint.
PHYSICAL_NOISE = "joints:0.5deg"
_PHYSICAL_VARIANTS = {
    "isotropic": ("UBO/BO with sigma_x = 0.03", ("bo", "ubo"), None),
    "physical": ("UBO with the physical covariance", ("ubo",), "centre"),
    "physical-pp": ("UBO with the per-grasp physical covariance", ("ubo",), "per-point"),
}
PHYSICAL: Dict[str, Protocol] = {
    f"{name}~{variant}": dataclasses.replace(
        GRASP[name], label=f"{name.capitalize()}, {label}", methods=methods, seed_problem=name,
        simulator={"noise": PHYSICAL_NOISE, "covariance": covariance})
    for name in GRASP_OBJECTS for variant, (label, methods, covariance) in _PHYSICAL_VARIANTS.items()}

# --- Beyond the paper: the grasp protocol (40 LHS + 60 iterations, sigma_x = 0.03 on
# every parameter, MCMC hyperparameters) on 6-D poses (dx, dy, dz, rx, ry, rz) of the bottle and the
# glass, and on the 2-D placement of two objects loaded from mesh files (simulators.objects.catalog.MESH_OBJECTS).
# Each problem has its own seeds. simulator: GraspObjective keyword arguments.
# The 6-D ranges: with the authors' +-45 degrees and +-2 cm about the 5 mm stand-off, 0.5 % of
# uniform poses score above 0 (76 % collide at the approach; 200 poses per object), so a 40-point
# design sees none; +-15 degrees and +-1 cm about a 15 mm stand-off leave 5 % (bottle) and 5 %
# (glass) of them above 0 (150 poses). sigma_x = 0.03 is then 0.9 degrees and 0.6 mm.
SIX_D = {"dims": 6, "standoff": 0.015, "dz_range": 0.01, "angle_range": math.radians(15)}
BEYOND: Dict[str, Protocol] = {
    **{f"{name}~6d": dataclasses.replace(GRASP[name], label=f"{name.capitalize()}, 6-D pose", simulator=SIX_D)
       for name in ("bottle", "glass")},
    **{name: Protocol(f"{name.capitalize()} (mesh file)", 60, GRASP_LOOP, 20, 100, simulator={"dims": 2})
       for name in MESH_OBJECTS},
}

# --- Grasps that hold: BO against UBO on the hold margin (simulators.quality.hold_margin) with the
# paper's grasp protocol (40 LHS + 60 iterations, sigma_x = 0.03 in the acquisition, MCMC
# hyperparameters) on each object's default placement, every answer measured, and lifted and shaken,
# under the robot's encoder noise (PHYSICAL_NOISE, 6-DoF palm errors). simulator: GraspObjective
# keyword arguments and the noise of the measure.
HOLD_OBJECTS: Tuple[str, ...] = ("glass", "mug", "bunny", "carton", "bottle", "drill")
HOLD: Dict[str, Protocol] = {
    f"{name}~hold": Protocol(f"{name.capitalize()}, hold margin", 60, GRASP_LOOP, 20, 100,
                             simulator={"dims": 2, "metric": "hold-margin", "noise": PHYSICAL_NOISE})
    for name in HOLD_OBJECTS}
# The same on a placement read off the bounding box by one rule for every object, so the study
# cannot be tuned to favour a method: the side-wrap facet and thumb
# (simulators.objects.placement_rules) and the guarded approach to palm contact; the seeds of the
# default placement's runs, pair by pair.
HOLD_RULE: Dict[str, Protocol] = {
    f"{name}~hold~side-wrap": dataclasses.replace(
        HOLD[f"{name}~hold"], label=f"{name.capitalize()}, hold margin, side-wrap rule", seed_problem=f"{name}~hold",
        simulator={**HOLD[f"{name}~hold"].simulator, "placement": "side-wrap", "approach": "contact"})
    for name in HOLD_OBJECTS}

# --- Robust BO: the same initial designs and budgets for every method (methods.py:
# BO, UBO with each integration rule and MAP or slice-sampled hyperparameters, BoTorch's
# InputPerturbation + qNEI). The paper's problems keep their n_init, budget, sigma_x, nugget and
# sigma_s, but every method runs plain EI / UEI with kappa = 3 - d ("UBO as in the
# paper"), not the authors' RKHS kappa = 0 and biased EI; hyperparameters come with the method.
_HYPERS = ("map", "mcmc")
_RULES = ("ubo", "ubo-sc", "ubo-qmc", "ubo-incqmc", "ubo-sc-incqmc")
_BOTORCH = ("botorch-exp-32", "botorch-exp-2d1", "botorch-var-32", "botorch-var-2d1", "botorch-exp-2d1-mcmc",
            "botorch-var-2d1-mcmc", "botorch-exp-32-mcmc", "botorch-var-32-mcmc")


def _robust_methods(dim: int) -> Tuple[str, ...]:
    names = ["bo", *_RULES, *(("ubo-gh",) if dim <= 3 else ())]
    return (*(f"{name}-{hyper}" for name in names for hyper in _HYPERS), *_BOTORCH)


def _robust(label: str, dim: int, n_init: int, n_iter: int, std: float, noise: float = 1e-6,
            signal_variance: Optional[float] = None) -> Protocol:
    loop = dict(n_init=n_init, input_noise_std=std, noise=noise, signal_variance=signal_variance)
    return Protocol(label, n_iter, loop, 1000, 1000, _robust_methods(dim))


ROBUST: Dict[str, Protocol] = {
    "rkhs": _robust("RKHS (paper, sigma 0.01)", 1, 5, 45, 0.01, 1e-6, 3.93),
    "gmix": _robust("G-Mix (paper, sigma 0.1)", 2, 30, 90, 0.1, 1e-10, 0.0642),
    "peak1": _robust("Narrow peak 1-D", 1, 5, 45, 0.05),
    "peak2": _robust("Narrow peak 2-D", 2, 10, 60, 0.05),
    "peak4": _robust("Narrow peak 4-D", 4, 20, 80, 0.05),
    "bertsimas": _robust("Bertsimas et al. polynomial", 2, 10, 50, 0.05),
    "branin": _robust("Branin", 2, 10, 50, 0.05),
    "hartmann3": _robust("Hartmann-3", 3, 15, 60, 0.05),
    "hartmann6": _robust("Hartmann-6", 6, 30, 90, 0.05),
    # The grasp problem: the paper's grasp protocol, the MCMC methods and two BoTorch ones.
    "bottle": Protocol("Grasp: Bottle", 60, {k: v for k, v in GRASP_LOOP.items() if k != "hyperparameters"}, 20, 100,
                       ("bo-mcmc", "ubo-mcmc", "ubo-sc-mcmc", "ubo-qmc-mcmc", "ubo-incqmc-mcmc", "botorch-exp-32",
                        "botorch-exp-2d1", "botorch-exp-2d1-mcmc")),
}


# The smoke suite (CI): two cheap problems, a few iterations, small optimiser settings, the cheap
# methods and one BoTorch method (the same suite whatever is installed: without BoTorch,
# ``ubotorch reproduce robust`` says so and ``--methods`` leaves it out).
_SMOKE_LOOP = dict(num_restarts=2, raw_samples=64)
_SMOKE_METHODS = ("bo-map", "ubo-map", "ubo-qmc-map", "ubo-incqmc-map", "botorch-exp-2d1")
ROBUST_SMOKE: Dict[str, Protocol] = {
    name: dataclasses.replace(ROBUST[name], n_iter=3, loop={**ROBUST[name].loop, "n_init": 4, **_SMOKE_LOOP},
                              robustness_samples=100, final_robustness_samples=200, methods=_SMOKE_METHODS)
    for name in ("peak1", "branin")
}

# The robust study where the noise lands (boundary "extend", sigma points included): each function's
# problem "<name>~extend" is scored by its own exact J and optimum, from the reset study's seeds
# (the same initial designs); the cheap arms only (no fully Bayesian BoTorch arm).
_EXTEND_LOOP = {"boundary": "extend", "sigma_point_boundary": None}
_EXTEND_METHODS = ("bo-map", "bo-mcmc", "ubo-map", "ubo-mcmc", "ubo-sc-map", "ubo-sc-mcmc", "ubo-auto-map",
                   "ubo-auto-mcmc", "ubo-auto-cont-map", "ubo-auto-cont-mcmc", "ubo-auto-cont-ds-map",
                   "ubo-auto-cont-ds-mcmc", "ubo-auto-floor-map", "ubo-auto-floor-mcmc",
                   "ubo-auto-cont-floor-map", "ubo-auto-cont-floor-mcmc", "ubo-auto-cont-ds-floor-map",
                   "ubo-auto-cont-ds-floor-mcmc", "botorch-exp-2d1", "botorch-exp-32")
ROBUST_EXTEND: Dict[str, Protocol] = {
    f"{name}~extend": dataclasses.replace(ROBUST[name], label=f"{ROBUST[name].label}, noise extends",
                                          loop={**ROBUST[name].loop, **_EXTEND_LOOP}, methods=_EXTEND_METHODS,
                                          seed_problem=name)
    for name in ROBUST if name != "bottle"
}
# The 6-D grasp problems of the beyond study where the noise lands ("<name>~6d~extend": the pose
# beyond the parameter box is simulated), from the beyond study's seeds: plain BO against the
# library's UBO (the rule by dimension, the continuous answer, lengthscales no shorter than the
# noise), both with slice-sampled hyperparameters as in the paper's grasp protocol.
#: The robust study's method that is ``LoopConfig()``'s default on a protocol: the rule by dimension,
#: the continuous answer, the lengthscale floor, slice sampling.
LIBRARY_DEFAULT_METHOD = "ubo-auto-cont-floor-mcmc"
GRASP_EXTEND_METHODS = ("bo-mcmc", LIBRARY_DEFAULT_METHOD)
ROBUST_GRASP_EXTEND: Dict[str, Protocol] = {
    f"{name}~extend": dataclasses.replace(BEYOND[name], label=f"{BEYOND[name].label}, noise extends",
                                          loop={**BEYOND[name].loop, **_EXTEND_LOOP}, methods=GRASP_EXTEND_METHODS,
                                          seed_problem=name)
    for name in ("bottle~6d", "glass~6d")
}

STUDIES: Dict[str, Study] = {
    "synthetic": Study("synthetic", SYNTHETIC, "ubotorch.experiments.studies.synthetic:make_problem", "--function", 100,
                       "out/synthetic", "ubotorch.experiments.studies.synthetic:figures"),
    "grasp": Study("grasp", GRASP, "ubotorch.experiments.studies.grasp:make_problem", "--objects", 30,
                   "out/grasp", "ubotorch.experiments.studies.grasp:figures"),
    "ablation": Study("ablation", ABLATIONS, "ubotorch.experiments.studies.ablation:make_problem", "--problems", 10,
                      "out/ablations", "ubotorch.experiments.studies.ablation:figures"),
    "beyond": Study("beyond", BEYOND, "ubotorch.experiments.studies.beyond:make_problem", "--problems", 20,
                    "out/grasp_beyond"),
    "physical": Study("physical", PHYSICAL, "ubotorch.experiments.studies.physical:make_problem", "--problems", 20,
                      "out/grasp_physical", "ubotorch.experiments.studies.physical:figures"),
    "hold": Study("hold", HOLD, "ubotorch.experiments.studies.hold:make_problem", "--problems", 20, "out/grasp_hold",
                  report="ubotorch.experiments.studies.hold:make_report"),
    "hold-rule": Study("hold-rule", HOLD_RULE, "ubotorch.experiments.studies.hold:make_problem", "--problems", 20,
                       "out/grasp_hold_rule", report="ubotorch.experiments.studies.hold:make_report"),
    "robust": Study("robust", ROBUST, "ubotorch.experiments.studies.robust:make_problem", "--problems", 20, "out/robust",
                    "ubotorch.experiments.studies.robust:figures",
                    {"standard": ROBUST, "smoke": ROBUST_SMOKE, "extend": ROBUST_EXTEND,
                     "grasp-extend": ROBUST_GRASP_EXTEND},
                    "ubotorch.experiments.reporting.robust_report:make_report"),
}

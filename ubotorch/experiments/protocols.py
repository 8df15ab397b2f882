"""The experiments' protocols and the paper's numbers, as data (REFERENCE sections 2 and 4).

Everything that defines a reproduction lives here once: per problem, the loop options on top of
the method's preset (``ubotorch.config.PRESETS``), the budget and the robustness measure; the
studies (``ubotorch reproduce synthetic|grasp``) that run them; and the paper's Table 1.
"""
from __future__ import annotations

import dataclasses
from typing import Any, Dict, Optional, Tuple

from simulators.catalog import OBJECT_NAMES

__all__ = ["GRASP", "GRASP_OBJECTS", "PAPER_TABLE1", "Protocol", "STUDIES", "SYNTHETIC", "Study"]


@dataclasses.dataclass(frozen=True)
class Protocol:
    """How one problem is run and measured.

    Attributes:
        label: display name in tables and figures.
        n_iter: BO iterations after the initial design.
        loop: ``LoopConfig`` options on top of the method's preset (n_init, input noise, ...).
        robustness_samples: Monte Carlo samples of the incumbent's robustness per iteration.
        final_robustness_samples: samples at the last iteration (the table's figures).
    """

    label: str
    n_iter: int
    loop: Dict[str, Any]
    robustness_samples: int
    final_robustness_samples: int


# A fixed sigma_s matters: with the variance of the observations instead, the GP's prior spread
# shrinks as samples pile up on the broad peak, and plain BO stops exploring before it finds the
# narrow one.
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
    """

    name: str
    protocols: Dict[str, Protocol]
    factory: str
    problem_flag: str
    default_runs: int
    default_out: str
    figures: Optional[str] = None


STUDIES: Dict[str, Study] = {
    "synthetic": Study("synthetic", SYNTHETIC, "ubotorch.experiments.synthetic:make_problem", "--function", 100,
                       "out/synthetic", "ubotorch.experiments.synthetic:figures"),
    "grasp": Study("grasp", GRASP, "ubotorch.experiments.grasp:make_problem", "--objects", 30,
                   "out/grasp", "ubotorch.experiments.grasp:figures"),
}

#: The paper's Table 1 (BO, UBO) at the last iteration.
PAPER_TABLE1: Dict[str, Dict[str, Tuple[float, float]]] = {
    "rkhs": {"mean": (4.863, 4.934), "worst": (2.881, 4.657), "std": (0.554, 0.065)},
    "gmix": {"mean": (0.080, 0.093), "worst": (0.023, 0.053), "std": (0.027, 0.014)},
    "bottle": {"mean": (0.550, 0.567), "worst": (0.390, 0.430), "std": (0.077, 0.065)},
    "mug": {"mean": (0.119, 0.114), "worst": (0.051, 0.059), "std": (0.029, 0.027)},
    "glass": {"mean": (0.421, 0.452), "worst": (0.080, 0.252), "std": (0.184, 0.087)},
    "drill": {"mean": (0.101, 0.108), "worst": (0.050, 0.068), "std": (0.030, 0.018)},
}

"""The grasp study beyond the paper: 6-D poses, and objects loaded from mesh files.

``ubotorch reproduce beyond`` runs BO against UBO under the paper's grasp protocol
(``protocols.BEYOND``) on the bottle and the glass with the full 6-D pose (dx, dy, dz, rx, ry, rz,
``kinematics.GraspPose``) and on two objects read from mesh files (``simulators.objects.catalog.
MESH_OBJECTS``: the Stanford bunny that PyBullet ships, a juice carton) with the 2-D placement.
``ubotorch validate`` of the study's folder then lifts and shakes every answer.
"""
from __future__ import annotations

import torch

from ubotorch.evaluation import FailureTolerant

from .protocols import BEYOND, GRASP_LOOP
from ubotorch.experiments.framework.spec import Problem

__all__ = ["make_problem"]


def make_problem(name: str) -> Problem:
    """The problem ``name`` of ``protocols.BEYOND`` (``bottle~6d``, ``glass~6d``, ``bunny``, ``carton``)."""
    from simulators import GraspObjective

    if name not in BEYOND:
        raise ValueError(f"problem must be one of {sorted(BEYOND)}, got {name!r}")
    options = dict(BEYOND[name].simulator)
    dims = int(options.pop("dims"))
    objective = GraspObjective(name.split("~")[0], dims=dims, **options)
    bounds = torch.stack([torch.zeros(dims), torch.ones(dims)]).double()
    return Problem(name=name, bounds=bounds, objective=objective, label=BEYOND[name].label,
                   true_objective=FailureTolerant(objective, GRASP_LOOP["on_failure"]))

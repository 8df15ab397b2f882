"""Grasp simulation: objects, wrench-space quality (and the PyBullet simulator)."""

from simulators.objects import Facet, OBJECT_NAMES, OrientedBoundingBox, load_mesh, make_object
from simulators.quality import (
    METRICS,
    GraspQuality,
    ObjectWrenchSpace,
    contact_wrenches,
    evaluate_grasp_quality,
    ferrari_canny,
    grasp_volume,
    object_wrench_space,
    simox_quality,
)
from simulators.pybullet_sim import DEFAULT_PLACEMENT, Contact, GraspResult, PyBulletGraspSimulator
from simulators.render import render_grasp
from simulators.quality_map import quality_map, save_quality_map_png
from simulators.objective import GraspObjective, GraspSimulationError

__all__ = [
    "Facet",
    "OBJECT_NAMES",
    "OrientedBoundingBox",
    "load_mesh",
    "make_object",
    "METRICS",
    "GraspQuality",
    "ObjectWrenchSpace",
    "contact_wrenches",
    "evaluate_grasp_quality",
    "ferrari_canny",
    "grasp_volume",
    "object_wrench_space",
    "simox_quality",
    "DEFAULT_PLACEMENT",
    "Contact",
    "GraspResult",
    "PyBulletGraspSimulator",
    "render_grasp",
    "quality_map",
    "save_quality_map_png",
    "GraspObjective",
    "GraspSimulationError",
]

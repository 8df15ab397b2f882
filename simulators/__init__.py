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
]

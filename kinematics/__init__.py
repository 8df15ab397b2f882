"""Kinematics of the iCub left hand: forward kinematics, power-grasp synergy, grasp poses."""

from .hand import FINGERS, HandKinematics, resolve_hand_urdf
from .pose import PARAM_NAMES, GraspPose, facet_geometry
from .synergy import PowerGrasp

__all__ = [
    "FINGERS",
    "GraspPose",
    "HandKinematics",
    "PARAM_NAMES",
    "PowerGrasp",
    "facet_geometry",
    "resolve_hand_urdf",
]

"""Kinematics of the iCub left hand: forward kinematics, power-grasp synergy, grasp poses.

Names are exported lazily (PEP 562): ``import kinematics`` alone loads neither torch nor trimesh;
the first use of a name imports the module that defines it.
"""

from importlib import import_module

__all__ = [
    "FINGERS",
    "GraspPose",
    "HandKinematics",
    "PARAM_NAMES",
    "PowerGrasp",
    "facet_geometry",
    "resolve_hand_urdf",
]

_WHERE = {
    "FINGERS": "hand",
    "HandKinematics": "hand",
    "resolve_hand_urdf": "hand",
    "GraspPose": "pose",
    "PARAM_NAMES": "pose",
    "facet_geometry": "pose",
    "PowerGrasp": "synergy",
}


def __getattr__(name: str):
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(f"{__name__}.{_WHERE[name]}"), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))

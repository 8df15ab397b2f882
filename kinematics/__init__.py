"""Kinematics of the iCub: left hand FK, power-grasp synergy, grasp poses; the arm and its pose noise.

Names are exported lazily (PEP 562): ``import kinematics`` alone loads neither torch nor trimesh;
the first use of a name imports the module that defines it.
"""

from importlib import import_module

__all__ = [
    "ARM_JOINTS",
    "ArmKinematics",
    "FINGERS",
    "GraspPose",
    "HandKinematics",
    "JointNoise",
    "NoiseSpec",
    "PARAM_NAMES",
    "PalmNoise",
    "PhysicalInputNoise",
    "PowerGrasp",
    "facet_geometry",
    "make_noise",
    "parameter_covariance",
    "parse_noise",
    "pose_jacobian",
    "resolve_hand_urdf",
    "resolve_robot_urdf",
    "se3_exp",
    "se3_log",
]

_WHERE = {
    "FINGERS": "hand",
    "HandKinematics": "hand",
    "resolve_hand_urdf": "hand",
    "GraspPose": "pose",
    "PARAM_NAMES": "pose",
    "facet_geometry": "pose",
    "PowerGrasp": "synergy",
    "ARM_JOINTS": "arm",
    "ArmKinematics": "arm",
    "resolve_robot_urdf": "arm",
    "JointNoise": "noise",
    "PalmNoise": "noise",
    "PhysicalInputNoise": "noise",
    "make_noise": "noise",
    "parameter_covariance": "noise",
    "pose_jacobian": "noise",
    "NoiseSpec": "noise_spec",
    "parse_noise": "noise_spec",
    "se3_exp": "se3",
    "se3_log": "se3",
}


def __getattr__(name: str):
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(f"{__name__}.{_WHERE[name]}"), name)
    globals()[name] = value  # later look-ups skip this function
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))

"""The static grasp in PyBullet: the simulator, its result, the objective, physical pose noise, renders.

Names are exported lazily (PEP 562); the first use of a name imports its module (and PyBullet).
"""

from ubotorch.lazy_exports import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(__name__, {
    "pybullet_sim": ("PyBulletGraspSimulator",),
    "result": ("Contact", "GraspResult"),
    "objective": ("GraspObjective", "GraspSimulationError", "score_grasps"),
    "physical": ("noisy_hand_poses", "physical_grasps", "physical_noise", "sigma_point_hand_poses"),
    "render": ("render_grasp",),
}, globals())

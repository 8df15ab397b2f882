"""Grasp simulation: objects, grasp quality, the static PyBullet grasp, the lift-and-shake check.

Sub-packages, each importing only those before it: ``objects`` (the catalog, the objects' shapes,
bounding boxes), ``quality`` (wrench-space metrics, the hold margin and its LP, quality maps),
``grasp`` (the PyBullet grasp simulator, its result, the objective, physical pose noise,
renders) and ``dynamic`` (the lift-and-shake validators in PyBullet and MuJoCo, their engines).

Names are exported lazily (PEP 562), so ``import simulators.objects.catalog`` (object names,
placements) loads neither PyBullet nor trimesh; the first use of another name imports its module.
"""

from ubotorch.lazy_exports import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(__name__, {
    "objects.catalog": ("MESH_OBJECTS", "OBJECT_NAMES", "Placement", "default_placement", "mesh_object_file"),
    "objects.shapes": ("load_mesh", "make_object"),
    "objects.bounding_box": ("Facet", "OrientedBoundingBox"),
    "quality.wrench_space": ("METRICS", "GraspQuality", "ObjectWrenchSpace", "contact_wrenches",
                             "evaluate_grasp_quality", "ferrari_canny", "grasp_volume", "object_wrench_space",
                             "simox_quality"),
    "quality.hold_margin": ("HoldMargin", "HoldMarginScorer", "HoldSettings", "lift_and_shake_loads"),
    "quality.maps": ("quality_grid", "quality_map", "save_quality_map_png"),
    "grasp.result": ("Contact", "GraspResult"),
    "grasp.pybullet_sim": ("PyBulletGraspSimulator",),
    "grasp.render": ("render_grasp",),
    "grasp.objective": ("GraspObjective", "GraspSimulationError", "score_grasps"),
    "grasp.physical": ("noisy_hand_poses", "physical_grasps", "physical_noise", "sigma_point_hand_poses"),
    "dynamic.validator": ("DynamicGraspValidator",),
    "dynamic.outcome": ("DynamicOutcome", "unsimulated"),
    "dynamic.lift_and_shake": ("LiftAndShake",),
    "dynamic.engines": ("ENGINES", "make_validator"),
    "dynamic.body": ("convex_decomposition",),
    "dynamic.render": ("render_lift_and_shake",),
}, globals())

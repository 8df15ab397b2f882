"""Grasp quality: the wrench-space metrics, the hold margin and its linear programme, quality maps.

Names are exported lazily (PEP 562); the first use of a name imports its module.
"""

from ubotorch.lazy_exports import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(__name__, {
    "wrench_space": ("METRICS", "GraspQuality", "ObjectWrenchSpace", "contact_wrenches", "evaluate_grasp_quality",
                     "ferrari_canny", "grasp_volume", "object_wrench_space", "simox_quality"),
    # Not the function hold_margin: the submodule of that name would shadow it once imported.
    "hold_margin": ("HoldMargin", "HoldMarginScorer", "HoldSettings", "lift_and_shake_loads", "object_mass"),
    "maps": ("quality_grid", "quality_map", "save_quality_map_png"),
}, globals())

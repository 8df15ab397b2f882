"""The lift-and-shake check: the protocol, its world, bodies, outcome and renders, the engines.

``validator`` runs the trial in PyBullet, ``mujoco_validator`` (on ``mujoco_model``) in MuJoCo,
``engines`` picks one by name. Names are exported lazily (PEP 562); MuJoCo loads only with
``simulators.dynamic.mujoco_validator``.
"""

from ubotorch.lazy_exports import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(__name__, {
    "validator": ("DynamicGraspValidator",),
    "outcome": ("DynamicOutcome", "unsimulated"),
    "lift_and_shake": ("LiftAndShake",),
    "engines": ("ENGINES", "engine_available", "make_validator"),
    "body": ("convex_decomposition",),
    "render": ("render_lift_and_shake",),
}, globals())

"""The physics engines that run the lift-and-shake trial, by name: PyBullet (the check) and MuJoCo (its referee)."""

from __future__ import annotations

import importlib.util
import os
from typing import Optional, Tuple

__all__ = ["ENGINES", "engine_available", "make_validator"]

#: Engine names, the default first.
ENGINES: Tuple[str, ...] = ("pybullet", "mujoco")


def engine_available(engine: str) -> bool:
    """Whether ``engine``'s package is installed (MuJoCo is the optional ``mujoco`` extra)."""
    if engine not in ENGINES:
        raise ValueError(f"engine must be one of {', '.join(ENGINES)}, got {engine!r}")
    return importlib.util.find_spec(engine) is not None


def make_validator(engine: str, simulator, protocol=None, cache_dir: Optional[os.PathLike] = None):
    """A lift-and-shake validator of ``simulator``'s grasps in ``engine``.

    Raises:
        ValueError: an unknown engine, or MuJoCo without the ``mujoco`` package.
    """
    if not engine_available(engine):
        raise ValueError(f"engine {engine!r} needs the {engine} package: pip install 'ubotorch[{engine}]'")
    if engine == "mujoco":
        from simulators.dynamic.mujoco_validator import MuJoCoGraspValidator

        return MuJoCoGraspValidator(simulator, protocol, cache_dir)
    from simulators.dynamic.validator import DynamicGraspValidator

    return DynamicGraspValidator(simulator, protocol, cache_dir)

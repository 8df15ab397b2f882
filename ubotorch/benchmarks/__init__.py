"""Benchmarks of ubotorch on the user's machine: ``python -m ubotorch.benchmarks --quick --out DIR``.

Parts (every ratio measured in one process): one BO iteration against BoTorch's LogEI and its
risk-averse ``InputPerturbation`` + qNEI set-up (``iteration``), the cost of UEI over EI
(``acquisition_cost``), grasp evaluations per second (``grasp``), and the committed
reproductions' recorded wall time (``reproduction``). Not collected by pytest (no ``test_``
modules); imported lazily, so ``import ubotorch`` never loads it.
"""
from importlib import import_module

_WHERE = {
    "SIZES": "suite",
    "Size": "suite",
    "run_suite": "suite",
    "IterationSettings": "iteration",
    "METHODS": "iteration",
    "time_iterations": "iteration",
    "acquisition_costs": "acquisition_cost",
    "grasp_speed": "grasp",
    "reproduction_minutes": "reproduction",
    "machine_info": "machine",
}

__all__ = sorted(_WHERE)


def __getattr__(name: str):
    if name not in _WHERE:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    value = getattr(import_module(f"{__name__}.{_WHERE[name]}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))

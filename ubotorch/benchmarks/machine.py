"""The machine a benchmark ran on: CPU model, cores, library versions, threads."""
from __future__ import annotations

import os
import platform
from typing import Any, Dict, Optional

__all__ = ["machine_info", "botorch_version"]


def _cpu_model() -> str:
    """The CPU's model name (``/proc/cpuinfo`` on Linux, ``platform`` elsewhere)."""
    try:
        with open("/proc/cpuinfo") as handle:
            for line in handle:
                if line.lower().startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine() or "unknown"


def botorch_version() -> Optional[str]:
    """BoTorch's version, or None when it is not installed (the comparisons are then skipped)."""
    try:
        import botorch
    except ImportError:
        return None
    return botorch.__version__


def machine_info() -> Dict[str, Any]:
    """What the numbers depend on: CPU, cores, Python, torch, NumPy, SciPy, BoTorch, threads.

    Returns:
        A JSON-ready dict (``botorch`` is None when BoTorch is not installed).
    """
    import numpy
    import scipy
    import torch

    import ubotorch

    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:  # not on Linux
        usable = os.cpu_count()
    return {
        "cpu": _cpu_model(),
        "cores": os.cpu_count(),
        "usable_cores": usable,
        "platform": platform.platform(),
        "python": platform.python_version(),
        "torch": torch.__version__,
        "numpy": numpy.__version__,
        "scipy": scipy.__version__,
        "botorch": botorch_version(),
        "ubotorch": ubotorch.__version__,
        "torch_threads": torch.get_num_threads(),
    }

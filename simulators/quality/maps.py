"""Grasp quality over the (dx, dy) grid of one facet: the landscape the optimiser searches."""

from __future__ import annotations

import os
from typing import Callable, Optional, Tuple

import numpy as np

__all__ = ["quality_grid", "quality_map", "save_quality_map_png"]


def quality_grid(objective: Callable, resolution: int, dims: int = 2) -> np.ndarray:
    """Evaluate ``objective`` on a ``resolution x resolution`` grid of cell centres over ``(dx, dy)``.

    ``Q[i, j] = objective(x)`` with ``x = ((j + 0.5) / n, (i + 0.5) / n, 0.5, ...)``: rows are
    ``dy``, columns ``dx``, and the trailing ``dims − 2`` parameters stay at their neutral 0.5.
    Nothing is caught here: pass a failure-tolerant objective where a failure should score a value.

    Args:
        objective: callable taking a ``(dims,)`` float64 tensor in ``[0, 1]^dims`` and returning a
            number (e.g. ``simulators.GraspObjective``).
        resolution: grid cells per side, ≥ 1.
        dims: length of ``x``, ≥ 2.

    Returns:
        ``resolution x resolution`` float64 array.

    Raises:
        ValueError: naming ``resolution`` or ``dims`` when not an integer in range.
    """
    import torch  # only here: the module itself stays NumPy-only

    if isinstance(resolution, bool) or not isinstance(resolution, int) or resolution < 1:
        raise ValueError(f"resolution must be a positive integer, got {resolution!r}")
    if isinstance(dims, bool) or not isinstance(dims, int) or dims < 2:
        raise ValueError(f"dims must be an integer >= 2, got {dims!r}")
    grid = ((np.arange(resolution) + 0.5) / resolution).tolist()
    tail = [0.5] * (dims - 2)
    return np.array([[float(objective(torch.tensor([dx, dy] + tail, dtype=torch.float64))) for dx in grid]
                     for dy in grid], dtype=np.float64)


def quality_map(simulator, resolution: int = 25, path: Optional[os.PathLike] = None) -> Tuple[np.ndarray, Optional[str]]:
    """The grasp quality of ``simulator`` on ``quality_grid``'s cell centres, optionally as a PNG.

    Args:
        simulator: a ``PyBulletGraspSimulator`` (its ``grasp(x).quality`` is evaluated).
        resolution: grid cells per side (≥ 1).
        path: optional PNG file for ``save_quality_map_png``.

    Returns:
        ``(Q (resolution x resolution), path written or None)``, ``Q`` as ``quality_grid``.
    """
    values = quality_grid(lambda x: simulator.grasp(x).quality, resolution, simulator.dims)
    written = save_quality_map_png(values, path, title=f"{simulator.object_name}, facet {simulator.facet}, "
                                   f"thumb {simulator.thumb}") if path is not None else None
    return values, written


def save_quality_map_png(values: np.ndarray, path: os.PathLike, title: str = "") -> str:
    """Write a heat map of ``values`` (``dy`` rows, ``dx`` columns, both over [0, 1]) as PNG."""
    from matplotlib.figure import Figure  # no pyplot: no global state, no display

    values = np.asarray(values, dtype=float)
    figure = Figure(figsize=(4.6, 4.0), dpi=100)
    axes = figure.add_subplot()
    image = axes.imshow(values, origin="lower", extent=(0, 1, 0, 1), cmap="viridis", vmin=0.0,
                        vmax=max(float(values.max()), 1e-12), interpolation="nearest")
    figure.colorbar(image, ax=axes, label="grasp quality")
    axes.set_xlabel("dx")
    axes.set_ylabel("dy")
    axes.set_title(f"{title}\nmin {values.min():.3f}  max {values.max():.3f}  mean {values.mean():.3f}", fontsize=9)
    figure.tight_layout()
    path = os.fspath(path)
    figure.savefig(path)
    return path

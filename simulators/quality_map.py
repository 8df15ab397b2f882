"""Grasp quality over the (dx, dy) grid of one facet: the landscape the optimiser searches."""

from __future__ import annotations

import os
from typing import Optional, Tuple

import numpy as np

__all__ = ["quality_map", "save_quality_map_png"]


def quality_map(simulator, resolution: int = 25, path: Optional[os.PathLike] = None) -> Tuple[np.ndarray, Optional[str]]:
    """Evaluate the simulator on a ``resolution x resolution`` grid of cell centres.

    ``Q[i, j] = quality(dx = (j + 0.5) / n, dy = (i + 0.5) / n)``; further parameters (``dims > 2``)
    stay at their neutral 0.5.

    Args:
        simulator: a ``PyBulletGraspSimulator``.
        resolution: grid cells per side (≥ 1).
        path: optional PNG file for ``save_quality_map_png``.

    Returns:
        ``(Q (resolution x resolution), path written or None)``.
    """
    if isinstance(resolution, bool) or not isinstance(resolution, int) or resolution < 1:
        raise ValueError(f"resolution must be a positive integer, got {resolution!r}")
    grid = (np.arange(resolution) + 0.5) / resolution
    tail = [0.5] * (simulator.dims - 2)
    values = np.array([[simulator.grasp([dx, dy] + tail).quality for dx in grid] for dy in grid])
    written = save_quality_map_png(values, path, title=f"{simulator.object_name}, facet {simulator.facet}, "
                                   f"thumb {simulator.thumb}") if path is not None else None
    return values, written


def save_quality_map_png(values: np.ndarray, path: os.PathLike, title: str = "") -> str:
    """Write a heat map of ``values`` (``dy`` rows, ``dx`` columns, both over [0, 1]) as PNG."""
    import matplotlib

    matplotlib.use("Agg", force=False)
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

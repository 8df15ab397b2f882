"""The main job's pictures: convergence, the chosen grasp, the facet's quality map."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Dict, Sequence

import numpy as np

from ubotorch.records import EvaluationRecord

from .landscape import Landscape

__all__ = ["plot_convergence", "plot_grasp", "plot_quality_map", "title"]


def title(job) -> str:
    """``object, METHOD, facet f, thumb t, sigma_x`` for the job's figures."""
    simulator = job.objective.simulator
    return (f"{job.options.label}, {job.options.method.upper()}, facet {simulator.facet}, thumb {simulator.thumb}, "
            f"σx = {job.options.input_noise:g}")


def plot_convergence(history: Sequence[EvaluationRecord], n_init: int, path: os.PathLike, title: str) -> None:
    """Quality of every evaluation, best observation so far, incumbent's quality and its UO."""
    from matplotlib.figure import Figure

    # Failed evaluations enter the model as 0 (the protocol's on_failure); the same here. The
    # incumbent is an observed point, logged with the very same coordinates.
    observed = {tuple(r.x): (r.y if r.y is not None else 0.0) for r in history}
    index = np.arange(1, len(history) + 1)
    y = np.array([r.y if r.y is not None else np.nan for r in history], dtype=float)
    failed = np.array([r.failed for r in history])
    best = np.array([np.nan if r.best_observed is None else r.best_observed for r in history], dtype=float)
    incumbent = np.array([np.nan if r.incumbent is None else observed[tuple(r.incumbent)] for r in history])
    uo = np.array([np.nan if r.incumbent_uo is None else r.incumbent_uo for r in history], dtype=float)
    figure = Figure(figsize=(7.5, 4.2), layout="constrained")
    ax = figure.add_subplot()
    ax.plot(index[~failed], y[~failed], ".", color="0.6", label="evaluated quality")
    if failed.any():
        ax.plot(index[failed], np.zeros(failed.sum()), "x", color="C3", label="failed simulation (scored 0)")
    ax.plot(index, best, color="C0", label="best observation so far")
    ax.plot(index, incumbent, color="C2", label="incumbent's observed quality")
    ax.plot(index, uo, color="C2", ls="--", label="incumbent's unscented outcome (predicted)")
    ax.axvline(n_init + 0.5, color="k", lw=0.8, ls=":", label="end of the initial design")
    ax.set_xlabel("evaluation")
    ax.set_ylabel("grasp quality")
    ax.set_title(title)
    ax.grid(alpha=0.3)
    ax.legend(fontsize=8, loc="best")
    figure.savefig(path, dpi=110)


def plot_grasp(job, path: os.PathLike) -> None:
    """The chosen grasp rendered, titled with its quality and its robustness under the noise."""
    import matplotlib.image
    from matplotlib.figure import Figure

    from simulators import render_grasp

    simulator, chosen = job.objective.simulator, job.chosen
    with tempfile.TemporaryDirectory() as scratch:
        picture = render_grasp(simulator.grasp(chosen.x), Path(scratch) / "grasp.png", simulator=simulator)
        image = matplotlib.image.imread(picture)
    r = chosen.robustness
    figure = Figure(figsize=(5.6, 6.2), layout="constrained")
    ax = figure.add_subplot()
    ax.imshow(image)
    ax.set_axis_off()
    name = "UBO incumbent (max unscented outcome)" if job.options.method == "ubo" else "BO incumbent (best observation)"
    ax.set_title(f"{title(job)}\n{name}, x = ({', '.join(f'{v:.3f}' for v in chosen.x)})\n"
                 f"observed quality {chosen.quality:.3f}; over {r['samples']} noisy grasps: mean {r['mean']:.3f}, "
                 f"worst {r['worst']:.3f}, 10% quantile {r['q10']:.3f}, force closure {100 * r['force_closure']:.0f}%",
                 fontsize=8)
    figure.text(0.5, 0.01, "red dots: contact points on the object; blue ticks: contact normals (object -> finger)",
                ha="center", fontsize=8)
    figure.savefig(path, dpi=100)


def plot_quality_map(landscape: Landscape, history: Sequence[EvaluationRecord], points: Dict[str, Sequence[float]],
                     path: os.PathLike, title: str, method: str) -> None:
    """True quality and its expectation under input noise over the facet, with the run on top.

    Args:
        landscape: the facet's grid (``values``, ``expected`` under ``std``).
        history: the loop's records (evaluated points, failures).
        points: ``{"best observation": x, "incumbent": x}`` to mark (normalised), in this order.
        path: PNG file.
        title: figure title.
        method: "ubo" or "bo" (the legend names the run's evaluations).
    """
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    values, expected, std = landscape.values, landscape.expected, landscape.std
    X = np.array([r.x for r in history], dtype=float)
    failed = np.array([r.failed for r in history])
    init = np.array([r.phase == "init" for r in history])
    top = max(float(values.max()), 1e-12)
    figure = Figure(figsize=(11, 4.8), layout="constrained")
    axes = figure.subplots(1, 2)
    safest = np.unravel_index(np.argmax(expected), expected.shape)
    n_rows, n_cols = values.shape
    for ax, grid, name in ((axes[0], values, "true quality q(x)"), (axes[1], expected, f"E q(x + ε), σx = {std:g}")):
        image = ax.imshow(grid, origin="lower", extent=(0, 1, 0, 1), vmin=0.0, vmax=top, cmap="viridis",
                          interpolation="nearest")
        ax.plot(*X[init & ~failed].T, "o", ms=3, mfc="none", mec="w", label="initial design")
        ax.plot(*X[~init & ~failed].T, ".", ms=5, color="k", label=f"{method.upper()} evaluations")
        if failed.any():
            ax.plot(*X[failed].T, "x", color="C3", label="failed simulation")
        # The incumbent last, on top: it often is the best observation.
        for (label, x), marker, colour in zip(points.items(), ("^", "*"), ("C1", "C3")):
            ax.plot(x[0], x[1], marker, ms=13, color=colour, mec="w", label=label)
            ax.add_patch(Circle((x[0], x[1]), 2 * std, fill=False, color=colour, lw=1))
        ax.plot((safest[1] + 0.5) / n_cols, (safest[0] + 0.5) / n_rows, "P", ms=10, color="w", mec="k",
                label="max of E q (grid)")
        ax.set_xlabel("dx")
        ax.set_ylabel("dy")
        ax.set_title(f"{name}  (max {grid.max():.3f})", fontsize=10)
    axes[1].legend(fontsize=7, loc="upper right", framealpha=0.7)
    figure.colorbar(image, ax=axes, label="grasp quality", shrink=0.9)
    figure.suptitle(title + "  (circles: 2σx)", fontsize=10)
    figure.savefig(path, dpi=110)

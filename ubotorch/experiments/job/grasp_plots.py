"""The main job's pictures: convergence, the chosen grasp, the facet's quality map, its lift and shake."""
from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import Dict, Sequence

import numpy as np

from ubotorch.loop.records import EvaluationRecord

from .landscape import Landscape

__all__ = ["plot_convergence", "plot_grasp", "plot_lift_and_shake", "plot_quality_map", "plot_sigma_points",
           "sigma_hand_poses", "title"]


def title(job) -> str:
    """``object, METHOD, facet f, thumb t, sigma_x`` for the job's figures."""
    simulator = job.objective.simulator
    noise = f"σx = {job.options.input_noise:g}" if job.options.noise is None else f"noise {job.options.noise}"
    return (f"{job.options.label}, {job.options.method.upper()}, facet {simulator.facet}, thumb {simulator.thumb}, "
            f"{noise}")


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
    values, expected, std = landscape.values, landscape.expected, landscape.std
    X = np.array([r.x for r in history], dtype=float)
    failed = np.array([r.failed for r in history])
    init = np.array([r.phase == "init" for r in history])
    top = max(float(values.max()), 1e-12)
    figure = Figure(figsize=(11, 4.8), layout="constrained")
    axes = figure.subplots(1, 2)
    safest = np.unravel_index(np.argmax(expected), expected.shape)
    n_rows, n_cols = values.shape
    under = f"σx = {std:g}" if landscape.covariance is None else "physical noise"
    for ax, grid, name in ((axes[0], values, "true quality q(x)"), (axes[1], expected, f"E q(x + ε), {under}")):
        image = ax.imshow(grid, origin="lower", extent=(0, 1, 0, 1), vmin=0.0, vmax=top, cmap="viridis",
                          interpolation="nearest")
        ax.plot(*X[init & ~failed].T, "o", ms=3, mfc="none", mec="w", label="initial design")
        ax.plot(*X[~init & ~failed].T, ".", ms=5, color="k", label=f"{method.upper()} evaluations")
        if failed.any():
            ax.plot(*X[failed].T, "x", color="C3", label="failed simulation")
        # The incumbent last, on top: it often is the best observation.
        for (label, x), marker, colour in zip(points.items(), ("^", "*"), ("C1", "C3")):
            ax.plot(x[0], x[1], marker, ms=13, color=colour, mec="w", label=label)
            ax.add_patch(_two_sigma(x, std, landscape.covariance, colour))
        ax.plot((safest[1] + 0.5) / n_cols, (safest[0] + 0.5) / n_rows, "P", ms=10, color="w", mec="k",
                label="max of E q (grid)")
        ax.set_xlabel("dx")
        ax.set_ylabel("dy")
        ax.set_title(f"{name}  (max {grid.max():.3f})", fontsize=10)
    axes[1].legend(fontsize=7, loc="upper right", framealpha=0.7)
    figure.colorbar(image, ax=axes, label="grasp quality", shrink=0.9)
    figure.suptitle(title + ("  (circles: 2σx)" if landscape.covariance is None else "  (ellipses: 2σ)"), fontsize=10)
    figure.savefig(path, dpi=110)


def _two_sigma(x: Sequence[float], std: float, covariance, colour: str):
    """The 2σ circle of the isotropic noise, or the 2σ ellipse of a 2 x 2 covariance, around ``x``."""
    from matplotlib.patches import Circle, Ellipse

    if covariance is None:
        return Circle((x[0], x[1]), 2 * std, fill=False, color=colour, lw=1)
    variances, axes = np.linalg.eigh(np.asarray(covariance, dtype=float)[:2, :2])
    angle = float(np.degrees(np.arctan2(axes[1, 1], axes[0, 1])))
    width, height = 4 * np.sqrt(variances[::-1])
    return Ellipse((x[0], x[1]), width, height, angle=angle, fill=False, color=colour, lw=1)


def sigma_hand_poses(job) -> np.ndarray:
    """Hand base poses (``P x 4 x 4``, object frame) of the chosen grasp's sigma points, centre first.

    Isotropic noise: the 2d + 1 unscented points of the parameters (sigma_x, reset into the cube)
    through the pose map. Physical noise: the 2·6 + 1 unscented palm perturbations
    ``exp((±√(6+κ) L e_i)^)`` of the palm covariance at the grasp, applied in all six degrees of
    freedom (``simulators.grasp.physical.sigma_point_hand_poses``).
    """
    import torch

    from ubotorch.unscented import UnscentedTransform

    simulator, x = job.objective.simulator, torch.tensor(job.chosen.x, dtype=torch.float64)
    if job.physical is not None:
        from simulators.grasp.physical import sigma_point_hand_poses

        return sigma_point_hand_poses(simulator, job.physical, x)
    dims = len(job.chosen.x)
    box = torch.stack([torch.zeros(dims), torch.ones(dims)]).double()
    rule = UnscentedTransform(dims, std=job.options.input_noise, bounds=box)
    return simulator.pose(rule.sigma_points(x)).numpy()


def plot_sigma_points(job, path: os.PathLike) -> None:
    """The sigma-point hands of the chosen grasp on the object: 3-D view and the facet seen from the hand.

    Each hand is drawn as sticks from the palm centre to the four open fingertips (FK of the open
    hand), the centre point in black; the right panel gives the palm centres and fingertips in
    the facet's coordinates, in mm from the nominal grasp's palm centre, depth as colour.
    """
    import torch
    from matplotlib.figure import Figure

    simulator = job.objective.simulator
    poses = sigma_hand_poses(job)
    hand = simulator.hand
    tips = torch.stack([f[0, :3, 3] for f in hand.fingertip_frames(simulator.synergy.preset.reshape(1, -1)).values()])
    # palm centre and 4 tips in the base link's frame, placed by the links of the poses
    local = torch.cat([hand.palm_frame[:3, 3].reshape(1, 3), tips]).numpy()
    links = simulator.link_pose(poses)
    points = np.einsum("pij,kj->pki", links[:, :3, :3], local) + links[:, None, :3, 3]  # P x 5 x 3
    facet = simulator.obb.facet(simulator.facet)
    axes_uvn = np.stack([facet.u_axis, facet.v_axis, facet.normal])
    uvn = (points - points[0, 0]) @ axes_uvn.T * 1000.0  # mm, from the nominal palm centre
    figure = Figure(figsize=(11, 5), layout="constrained")
    ax3 = figure.add_subplot(1, 2, 1, projection="3d")
    mesh = simulator.mesh
    ax3.plot_trisurf(*mesh.vertices.T, triangles=mesh.faces, color="0.8", alpha=0.35, linewidth=0)
    colours = ["k"] + [f"C{i % 10}" for i in range(len(poses) - 1)]
    for k, (hand_points, colour) in enumerate(zip(points, colours)):
        for tip in hand_points[1:]:
            ax3.plot(*np.stack([hand_points[0], tip]).T, color=colour, lw=2.2 if k == 0 else 0.8)
        ax3.scatter(*hand_points[0], color=colour, s=18 if k == 0 else 6)
    ax3.set_box_aspect(np.ptp(np.concatenate([mesh.vertices, points.reshape(-1, 3)]), axis=0))
    ax3.set_title(f"{len(poses)} sigma-point hands (palm centre -> open fingertips) on the object", fontsize=9)
    ax = figure.add_subplot(1, 2, 2)
    image = None
    for j, marker in enumerate(("o", "^", "s", "D", "v")):
        image = ax.scatter(uvn[:, j, 0], uvn[:, j, 1], c=uvn[:, j, 2], marker=marker, cmap="coolwarm", s=28,
                           edgecolors="k", linewidths=0.3, label="palm centre" if j == 0 else f"fingertip {j}")
    ax.plot(uvn[0, :, 0], uvn[0, :, 1], "k+", ms=12, label="nominal grasp")
    ax.set_aspect("equal")
    ax.set_xlabel("along the facet's u axis (mm)")
    ax.set_ylabel("along the facet's v axis (mm)")
    ax.legend(fontsize=7, loc="best")
    figure.colorbar(image, ax=ax, label="along the facet normal (mm, + away from the object)")
    ax.set_title("the same points on the facet, relative to the nominal palm centre", fontsize=9)
    figure.suptitle(title(job), fontsize=10)
    figure.savefig(path, dpi=100)


def plot_lift_and_shake(job, path: os.PathLike) -> None:
    """The strip of the chosen grasp's own lift-and-shake trial, titled with its noisy trials' success."""
    from simulators.dynamic.render import save_strip

    from ubotorch.experiments.validation.validate import strip_title

    save_strip(job.validation_frames, path, f"{title(job)}\n{strip_title(job.validation)}")

"""``ubotorch grasp``: find a safe grasp for one object, with evidence that it is safe (the main job).

One BO (EI, best observation as the answer) or UBO (unscented EI, unscented-outcome answer) run
on the grasp simulator, in the paper's setting (REFERENCE section 4: 40 LHS + 60 iterations,
sigma_x = 0.03 in the normalised pose space, output noise 1e-4). At the end the chosen grasp
and the best single observation are each re-grasped 100 times under the input noise, so the
safe grasp and the lucky one can be compared side by side.

A simulation that fails (even after ``GraspObjective``'s retry on a fresh PyBullet client) is
recorded in the loop's log and enters the model as quality 0: a grasp that cannot be simulated
is not one to trust. The robustness checks and the quality map score failures 0 likewise.

Files under ``--out`` (default ``out/grasp-<object>-<method>``): ``history.jsonl`` (the loop's
log, continued by ``--resume``), ``job.json`` (the options, checked on resume), ``result.json``,
``convergence.png``, ``grasp.png`` and, for 2 dimensions, ``quality_map.png``.
"""
from __future__ import annotations

import argparse
import json
import os
import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional, Sequence

import numpy as np
import torch

__all__ = [
    "JOB_KEYS", "ZeroOnFailure", "build_objective", "expected_under_noise", "plot_convergence",
    "plot_quality_map", "configure_parser", "main",
]

# Options that define a run: a resumed run must use the same ones (--iters may grow).
_BUILT_IN = ("bottle", "mug", "glass", "drill")  # simulators.OBJECT_NAMES, without importing PyBullet
JOB_KEYS = ("object", "method", "dims", "facet", "thumb", "init", "input_noise", "metric", "seed")
_OUTPUT_NOISE = 1e-4  # the paper's sigma_y (REFERENCE section 4)


class ZeroOnFailure:
    """Wraps an objective so that a failed simulation scores 0 instead of raising (counted)."""

    def __init__(self, objective: Callable[[torch.Tensor], float]) -> None:
        self.objective = objective
        self.failures = 0

    def __call__(self, x: torch.Tensor) -> float:
        """Quality at ``x``, 0.0 if the simulation raises."""
        try:
            return float(self.objective(x))
        except Exception:  # noqa: BLE001 - any simulator failure is a zero-quality grasp
            self.failures += 1
            return 0.0


def build_objective(object_: str, dims: int, facet: Optional[int], thumb: Optional[int], metric: str):
    """The ``GraspObjective`` of the job; a bad object, path or mesh exits before any simulation.

    Raises:
        SystemExit: with a message naming the object and the reason.
    """
    from simulators import GraspObjective

    try:
        return GraspObjective(object_, dims=dims, facet=facet, thumb=thumb, metric=metric)
    except (FileNotFoundError, ValueError) as error:
        raise SystemExit(f"ubotorch grasp: cannot set up a grasp of --object {object_!r}: {error}") from None


def expected_under_noise(values: np.ndarray, std: float) -> np.ndarray:
    """E q(x + eps) on the grid of ``values`` (rows dy, columns dx, cell centres over [0, 1]^2).

    ``q`` is taken constant on each cell; eps ~ N(0, std^2 I) and a coordinate leaving [0, 1]
    is reset to the query's (the robustness protocol), which is independent per coordinate, so
    the expectation is ``K_y Q K_x^T`` with ``K[a, b]`` the probability that a coordinate at cell
    ``a``'s centre lands in cell ``b``, the probability of leaving added to ``K[a, a]``. No
    further simulation is needed.
    """
    from scipy.stats import norm

    def kernel(n: int) -> np.ndarray:
        centres, edges = (np.arange(n) + 0.5) / n, np.arange(n + 1) / n
        if std <= 0:
            return np.eye(n)
        cdf = norm.cdf((edges[None, :] - centres[:, None]) / std)
        matrix = np.diff(cdf, axis=1)
        matrix[np.arange(n), np.arange(n)] += 1.0 - (cdf[:, -1] - cdf[:, 0])
        return matrix

    values = np.asarray(values, dtype=float)
    return kernel(values.shape[0]) @ values @ kernel(values.shape[1]).T


def _observations(history: Sequence[Dict[str, Any]]) -> Dict[tuple, float]:
    # Failed evaluations enter the model as 0 (on_failure=0.0); the same here.
    return {tuple(r["x"]): (r["y"] if r["y"] is not None else 0.0) for r in history}


def _quality_at(observed: Dict[tuple, float], x: Sequence[float]) -> float:
    """Observed quality of the evaluated point nearest ``x`` (the incumbent is one of them)."""
    return observed[min(observed, key=lambda key: sum((a - b) ** 2 for a, b in zip(key, x)))]


def plot_convergence(history: Sequence[Dict[str, Any]], n_init: int, path: os.PathLike, title: str) -> None:
    """Quality of every evaluation, best observation so far, incumbent's quality and its UO."""
    from matplotlib.figure import Figure

    observed = _observations(history)
    index = np.arange(1, len(history) + 1)
    y = np.array([r["y"] if r["y"] is not None else np.nan for r in history], dtype=float)
    failed = np.array([bool(r["failed"]) for r in history])
    best = np.array([np.nan if r["best_observed"] is None else r["best_observed"] for r in history], dtype=float)
    incumbent = np.array([np.nan if r["incumbent"] is None else _quality_at(observed, r["incumbent"]) for r in history])
    uo = np.array([np.nan if r["incumbent_uo"] is None else r["incumbent_uo"] for r in history], dtype=float)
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


def plot_quality_map(values: np.ndarray, expected: np.ndarray, history: Sequence[Dict[str, Any]],
                     points: Dict[str, Sequence[float]], std: float, path: os.PathLike, title: str) -> None:
    """True quality and its expectation under input noise over the facet, with the run on top.

    Args:
        values: grid of true quality (rows dy, columns dx).
        expected: ``expected_under_noise(values, std)``.
        history: the loop's records (evaluated points, failures).
        points: ``{"best observation": x, "incumbent": x}`` to mark (normalised), in this order.
        std: sigma_x, drawn as a 2-sigma circle around the marked points.
        path: PNG file.
        title: figure title.
    """
    from matplotlib.figure import Figure
    from matplotlib.patches import Circle

    X = np.array([r["x"] for r in history], dtype=float)
    failed = np.array([bool(r["failed"]) for r in history])
    init = np.array([r["phase"] == "init" for r in history])
    top = max(float(values.max()), 1e-12)
    figure = Figure(figsize=(11, 4.8), layout="constrained")
    axes = figure.subplots(1, 2)
    safest = np.unravel_index(np.argmax(expected), expected.shape)
    n_rows, n_cols = values.shape
    for ax, grid, name in ((axes[0], values, "true quality q(x)"), (axes[1], expected, f"E q(x + ε), σx = {std:g}")):
        image = ax.imshow(grid, origin="lower", extent=(0, 1, 0, 1), vmin=0.0, vmax=top, cmap="viridis",
                          interpolation="nearest")
        ax.plot(*X[init & ~failed].T, "o", ms=3, mfc="none", mec="w", label="initial design")
        ax.plot(*X[~init & ~failed].T, ".", ms=5, color="k", label="BO evaluations")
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


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Options of ``ubotorch grasp``."""
    parser.add_argument("--object", default="bottle", help="bottle, mug, glass, drill or a mesh file (default: bottle)")
    parser.add_argument("--method", choices=("ubo", "bo"), default="ubo", help="UBO (safe) or plain BO (default: ubo)")
    parser.add_argument("--dims", type=int, choices=range(2, 7), default=2, metavar="2..6",
                        help="pose parameters optimised: dx dy [dz rx ry rz] (default: 2)")
    parser.add_argument("--facet", type=int, default=None, help="OBB facet 0..5 (default: the object's)")
    parser.add_argument("--thumb", type=int, default=None, help="thumb direction 0..3 (default: the object's)")
    parser.add_argument("--init", type=int, default=40, help="initial Latin-hypercube grasps (default: 40)")
    parser.add_argument("--iters", type=int, default=60, help="BO iterations after them (default: 60)")
    parser.add_argument("--input-noise", type=float, default=0.03,
                        help="sigma_x of the pose error, normalised units (default: 0.03)")
    parser.add_argument("--metric", choices=("simox", "ferrari-canny"), default="simox", help="grasp quality")
    parser.add_argument("--seed", type=int, default=0, help="seed of the run (default: 0)")
    parser.add_argument("--out", default=None, help="output folder (default: out/grasp-<object>-<method>)")
    parser.add_argument("--resume", action="store_true", help="continue the run in --out (starts one if there is none)")
    parser.add_argument("--robustness-samples", type=int, default=100,
                        help="noisy grasps for the final robustness check (default: 100)")
    parser.add_argument("--map-resolution", type=int, default=30,
                        help="grid cells per side of quality_map.png, 2-D only; 0: no map (default: 30)")
    parser.add_argument("--quiet", action="store_true", help="no progress bar")


def _job(args: argparse.Namespace) -> Dict[str, Any]:
    return {
        "object": args.object if args.object in _BUILT_IN else os.path.abspath(args.object), "method": args.method,
        "dims": args.dims, "facet": args.facet, "thumb": args.thumb, "init": args.init,
        "input_noise": args.input_noise, "metric": args.metric, "seed": args.seed,
    }


def _prepare_output(args: argparse.Namespace, job: Dict[str, Any]) -> Path:
    """Check ``--out`` against ``--resume`` (cheap, before the simulator is built)."""
    out = Path(args.out)
    history, job_path = out / "history.jsonl", out / "job.json"
    if history.exists() and not args.resume:
        raise SystemExit(f"ubotorch grasp: {history} already exists: use --resume to continue that run, "
                         "or --out for a new one")
    if args.resume and job_path.exists():
        previous = json.loads(job_path.read_text())
        changed = [f"--{k.replace('_', '-')} {previous.get(k)!r} -> {job[k]!r}"
                   for k in JOB_KEYS if previous.get(k) != job[k]]
        if changed:
            raise SystemExit(f"ubotorch grasp: --resume with other options than the run in {out}: {', '.join(changed)}")
    return out


def _describe(x: List[float], observed: float, uo: float, objective, noisy, std: float, samples: int,
              seed: int) -> Dict[str, Any]:
    from scipy.spatial.transform import Rotation

    from ubotorch.evaluation import robustness

    pose = objective.simulator.hand_pose(x)
    figures = robustness(noisy, torch.tensor(x, dtype=torch.float64), std, num_samples=samples, seed=seed)
    return {
        "x": [float(v) for v in x], "hand_pose": pose.tolist(), "quality": float(observed), "predicted_uo": uo,
        "robustness": {**figures, "samples": samples},
        "hand_position_mm": (1000 * pose[:3, 3]).tolist(),
        # A quaternion, not Euler angles: side grasps sit at the Euler singularity (90° pitch).
        "hand_quaternion_xyzw": Rotation.from_matrix(pose[:3, :3]).as_quat().tolist(),
    }


def _table(chosen: Dict[str, Any], best: Dict[str, Any], method: str, names: Sequence[str], std: float) -> str:
    def row(label: str, fn: Callable[[Dict[str, Any]], str]) -> str:
        return f"{label:<26}{fn(chosen):<34}{fn(best)}"

    def vector(values: Sequence[float], fmt: str) -> str:
        return ", ".join(format(v, fmt) for v in values)

    chosen_name = "UBO incumbent (max UO)" if method == "ubo" else "BO incumbent (= best obs.)"
    samples = chosen["robustness"]["samples"]
    lines = [
        row("", lambda d: chosen_name if d is chosen else "best single observation"),
        row(f"parameters ({', '.join(names)})", lambda d: vector(d["x"], ".3f")),
        row("hand position (mm)", lambda d: vector(d["hand_position_mm"], ".1f")),
        row("hand quaternion (xyzw)", lambda d: vector(d["hand_quaternion_xyzw"], ".3f")),
        row("observed quality", lambda d: f"{d['quality']:.4f}"),
        row("predicted UO", lambda d: f"{d['predicted_uo']:.4f}"),
    ]
    for figure in ("mean", "worst", "std"):
        lines.append(row(f"{figure} over {samples} grasps", lambda d, f=figure: f"{d['robustness'][f]:.4f}"))
    lines.append(f"(robustness: the same {samples} pose errors, sigma_x = {std:g}, for both grasps)")
    return "\n".join(lines)


def main(args: argparse.Namespace) -> int:
    """Run (or resume) the job, write its files and print the comparison table."""
    from tqdm.auto import tqdm

    from kinematics import PARAM_NAMES
    from simulators import render_grasp
    from ubotorch.acquisition import UnscentedOutcome
    from ubotorch.experiments.runner import METHODS, derive_seed
    from ubotorch.loop import BayesianOptimizer

    started = time.perf_counter()
    if args.init < 1 or args.iters < 0 or args.robustness_samples < 2 or args.map_resolution < 0:
        raise SystemExit("ubotorch grasp: needs --init >= 1, --iters >= 0, --robustness-samples >= 2, "
                         "--map-resolution >= 0")
    job = _job(args)
    label = args.object if args.object in _BUILT_IN else Path(args.object).stem
    args.out = args.out or os.path.join("out", f"grasp-{label}-{args.method}")
    out = _prepare_output(args, job)
    objective = build_objective(args.object, args.dims, args.facet, args.thumb, args.metric)
    out.mkdir(parents=True, exist_ok=True)
    (out / "job.json").write_text(json.dumps(job, indent=2) + "\n")
    history_path = out / "history.jsonl"
    bounds = torch.stack([torch.zeros(args.dims), torch.ones(args.dims)]).double()
    if history_path.exists():
        optimizer = BayesianOptimizer.resume(history_path)
    else:
        optimizer = BayesianOptimizer(bounds, input_noise_std=args.input_noise, n_init=args.init, seed=args.seed,
                                      noise=_OUTPUT_NOISE, log_path=history_path, on_failure=0.0,
                                      hyperparameters="mcmc", **METHODS[args.method])
    resumed_from = optimizer.num_evaluations
    total = args.init + args.iters
    observed = _observations(optimizer.history)
    bar = tqdm(total=total, initial=min(resumed_from, total), desc=f"{label} {args.method}", unit="grasp",
               disable=args.quiet)

    def callback(_optimizer, record: Dict[str, Any]) -> None:
        observed[tuple(record["x"])] = record["y"] if record["y"] is not None else 0.0
        bar.update(1)
        if record["incumbent"] is not None:
            uo = record["incumbent_uo"]
            bar.set_postfix(quality=f"{_quality_at(observed, record['incumbent']):.4f}",
                            uo="n/a" if uo is None else f"{uo:.4f}", failed=sum(r["failed"] for r in optimizer.history))

    try:
        result = optimizer.run(objective, args.iters, progress=False, callback=callback)
    finally:
        bar.close()
    if not len(result.Y):
        raise SystemExit("ubotorch grasp: every simulation failed; see history.jsonl")

    history = result.history
    x_chosen = result.x_best.tolist()
    x_best = max(observed, key=observed.get)
    with torch.no_grad():
        pair = torch.tensor([x_chosen, list(x_best)], dtype=torch.float64).unsqueeze(-2)
        uo = UnscentedOutcome(optimizer.model, optimizer.transform)(pair)
    noisy = ZeroOnFailure(objective)
    # One seed for both: the two grasps meet the same pose errors.
    seed = derive_seed("grasp-job", args.seed, "robustness")
    common = dict(objective=objective, noisy=noisy, std=args.input_noise, samples=args.robustness_samples, seed=seed)
    chosen = _describe(x_chosen, _quality_at(observed, x_chosen), float(uo[0]), **common)
    best = _describe(list(x_best), observed[x_best], float(uo[1]), **common)
    names = PARAM_NAMES[:args.dims]

    # Read late: a PyBullet error (during the run or the checks) replaces it with a fresh one.
    simulator = objective.simulator
    title = (f"{label}, {args.method.upper()}, facet {simulator.facet}, thumb {simulator.thumb}, "
             f"σx = {args.input_noise:g}")
    plot_convergence(history, args.init, out / "convergence.png", title)
    render_grasp(simulator.grasp(x_chosen), out / "grasp.png", simulator=simulator)
    if args.dims == 2 and args.map_resolution > 0:
        grid = (np.arange(args.map_resolution) + 0.5) / args.map_resolution
        values = np.array([[noisy(torch.tensor([dx, dy])) for dx in grid] for dy in grid])
        points = {"best observation": list(x_best), "incumbent": x_chosen}
        plot_quality_map(values, expected_under_noise(values, args.input_noise), history, points,
                         args.input_noise, out / "quality_map.png", title)

    summary = {
        "object": label, "method": args.method, "job": job, "parameters": list(names),
        "x_best": chosen["x"], "hand_pose": chosen["hand_pose"], "quality": chosen["quality"],
        "predicted_uo": chosen["predicted_uo"], "robustness": chosen["robustness"],
        "hand_position_mm": chosen["hand_position_mm"], "hand_quaternion_xyzw": chosen["hand_quaternion_xyzw"],
        "best_observed": best, "evaluations": len(history),
        "failed": [{"index": r["index"], "error": r["error"]} for r in history if r["failed"]],
        "failed_checks": noisy.failures, "resumed_from": resumed_from,
        # This invocation's wall time (a resumed run counts only what it did itself).
        "seconds": time.perf_counter() - started,
        "hand_pose_frame": "4 x 4 hand base pose in the object's mesh frame (m)",
    }
    (out / "result.json").write_text(json.dumps(summary, indent=2) + "\n")
    failures = f", {len(summary['failed'])} failed simulation(s) scored 0" if summary["failed"] else ""
    print(f"\n{label}: {len(history)} grasps{failures}, {summary['seconds']:.0f} s\n")
    print(_table(chosen, best, args.method, names, args.input_noise))
    maps = ", quality_map.png" if args.dims == 2 and args.map_resolution > 0 else ""
    print(f"\nwritten to {out}/: result.json, history.jsonl, convergence.png, grasp.png{maps}")
    return 0

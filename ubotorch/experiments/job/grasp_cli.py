"""``ubotorch grasp``: find a safe grasp for one object (the main job), from the command line.

Every option is checked first, before the heavy modules load and before any file is written
(``grasp_options``); then :func:`~ubotorch.experiments.job.grasp_job.run_grasp_job` runs the job,
:func:`~ubotorch.experiments.job.grasp_job.write_outputs` writes its files, and the chosen grasp is
printed next to the best single observation under the same pose errors.
"""
from __future__ import annotations

import argparse
import sys
from typing import Any, Callable, Dict, List, Sequence

from simulators.objects.catalog import APPROACHES, MESH_OBJECTS, OBJECT_NAMES
from ubotorch.experiments.cli import UsageError
from .grasp_options import GRASP_METRICS, PLACEMENTS, GraspJobOptions

__all__ = ["configure_parser", "main"]

_DEFAULTS = GraspJobOptions()
_OBJECTS = (*OBJECT_NAMES, *MESH_OBJECTS)


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Options of ``ubotorch grasp``."""
    add = parser.add_argument
    add("--object", default=_DEFAULTS.object, help=f"{', '.join(_OBJECTS)} or a mesh file (default: {_DEFAULTS.object})")
    add("--method", choices=("ubo", "bo"), default=_DEFAULTS.method, help="UBO (safe) or plain BO (default: ubo)")
    add("--dims", type=int, default=_DEFAULTS.dims, metavar="2..6",
        help="pose parameters optimised: dx dy [dz rx ry rz] (default: 2)")
    add("--placement", default=_DEFAULTS.placement, metavar="|".join(PLACEMENTS),
        help="where the hand goes: the object's own placement, or the side-wrap rule read off its bounding box "
             "(palm on a side facet, thumb down, fingers across the narrowest side) (default: default)")
    add("--approach", default=_DEFAULTS.approach, metavar="|".join(APPROACHES),
        help="how the hand reaches the pose: where the parameters put it (the paper's), or from there along "
             "the palm normal until the open hand touches the object (default: fixed)")
    add("--facet", type=int, default=None, help="OBB facet 0..5 (default: the placement's)")
    add("--thumb", type=int, default=None, help="thumb direction 0..3 (default: the placement's)")
    add("--init", type=int, default=_DEFAULTS.init, help=f"initial Latin-hypercube grasps (default: {_DEFAULTS.init})")
    add("--iters", type=int, default=_DEFAULTS.iters, help=f"BO iterations after them (default: {_DEFAULTS.iters})")
    add("--input-noise", type=float, default=_DEFAULTS.input_noise,
        help=f"sigma_x of the pose error, normalised units (default: {_DEFAULTS.input_noise:g})")
    add("--noise", default=None, metavar="MODEL",
        help="physical pose noise instead of --input-noise: joints:0.5deg (encoder noise on the 10 torso and "
             "arm joints, or 10 comma-separated values) or palm:2mm,1deg (palm-frame noise); the robustness "
             "check then applies it in all six degrees of freedom")
    add("--noise-covariance", default=_DEFAULTS.noise_covariance, metavar="centre|per-point",
        help="with --noise: the covariance at the facet centre for every candidate, or each candidate's own "
             "(arm IK per grasp) (default: centre)")
    add("--metric", choices=GRASP_METRICS, default=_DEFAULTS.metric,
        help="grasp quality: Simox's, Ferrari-Canny's epsilon, or the hold margin (how many times the lift and "
             f"shake's loads the grasp resists within the joint torques; the paper's is simox) (default: "
             f"{_DEFAULTS.metric})")
    add("--acquisition", default=None, metavar="NAME",
        help="a registered acquisition instead of the method's (EI for bo, UEI for ubo)")
    add("--plugin", action="append", default=[], metavar="MODULE_OR_FILE",
        help="import a module (dotted path) or a .py file first, which registers acquisitions; repeatable")
    add("--seed", type=int, default=_DEFAULTS.seed, help="seed of the run (default: 0)")
    add("--out", default=None, help="output folder (default: out/grasp-<object>-<method>)")
    add("--resume", action="store_true", help="continue the run in --out (starts one if there is none)")
    add("--robustness-samples", type=int, default=_DEFAULTS.robustness_samples,
        help=f"noisy grasps for the final robustness check (default: {_DEFAULTS.robustness_samples})")
    add("--map-resolution", type=int, default=_DEFAULTS.map_resolution,
        help=f"grid cells per side of quality_map.png, 2-D only; 0: no map (default: {_DEFAULTS.map_resolution})")
    add("--validate", type=int, default=_DEFAULTS.validate, metavar="N",
        help=f"lift-and-shake trials of the chosen grasp under the input noise sigma_x, a dynamic check of "
             f"its robustness; 0: none (default: {_DEFAULTS.validate})")
    add("--quiet", action="store_true", help="no progress output")


def _options(args: argparse.Namespace) -> GraspJobOptions:
    values = {key: value for key, value in vars(args).items() if not key.startswith("_")}
    values["plugins"] = tuple(values.pop("plugin"))
    options = GraspJobOptions(**values)
    problems = options.problems()
    if problems:
        raise UsageError("; ".join(problems))
    return options


def _progress(quiet: bool) -> Callable[[str, int], Callable[[], None]]:
    from tqdm.auto import tqdm

    bars = []

    def step(description: str, total: int) -> Callable[[], None]:
        close()
        bar = tqdm(total=total, desc=description, disable=quiet, leave=True, file=sys.stderr)
        bars.append(bar)
        return lambda: bar.update(1)

    def close() -> None:
        for bar in bars:
            bar.close()

    step.close = close
    return step


def _load_acquisitions(options: GraspJobOptions) -> None:
    from ubotorch.acquisition import get_acquisition, load_entry_point_plugins, load_plugin

    for plugin in options.plugins:
        try:
            load_plugin(plugin)
        except (ImportError, ValueError, OSError) as error:
            raise UsageError(f"--plugin {plugin!r}: {error}") from None
    load_entry_point_plugins()
    if options.acquisition is not None:
        try:
            get_acquisition(options.acquisition)
        except KeyError as error:
            raise UsageError(f"--acquisition: {error.args[0]}") from None


def main(args: argparse.Namespace) -> int:
    """Check the options, run (or resume) the job, write its files, print the comparison."""
    options = _options(args)
    _load_acquisitions(options)
    from .grasp_job import build_objective, run_grasp_job, write_outputs

    try:
        objective = build_objective(options)
    except (FileNotFoundError, ValueError) as error:
        raise UsageError(f"--object {options.object!r}: cannot set up a grasp: {error}") from None
    progress = _progress(options.quiet)
    try:
        job = run_grasp_job(options, objective, progress)
    except RuntimeError as error:
        print(f"ubotorch grasp: {error}", file=sys.stderr)
        return 1
    summary = write_outputs(job, progress)
    progress.close()
    failures = f", {len(summary['failed'])} failed simulation(s) scored 0" if summary["failed"] else ""
    print(f"\n{options.label}: {summary['evaluations']} grasps{failures}, {job.seconds:.0f} s\n")
    from .grasp_margin import cannot_hold_line, dropped_line

    optimised = summary["job"]["metric"] == "hold-margin"  # then the best observation has the largest margin tried
    warning = cannot_hold_line(summary.get("hold_margin"), options.label,
                               summary["best_observed"].get("hold_margin") if optimised else None, summary["evaluations"],
                               summary.get("validation"))
    dropped = dropped_line(summary.get("validation"), summary.get("hold_margin"), options.label)
    for line in (warning, dropped):
        if line:
            print(line + "\n")
    print(_table(summary, options.method))
    maps = ", quality_map.png" if job.landscape is not None else ""
    shaken = ", validation.jsonl, lift_and_shake.png" if job.validation_frames else ""
    print(f"\nwritten to {options.out_dir}/: result.json, history.jsonl, job.json, convergence.png, grasp.png, "
          f"sigma_points.png{maps}{shaken}")
    return 0


def _table(summary: Dict[str, Any], method: str) -> str:
    from .grasp_margin import margin_line

    chosen, best = summary, summary["best_observed"]

    def row(label: str, fn: Callable[[Dict[str, Any]], str]) -> str:
        return f"{label:<40}{fn(chosen):<34}{fn(best)}"

    def vector(values: Sequence[float], fmt: str) -> str:
        return ", ".join(format(v, fmt) for v in values)

    samples = chosen["robustness"]["samples"]
    lines = [
        row("", lambda d: ("UBO incumbent (max UO)" if method == "ubo" else "BO incumbent (= best obs.)")
            if d is chosen else "best single observation"),
        row(f"parameters ({', '.join(summary['parameters'])})", lambda d: vector(d.get("x_best", d.get("x")), ".3f")),
        row("hand position (mm)", lambda d: vector(d["hand_position_mm"], ".1f")),
        row("hand quaternion (xyzw)", lambda d: vector(d["hand_quaternion_xyzw"], ".3f")),
        row("observed quality", lambda d: f"{d['quality']:.4f}"),
        row("predicted UO", lambda d: "n/a" if d["predicted_uo"] is None else f"{d['predicted_uo']:.4f}"),
        row("hold margin (binding load, joint)", lambda d: margin_line(d.get("hold_margin"))),
    ]
    names = {"mean": "mean", "worst": "worst", "std": "std", "q10": "10% quantile", "cvar10": "mean of the worst 10%"}
    for key, name in names.items():
        lines.append(row(f"{name} over {samples} grasps", lambda d, k=key: f"{d['robustness'][k]:.4f}"))
    closure = "resist every load (margin > 0)" if summary["job"]["metric"] == "hold-margin" else "force closure"
    lines.append(row(closure, lambda d: f"{100 * d['robustness']['force_closure']:.0f}% of {samples}"))
    noise = summary["noise"]
    errors = (f"sigma_x = {summary['job']['input_noise']:g}" if noise["model"] == "isotropic"
              else f"{noise['spec']} in all six degrees of freedom")
    lines.append(f"(robustness: the same {samples} pose errors, {errors}, for both grasps)")
    margin = chosen.get("hold_margin") or {}
    if "mass_kg" in margin:
        lines.append(f"(hold margin: how many times the {1000 * margin['mass_kg']:.0f} g object's weight and its peak "
                     f"inertia when lifted and shaken the grasp resists at {margin['joint_torque_Nm']:g} N m per "
                     f"joint; >= 1 holds)")
    return "\n".join(lines + _validation_lines(summary.get("validation")))


def _validation_lines(validation) -> List[str]:
    """The chosen grasp's lift-and-shake trials, under the static figures (none with --validate 0)."""
    if validation is None:
        return []
    if "error" in validation:
        return [f"lift and shake: not run ({validation['error']})"]
    low, high = validation["ci95"]
    trials, protocol = validation["trials"], validation["protocol"]
    share = 100 * validation["success_rate"]
    rate = f"{validation['held']}/{trials} = {share:.0f}% ({100 * low:.0f}-{100 * high:.0f}%)"
    nominal = "held" if validation["nominal"]["held"] else "not held"
    lift, shake = 100 * protocol["lift_height"], protocol["peak_shake_acceleration"]
    return [f"{'lift and shake: the grasp itself':<40}{nominal:<34}not run",
            f"{f'lift and shake: {trials} noisy grasps held':<40}{rate:<34}not run",
            f"(lift and shake: {_noise_words(validation['noise'])}, 95% Wilson interval; held = still in the hand "
            f"after a {lift:.0f} cm lift and a {shake:.1f} m/s^2 shake)"]


def _noise_words(noise) -> str:
    """sigma_x, or the words of a physical noise (a ``--noise`` job's trials)."""
    return noise if isinstance(noise, str) else f"sigma_x = {noise:g}"

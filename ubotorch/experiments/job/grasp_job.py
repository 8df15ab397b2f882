"""The main job as a library: find a safe grasp for one object, with evidence that it is safe.

:func:`run_grasp_job` runs one BO or UBO loop on the grasp simulator in the paper's setting
(``protocols.GRASP``), then re-grasps the chosen grasp and the best single observation under
the same input noise and, for 2 dimensions, evaluates the facet's landscape; with ``--validate N``
it also lifts and shakes the chosen grasp N times under the input noise (``validate``); it
returns a :class:`GraspJobResult`. :func:`write_outputs` writes its files (the layout is in the README):
``result.json``, ``convergence.png``, ``grasp.png``, ``quality_map.png`` and ``lift_and_shake.png``;
``history.jsonl`` (the loop's log), ``validation.jsonl`` (the lift-and-shake trials) and
``job.json`` (the options a ``--resume`` must match) are written as the run goes.
``ubotorch grasp`` (``grasp_cli``) checks the options and prints the comparison.
"""
from __future__ import annotations

import dataclasses
import json
import time
from pathlib import Path
from typing import Any, Callable, Dict, List, Optional

import numpy as np
import torch

from ubotorch.loop.config import PRESETS
from ubotorch.evaluation import perturb
from ubotorch.loop import BayesianOptimizer, Result
from ubotorch.robustness_summary import summarize_robustness
from ubotorch.loop.seeding import derive_seed

from .grasp_options import GraspJobOptions
from .landscape import Landscape, grasp_landscape
from ubotorch.experiments.studies.protocols import GRASP_LOOP

__all__ = ["GraspJobResult", "GraspSummary", "build_objective", "run_grasp_job", "write_outputs"]

Progress = Callable[[str, int], Callable[[], None]]  # (step description, total) -> tick


def _no_progress(description: str, total: int) -> Callable[[], None]:
    return lambda: None


@dataclasses.dataclass
class GraspSummary:
    """One grasp and how it fares under the input noise.

    Attributes:
        x: the normalised pose parameters.
        quality: its observed quality.
        predicted_uo: the model's unscented outcome there.
        robustness: over the noisy re-grasps: mean, worst, std, q10 (10% quantile), cvar10
            (mean of the worst 10%), force_closure (share of grasps in force closure), samples.
        hand_pose: 4 x 4 hand base pose in the object's mesh frame (m).
        hold_margin: its hold margin at the nominal pose (``grasp_margin.hold_record``).
    """

    x: List[float]
    quality: float
    predicted_uo: Optional[float]
    robustness: Dict[str, float]
    hand_pose: List[List[float]]
    hold_margin: Optional[Dict[str, Any]] = None

    def to_dict(self) -> Dict[str, Any]:
        """JSON form, with the hand position (mm) and quaternion (xyzw) spelled out."""
        from scipy.spatial.transform import Rotation

        pose = np.array(self.hand_pose)
        return {**dataclasses.asdict(self), "hand_position_mm": (1000 * pose[:3, 3]).tolist(),
                # A quaternion, not Euler angles: side grasps sit at the Euler singularity (90° pitch).
                "hand_quaternion_xyzw": Rotation.from_matrix(pose[:3, :3]).as_quat().tolist()}


@dataclasses.dataclass
class GraspJobResult:
    """What one job found (see the module docstring); ``physical`` is the physical noise model
    (``kinematics.noise.PhysicalInputNoise``) of a ``--noise`` job, else None; ``validation`` the
    lift-and-shake summary of the chosen grasp (None with ``--validate 0``; ``{"error"}`` when the
    object cannot be made a dynamic body) and ``validation_frames`` the pictures of its own trial."""

    options: GraspJobOptions
    run: Result
    chosen: GraspSummary
    best: GraspSummary
    objective: Any
    landscape: Optional[Landscape]
    resumed_from: int
    seconds: float
    physical: Optional[Any] = None
    validation: Optional[Dict[str, Any]] = None
    validation_frames: Optional[List[Any]] = None


def build_objective(options: GraspJobOptions):
    """The job's ``GraspObjective``; a bad mesh raises ``ValueError``/``FileNotFoundError`` here."""
    from simulators import GraspObjective

    placement = None
    if options.placement == "side-wrap":
        from simulators.objects.placement_rules import side_wrap_for

        placement = side_wrap_for(options.object)
    return GraspObjective(options.object, dims=options.dims, placement=placement, facet=options.facet,
                          thumb=options.thumb, metric=options.metric, approach=options.approach)


def physical_model(options: GraspJobOptions, objective):
    """The ``--noise`` model of the job's simulator (None without ``--noise``)."""
    if options.noise is None:
        return None
    from simulators.grasp.physical import physical_noise

    return physical_noise(objective.simulator, options.noise, per_point=options.noise_covariance == "per-point")


def _loop_covariance(physical):
    """What the loop's unscented transform uses: None (isotropic), the centre's d x d, or the model."""
    if physical is None:
        return None
    return physical if physical.per_point else physical.centre_covariance


def _optimizer(options: GraspJobOptions, log: Path, physical=None) -> BayesianOptimizer:
    covariance = _loop_covariance(physical)
    if log.exists():
        return BayesianOptimizer.resume(log, input_covariance=covariance)
    config = PRESETS[options.method].replace(
        **{**GRASP_LOOP, "n_init": options.init, "input_noise_std": options.input_noise, "seed": options.seed})
    if options.acquisition is not None:
        config = config.replace(acquisition=options.acquisition)
    bounds = torch.stack([torch.zeros(options.dims), torch.ones(options.dims)]).double()
    return BayesianOptimizer(bounds, config, log_path=log, input_covariance=covariance)


def _summary(objective, x: List[float], quality: float, uo: Optional[float], options: GraspJobOptions,
             tick: Callable[[], None], physical=None) -> GraspSummary:
    """Re-grasp ``x`` under the noise; both grasps meet the same pose errors (one seed).

    With a physical noise model the errors are 6-DoF palm perturbations (``physical_robustness``).
    """
    seed = derive_seed("grasp-job", options.seed, "robustness")
    pose = objective.simulator.hand_pose(x)
    if physical is not None:
        from ubotorch.experiments.studies.physical import physical_robustness

        figures = physical_robustness(objective, torch.tensor(x, dtype=torch.float64), physical,
                                      options.robustness_samples, seed, float(GRASP_LOOP["on_failure"]), tick)
        return GraspSummary([float(v) for v in x], float(quality), uo, figures, np.asarray(pose).tolist())
    from simulators import score_grasps

    samples = perturb(torch.tensor(x, dtype=torch.float64), options.input_noise, options.robustness_samples, seed)
    grasps = score_grasps(objective.grasp, samples, float(GRASP_LOOP["on_failure"]), tick)
    figures = summarize_robustness(grasps["values"], grasps["force_closure"], grasps["failed"])
    return GraspSummary([float(v) for v in x], float(quality), uo, figures, np.asarray(pose).tolist())


def run_grasp_job(options: GraspJobOptions, objective, progress: Progress = _no_progress) -> GraspJobResult:
    """Run (or resume) the job in ``options.out_dir``: loop, robustness checks, landscape."""
    started, out = time.perf_counter(), options.out_dir
    out.mkdir(parents=True, exist_ok=True)
    (out / "job.json").write_text(json.dumps(options.job(), indent=2) + "\n")
    physical = physical_model(options, objective)
    optimizer = _optimizer(options, out / "history.jsonl", physical)
    resumed_from = optimizer.num_evaluations
    tick = progress(f"{options.label} {options.method}: grasps", options.init + options.iters)
    for _ in range(min(resumed_from, options.init + options.iters)):
        tick()
    run = optimizer.run(objective, options.iters, progress=False, callback=lambda _o, _r: tick())
    if not len(run.Y):
        raise RuntimeError("every simulation failed; see history.jsonl")
    outcomes = run.unscented_outcomes
    tick = progress(f"robustness: 2 x {options.robustness_samples} noisy grasps", 2 * options.robustness_samples)
    picked = [_summary(objective, run.X[i].tolist(), float(run.Y[i]), None if outcomes is None else float(outcomes[i]),
                       options, tick, physical) for i in (run.incumbent_index, run.best_index)]
    from .grasp_margin import hold_record

    for summary in picked:
        summary.hold_margin = hold_record(objective, summary.x)
    landscape = None
    if options.dims == 2 and options.map_resolution > 0:
        tick = progress("quality map", options.map_resolution ** 2)
        landscape = grasp_landscape(objective, options.map_resolution, options.input_noise, tick=tick,
                                    **_map_noise(options, physical))
    validation, frames = None, None
    if options.validate > 0:
        tick = progress(f"lift and shake: {options.validate} noisy grasps", options.validate)
        validation, frames = validate_chosen(objective, picked[0].x, options, tick, physical)
    return GraspJobResult(options, run, picked[0], picked[1], objective, landscape, resumed_from,
                          time.perf_counter() - started, physical, validation, frames)


def _map_noise(options: GraspJobOptions, physical) -> Dict[str, Any]:
    """The quality map's noise: sigma_x, or a ``--noise`` job's parameter covariance at the facet
    centre (the map's cells share one kernel; with ``per-point`` too, said so in its record)."""
    if physical is None:
        return {"noise": f"isotropic sigma_x = {options.input_noise:g}"}
    return {"covariance": physical.centre_covariance.numpy(),
            "noise": f"--noise {options.noise}: the parameter covariance at the facet centre"}


def validate_chosen(objective, x: List[float], options: GraspJobOptions, tick: Callable[[], None], physical=None):
    """``(summary, pictures)`` of ``options.validate`` lift-and-shake trials of ``x`` under the job's noise.

    Under sigma_x, or with a physical noise model (``--noise``) under its 6-DoF palm errors
    (``validation.physical_trials.PhysicalTrials``, the robustness check's model).

    The trials go to ``validation.jsonl`` as they finish (a resumed job keeps those of the same
    answer; another answer starts the file afresh) and use the seeds ``ubotorch validate`` uses
    for this folder with the job's ``--seed``, so that it can extend them. A mesh that cannot
    be a dynamic body gives ``({"error": message}, None)``: the job's other results stand.
    """
    from simulators import DynamicGraspValidator

    from ubotorch.experiments.validation.validate import TRIALS_FILE, validate_answer

    from ubotorch.experiments.validation.physical_trials import PhysicalTrials

    try:
        validator = DynamicGraspValidator(objective.simulator)
    except ValueError as error:
        return {"error": str(error)}, None
    try:
        perturbation = None if physical is None else PhysicalTrials(physical, options.noise)
        summary = validate_answer(validator, x, options.input_noise if physical is None else perturbation.noise,
                                  options.validate, derive_seed("validate", options.label, options.seed),
                                  options.out_dir / TRIALS_FILE, tick, restart=True, pictures=True,
                                  perturbation=perturbation)
        return {**summary, "seed": options.seed}, list(validator.frames)
    finally:
        validator.close()


def write_outputs(job: GraspJobResult, progress: Progress = _no_progress) -> Dict[str, Any]:
    """Write ``result.json`` and the pictures into the job's folder; returns the JSON written."""
    from . import grasp_plots

    options, out, run = job.options, job.options.out_dir, job.run
    tick = progress("pictures", 3 + (job.landscape is not None) + bool(job.validation_frames))
    title = grasp_plots.title(job)
    grasp_plots.plot_convergence(run.history, options.init, out / "convergence.png", title)
    tick()
    grasp_plots.plot_grasp(job, out / "grasp.png")
    tick()
    grasp_plots.plot_sigma_points(job, out / "sigma_points.png")
    tick()
    if job.landscape is not None:
        points = {"best observation": job.best.x, "incumbent": job.chosen.x}
        grasp_plots.plot_quality_map(job.landscape, run.history, points, out / "quality_map.png", title,
                                     options.method)
        tick()
    if job.validation_frames:
        grasp_plots.plot_lift_and_shake(job, out / "lift_and_shake.png")
        tick()
    summary = _result_json(job)
    (out / "result.json").write_text(json.dumps(summary, indent=2) + "\n")
    return summary


def _result_json(job: GraspJobResult) -> Dict[str, Any]:
    from kinematics import PARAM_NAMES

    options, run, chosen = job.options, job.run, job.chosen.to_dict()
    landscape = job.landscape
    return {
        "object": options.label, "method": options.method, "job": options.job(),
        "acquisition": options.acquisition or PRESETS[options.method].acquisition,
        "parameters": list(PARAM_NAMES[:options.dims]), "x_best": chosen.pop("x"), **chosen,
        "best_observed": job.best.to_dict(),
        "evaluations": len(run.history), "failed": [{"index": r.index, "error": r.error} for r in run.failures],
        "failed_checks": job.chosen.robustness["failed"] + job.best.robustness["failed"],
        "resumed_from": job.resumed_from,
        # This invocation's wall time (a resumed run counts only what it did itself).
        "seconds": job.seconds,
        "robust_optimum": None if landscape is None else {
            "x": landscape.robust_optimum, "expected_quality": landscape.robust_optimum_value,
            "resolution": landscape.resolution, "failed_cells": landscape.failures, "noise": landscape.noise,
            "parameter_covariance": None if landscape.covariance is None else landscape.covariance.tolist()},
        "hand_pose_frame": "4 x 4 hand base pose in the object's mesh frame (m)",
        "noise": noise_record(job),
        # The chosen grasp's lift-and-shake trials (ubotorch.experiments.validation.validate); None: --validate 0.
        "validation": job.validation,
    }


def noise_record(job: GraspJobResult) -> Dict[str, Any]:
    """The noise model and the covariance the loop used (``result.json``'s ``noise``).

    Isotropic: ``sigma_x`` and ``sigma_x² I``. Physical: the model, the arm (robot, nominal
    posture), the palm covariance at the facet centre (mm², mm·deg, deg²) and the parameter
    covariance there (what the loop's unscented transform used for every candidate, or at the
    centre when it used each candidate's own), and the same at the chosen grasp. Both say what
    noise each figure used: ``robustness_noise``, ``quality_map_noise``, ``lift_and_shake_noise``.
    """
    options = job.options
    if job.physical is None:
        sigma = options.input_noise
        return {"model": "isotropic", "input_noise_std": sigma,
                "parameter_covariance": (sigma ** 2 * np.eye(options.dims)).tolist(),
                "robustness_noise": "isotropic sigma_x on the parameters", **_figure_noise(job)}
    from kinematics.arm import NOMINAL_POSTURE_DEG
    from kinematics.noise_spec import parse_noise

    model = job.physical
    scale = np.array([1e3] * 3 + [180.0 / np.pi] * 3)
    centre, chosen = model.centre.reshape(1, -1), torch.tensor([job.chosen.x], dtype=torch.float64)
    with torch.no_grad():
        palm = model.palm_covariance(centre)[0].numpy() * np.outer(scale, scale)
        at_chosen = model.palm_covariance(chosen)[0].numpy() * np.outer(scale, scale)
        chosen_cov = model.covariance_at(chosen)[0].numpy()
    record = {**parse_noise(options.noise).to_dict(), "covariance_used": options.noise_covariance,
              "palm_frame": "l_hand_dh_frame = the hand model's palm frame: x to the fingers, palm along -z",
              "palm_covariance_units": "mm^2, mm*deg, deg^2 for (x, y, z, rx, ry, rz)",
              "palm_covariance_at_centre": palm.tolist(),
              "palm_std_at_centre": np.sqrt(np.diag(palm)).tolist(),
              "parameter_covariance": model.centre_covariance.numpy().tolist(),
              "parameter_std": np.sqrt(np.diag(model.centre_covariance.numpy())).tolist(),
              "palm_covariance_at_chosen": at_chosen.tolist(),
              "parameter_covariance_at_chosen": chosen_cov.tolist(),
              "rotation_length_m": model.length,
              "robustness_noise": "physical, all six degrees of freedom (exact FK of the sampled joints)"
              if model.arm is not None else "physical, all six degrees of freedom (palm twists)"}
    if model.arm is not None:
        joints, residual = model.configuration(chosen)
        record.update(robot=model.arm.model, nominal_posture_deg=list(NOMINAL_POSTURE_DEG),
                      chosen_posture_deg=np.degrees(joints[0].numpy()).tolist(),
                      chosen_ik_residual=float(residual[0]))
    return {**record, **_figure_noise(job)}


def _figure_noise(job: GraspJobResult) -> Dict[str, Optional[str]]:
    """The noise of the quality map's expectation and of the lift-and-shake trials (None: not made)."""
    validation = job.validation if job.validation and "error" not in job.validation else None
    noise = None if validation is None else validation["noise"]
    return {"quality_map_noise": None if job.landscape is None else job.landscape.noise,
            "lift_and_shake_noise": noise if isinstance(noise, str) or noise is None else f"isotropic sigma_x = {noise:g}"}

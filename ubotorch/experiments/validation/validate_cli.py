"""``ubotorch validate``: lift-and-shake validation of a main job's answer or of a reproduction's answers.

``PATH`` is a main job's folder (or its ``result.json``) or a reproduction folder (``runs/``);
``ubotorch.experiments.validation.validate`` says what is run and written. Every option is checked before
the simulation modules load and before any file is written. A usage error is reported by this
command's own parser (argparse's ``error``: the usage line, one line naming the option, exit
status 2), as ``ubotorch.experiments.cli`` reports its ``UsageError``.
"""
from __future__ import annotations

import argparse
import math
import os
import sys
from pathlib import Path
from typing import Any, Dict, List, Optional, Tuple

__all__ = ["configure_parser", "main"]


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Options of ``ubotorch validate``."""
    add = parser.add_argument
    add("path", metavar="RESULT_OR_RUN_FOLDER",
        help="a ubotorch grasp output folder (or its result.json), a reproduction folder such as results/grasp, "
             "'calibrate': the PyBullet / MuJoCo cross-check of the trial, written to --out (a .json file), or "
             "'metrics': how well each static metric predicts the held rate, written to the --out folder, or 'strips': "
             "pictures of the grasps on which the two engines disagree, from the cross-check file --out")
    add("--trials", type=int, default=20, help="lift-and-shake trials per answer (default: 20)")
    add("--noise", type=float, default=None, metavar="SIGMA",
        help="input noise sigma_x in normalised units (default: the job's or each run's, 0.03 in the paper)")
    add("--seed", type=int, default=None,
        help="seeds the perturbations (default: the job's --seed, so that the job's own trials are reused; 0 for "
             "a reproduction)")
    add("--out", default=None, help="folder of the files written (default: the input folder)")
    add("--no-pictures", action="store_true", help="no lift_and_shake.png (main-job input only)")
    add("--protocol", action="append", default=[], metavar="FIELD=VALUE",
        help="change a constant of the lift-and-shake protocol (simulators.LiftAndShake), e.g. joint_torque=0.4; "
             "repeatable")
    add("--engine", choices=("pybullet", "mujoco"), default="pybullet",
        help="physics engine of the trials (default: pybullet; mujoco needs the mujoco extra and draws no pictures)")
    add("--grasps", type=int, default=60, help="calibrate, metrics: grasps per object (calibrate: across the "
                                               "static-quality range; metrics: uniform over the facet) (default: 60); "
                                               "strips: the strips drawn")
    add("--objects", default=None, help="calibrate, metrics: comma-separated objects (default: glass, mug, bunny, "
                                        "carton, bottle, drill)")
    add("--workers", type=int, default=1, help="metrics: worker processes, one object each at a time; a reproduction "
                                               "folder: processes validating its answers (default: 1)")
    add("--quiet", action="store_true", help="no progress output")
    parser.set_defaults(_parser=parser)


def _protocol(overrides: List[str]):
    """``LiftAndShake`` with the ``FIELD=VALUE`` overrides (None: none given), or a message naming the bad one."""
    if not overrides:
        return None, None
    from simulators.dynamic.lift_and_shake import LiftAndShake, parse_override

    try:
        return LiftAndShake(**dict(parse_override(item) for item in overrides)), None
    except ValueError as error:
        return None, f"--protocol {error}"


def _kind(path: Path) -> Tuple[Optional[str], Optional[Path], Optional[str]]:
    """``("result", result.json, None)``, ``("runs", folder, None)`` or ``(None, None, problem)``."""
    if not path.exists():
        return None, None, f"{str(path)!r} does not exist"
    if path.is_file():
        return ("result", path, None) if path.suffix == ".json" else (None, None, f"{str(path)!r} is not a result.json")
    if (path / "result.json").is_file():
        return "result", path / "result.json", None
    from ubotorch.experiments.framework.runs import run_file_paths

    if (path / "runs").is_dir() and run_file_paths(path):
        return "runs", path, None
    return None, None, (f"{str(path)!r} is neither a ubotorch grasp output (result.json) nor a reproduction folder "
                        f"(runs/*.jsonl)")


def _problems(args: argparse.Namespace) -> List[str]:
    problems = []
    if args.trials < 1:
        problems.append(f"--trials must be >= 1, got {args.trials}")
    if args.workers < 1:
        problems.append(f"--workers must be >= 1, got {args.workers}")
    if args.noise is not None and not (math.isfinite(args.noise) and args.noise >= 0):
        problems.append(f"--noise must be a finite number >= 0, got {args.noise}")
    if args.out is not None:
        out = Path(args.out)
        ancestor = out
        while not ancestor.exists():
            ancestor = ancestor.parent
        if out.exists() and not out.is_dir():
            problems.append(f"--out {str(out)!r} is a file, not a folder")
        elif not os.access(ancestor, os.W_OK | os.X_OK):
            problems.append(f"--out {str(out)!r} cannot be created ({ancestor} is not a writable folder)")
    return problems


def _bar(quiet: bool):
    from tqdm.auto import tqdm

    bars = []

    def progress(description: str, total: int):
        bar = tqdm(total=total, desc=description, disable=quiet, leave=True, file=sys.stderr)
        bars.append(bar)
        return lambda: bar.update(1)

    return progress, lambda: [bar.close() for bar in bars]


def _needs_mujoco(what: str) -> List[str]:
    """``[message]`` when the MuJoCo package that ``what`` needs is missing, else ``[]``."""
    from simulators.dynamic.engines import engine_available

    return [] if engine_available("mujoco") else [f"{what} needs MuJoCo: pip install 'ubotorch[mujoco]'"]


def _calibrate(args: argparse.Namespace, protocol) -> int:
    """``ubotorch validate calibrate --out FILE.json``: the engine cross-check."""
    fail = args._parser.error
    problems = [] if args.grasps >= 1 else [f"--grasps must be >= 1, got {args.grasps}"]
    if args.out is None or not str(args.out).endswith(".json"):
        problems.append(f"calibrate needs --out FILE.json, got {args.out!r}")
    problems += _needs_mujoco("calibrate")
    if problems:
        fail("; ".join(problems))
    from ubotorch.experiments.validation.calibrate import calibrate

    progress, close = _bar(args.quiet)
    objects = [name.strip() for name in args.objects.split(",")] if args.objects else None
    try:
        summary = calibrate(args.out, args.grasps, objects, 0 if args.seed is None else args.seed, protocol,
                            progress=progress)
    except ValueError as error:
        close()
        fail(str(error))
    close()
    rho = summary["rank_correlation"]
    lines = [f"{name}: {entry['grasps']} grasps, agreement "
             f"{'n/a' if entry['agreement'] is None else format(100 * entry['agreement'], '.1f') + ' %'}"
             + (f", held pybullet {entry['held']['pybullet']} / mujoco {entry['held']['mujoco']}" if entry["grasps"] else "")
             for name, entry in {**summary["classes"], **summary["objects"]}.items()]
    lines.append(f"all: {summary['grasps_per_object']} grasps per object, agreement "
                 f"{100 * (summary['agreement'] or 0):.1f} %, rank correlation of the slips "
                 f"{'n/a' if rho is None else format(rho, '+.2f')}; written to {args.out}")
    print("\n".join(lines))
    return 0


def _metrics(args: argparse.Namespace, protocol) -> int:
    """``ubotorch validate metrics --out FOLDER``: each static metric against the held rate."""
    from ubotorch.experiments.validation.metric_check import OBJECTS, MetricCheckInputError, metric_check

    fail = args._parser.error
    objects = [name.strip() for name in args.objects.split(",")] if args.objects else list(OBJECTS)
    problems = [f"--{name} must be >= 1, got {value}" for name, value in
                (("grasps", args.grasps), ("trials", args.trials), ("workers", args.workers)) if value < 1]
    problems += [] if args.noise is None or args.noise >= 0 else [f"--noise must be >= 0, got {args.noise}"]
    problems += [f"--objects must be among {', '.join(OBJECTS)}, got {name!r}" for name in objects if name not in OBJECTS]
    if args.out is None or Path(args.out).suffix:
        problems.append(f"metrics needs --out FOLDER, got {args.out!r}")
    if problems:
        fail("; ".join(problems))
    try:
        summary = metric_check(args.out, args.grasps, args.trials, 0.03 if args.noise is None else args.noise,
                               0 if args.seed is None else args.seed, objects, args.workers, protocol)
    except MetricCheckInputError as error:
        fail(str(error))
    for name, entry in summary["objects"].items():
        cells = ", ".join(f"{m} {_number(entry['spearman'][m])} / {_number(entry['auroc'][m])}"
                          for m in summary["metrics"])
        print(f"{name}: {entry['grasps']} grasps, {entry['holding']} hold; Spearman / AUROC: {cells}")
    print(f"written to {args.out}/metrics.json")
    return 0


def _strips(args: argparse.Namespace) -> int:
    """``ubotorch validate strips --out CALIBRATION.json``: the two engines' pictures where they disagree."""
    fail = args._parser.error
    problems = [] if args.grasps >= 1 else [f"--grasps must be >= 1, got {args.grasps}"]
    if args.out is None or not Path(args.out).is_file():
        problems.append(f"strips needs --out CALIBRATION.json, an existing cross-check file, got {args.out!r}")
    os.environ.setdefault("MUJOCO_GL", "egl")  # before mujoco is imported: pictures without a display
    problems += _needs_mujoco("strips")
    if problems:
        fail("; ".join(problems))
    from ubotorch.experiments.validation.engine_strips import disagreement_strips

    progress, close = _bar(args.quiet)
    try:
        summary = disagreement_strips(args.out, args.grasps, progress=progress)
    except (ValueError, RuntimeError, KeyError) as error:
        close()
        fail(f"strips: {error}")
    close()
    for strip in summary["strips"]:
        verdicts = ", ".join(f"{engine} {'held' if strip[engine]['held'] else 'dropped'}" for engine in ("pybullet", "mujoco"))
        print(f"{strip['object']} grasp {strip['index']}: {verdicts} -> {strip['file']}")
    print(f"written beside {args.out}: disagreements.json, disagreements/")
    return 0


def _number(value) -> str:
    return "n/a" if value is None else f"{value:.2f}"


def main(args: argparse.Namespace) -> int:
    """Check the options and the input, validate, print the success rates."""
    fail = args._parser.error
    if args.path == "strips" and not Path(args.path).exists():
        return _strips(args)
    if args.path in ("calibrate", "metrics") and not Path(args.path).exists():
        protocol, protocol_problem = _protocol(args.protocol)
        if protocol_problem:
            fail(protocol_problem)
        return _calibrate(args, protocol) if args.path == "calibrate" else _metrics(args, protocol)
    kind, source, problem = _kind(Path(args.path))
    problems = ([f"RESULT_OR_RUN_FOLDER {problem}"] if problem else []) + _problems(args)
    protocol, protocol_problem = _protocol(args.protocol)
    if protocol_problem:
        problems.append(protocol_problem)
    if args.engine == "mujoco":
        problems += _needs_mujoco("--engine mujoco")
    if problems:
        fail("; ".join(problems))
    from .validate import ValidationInputError, validate_result, validate_runs

    progress, close = _bar(args.quiet)
    try:
        if kind == "result":
            summary = validate_result(source, args.trials, args.noise, args.seed, args.out,
                                      pictures=not args.no_pictures, tick=progress("lift and shake", args.trials),
                                      protocol=protocol, engine=args.engine)
        else:
            summary = validate_runs(source, args.trials, args.noise, args.seed, args.out, progress, protocol=protocol,
                                    engine=args.engine, workers=args.workers)
    except ValidationInputError as error:
        close()
        fail(str(error))
    close()
    out = Path(args.out) if args.out is not None else (source.parent if kind == "result" else source)
    print(_result_lines(summary, out) if kind == "result" else _runs_lines(summary, out))
    return 0


def _rate(held: int, trials: int, ci) -> str:
    return f"{held}/{trials} held = {100 * held / trials:.0f} % (95 % Wilson CI {100 * ci[0]:.0f}-{100 * ci[1]:.0f} %)"


def _result_lines(summary: Dict[str, Any], out: Path) -> str:
    nominal = "held" if summary["nominal"]["held"] else "not held"
    r = summary["correlation"]
    lines = [f"{summary['object']} {str(summary.get('method') or '').upper()} answer "
             f"x = ({', '.join(f'{v:.3f}' for v in summary['x'])}), {summary['mass_kg'] * 1000:.0f} g: "
             f"itself {nominal}; under sigma_x = {summary['noise']:g}: "
             f"{_rate(summary['held'], summary['trials'], summary['ci95'])}",
             f"static quality of the same trials: mean {summary['static_quality_mean']:.4f}, force closure "
             f"{100 * summary['force_closure']:.0f} %; correlation with success "
             f"{'n/a (constant)' if r is None else f'{r:+.2f}'}"
             + (f"; {summary['failed_simulations']} failed simulation(s)" if summary["failed_simulations"] else ""),
             f"written to {out}/: validation.jsonl, validation.json"
             + (", lift_and_shake.png" if "picture" in summary else "")]
    return "\n".join(lines)


def _runs_lines(summary: Dict[str, Any], out: Path) -> str:
    lines = []
    for problem, entry in summary["problems"].items():
        rates = ", ".join(f"{method.upper()} {100 * m['mean']:.0f} % ({len(m['runs'])} runs)"
                          for method, m in sorted(entry["methods"].items()))
        test = entry.get("ubo_vs_bo")
        paired = "" if not test else (f"; UBO - BO {100 * (test['mean_difference'] or 0):+.0f} points over "
                                      f"{test['pairs']} pairs, Wilcoxon p = "
                                      f"{'n/a' if test['wilcoxon_p'] is None else format(test['wilcoxon_p'], '.3g')}")
        lines.append(f"{problem}: held {rates}{paired}")
    if summary["skipped"]:
        lines.append("skipped (not grasp problems): " + ", ".join(summary["skipped"]))
    lines.append(f"written to {out}/: validation/<run>.jsonl, validation.json, validation.png "
                 f"({summary['trials']} trials per answer)")
    return "\n".join(lines)

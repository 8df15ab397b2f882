"""The grasp-physics sections of the study pages: the lift-and-shake check, its referee, the metrics, the placements.

Each ``*_section`` takes a results folder and returns Markdown lines (empty when its file is not
there); each ``*_table`` takes the parsed JSON of one committed file.
:mod:`ubotorch.experiments.reporting.study_pages` puts the sections on the pages.
"""
from __future__ import annotations

from pathlib import Path
from typing import Any, Dict, List, Optional

from .study_tables import format_number, format_p, read_json

__all__ = ["METRIC_COLUMNS", "disagreement_table", "engine_agreement_table", "lift_and_shake_section",
           "metric_check_section", "metric_table", "placement_comparison_section", "placement_rule_section",
           "placement_rule_table",
           "solver_settings_section", "solver_settings_table", "sweep_table"]


def lift_and_shake_section(folder: Path) -> List[str]:
    calibration, sweep = read_json(folder, "calibration.json"), read_json(folder, "sweep.json")
    lines = []
    if calibration is not None:
        seconds = calibration["seconds_per_trial"]
        lines += ["## The two engines", "",
                  f"Held or dropped by {' and by '.join(calibration['engines'])} on the same grasps "
                  f"({calibration['grasps_per_object']} per object, {calibration['selection']}; `calibration.json`). "
                  "Seconds of CPU per trial: " + ", ".join(f"{k} {v:.2f}" for k, v in seconds.items()) + ".", "",
                  *engine_agreement_table(calibration), ""]
    disagreements = read_json(folder, "disagreements.json")
    if disagreements is not None:
        lines += ["## Where the engines disagree", "",
                  f"{len(disagreements['strips'])} of the grasps on which the engines disagree, each trial simulated "
                  "again in both engines with pictures at the same times from the same camera (`ubotorch validate "
                  "strips`, `disagreements.json`): PyBullet's pictures above MuJoCo's. What the pictures show, and "
                  "which engine's behaviour is right, is in the notes (`docs/notes/engine_disagreements.md`).", "",
                  *disagreement_table(disagreements), ""]
    if sweep is not None:
        lines += ["## Sweeps of the protocol", "",
                  f"{sweep['trials']} noisy trials (sigma_x = {sweep['noise']}) of one answer per setting, the other "
                  "constants at their defaults (`sweep.json`).", "", *sweep_table(sweep), ""]
    return lines


def metric_check_section(folder: Path) -> List[str]:
    check = read_json(folder, "metrics.json")
    if check is None:
        return []
    trials = sorted({entry["trials_per_grasp"] for entry in check["objects"].values()})
    noise = sorted({entry["noise"] for entry in check["objects"].values()})
    return ["## Which static metric predicts holding?", "",
            f"Each grasp's metrics at its nominal pose against its held rate over {'/'.join(map(str, trials))} noisy "
            f"lift-and-shake trials (sigma_x = {'/'.join(map(str, noise))}): Spearman's ρ, and the AUROC of the "
            f"metric for holding in at least {check['holds_if_held_share_at_least']:.0%} of the trials "
            "(n/a where no grasp, or every grasp, holds; `metrics.json`, one file per object under `metrics/`).", "",
            *metric_table(check), ""]


def solver_settings_section(folder: Path) -> List[str]:
    settings = read_json(folder, "solver_settings.json")
    if settings is None:
        return []
    return ["## A faster PyBullet: step size and solver iterations", "",
            "The cross-check's grasps lifted and shaken again in PyBullet, with the default protocol (the baseline, "
            "timed in the same run) and with each setting, against the default's verdicts and MuJoCo's (the "
            "calibration file's, not run again; `python benchmarks/solver_settings.py`, `solver_settings.json`). "
            "Seconds are CPU seconds per trial on one core.", "", *solver_settings_table(settings), ""]


def placement_rule_section(folder: Path) -> List[str]:
    sweep = read_json(folder, "placement_rule.json")
    if sweep is None:
        return []
    side = f"{sweep['grid']} x {sweep['grid']}"
    return ["## Which placement can hold? One rule for every object", "",
            f"The grasps of a {side} lattice over the middle of the parameter box (0.3 to 0.7 per axis), each lifted and "
            f"shaken at its nominal pose and {sweep['trials']} times under sigma_x = {sweep['noise']:g}, on each "
            "object's default placement (chosen per object, for the paper's metric) and on the side-wrap rule's "
            "(`simulators.objects.side_wrap_placement`: the palm on a side facet, the thumb down, the fingers "
            "across the narrowest side, every finger on the facet; read off the bounding box alone), each also "
            "with the guarded approach "
            "(`, contact`: the open hand moved along the palm normal until it touches the object, "
            "`Placement.approach`). The study above ran on the defaults (`python benchmarks/placement_rule.py`):",
            "", *placement_rule_table(sweep), ""]


def placement_comparison_section(folder: Path) -> List[str]:
    """The hold study's answers on the placement rule beside those on each object's default placement
    (``../grasp_hold``), the same seeds pair by pair: held rates under the pose noise."""
    rule = (read_json(folder, "summary.json") or {}).get("objects", {})
    default = (read_json(folder.parent / "grasp_hold", "summary.json") or {}).get("objects", {})
    rows = [(name, entry, default.get(name, {})) for name, entry in rule.items() if entry.get("held_ubo") is not None]
    if not rows:
        return []

    def held(entry: dict, method: str) -> str:
        value = entry.get(f"held_{method}")
        return "—" if value is None else f"{100 * value:.0f} %"

    return ["## The rule's placement against each object's own", "",
            "Held rates of the final answers under the robot's pose noise (`validation.json` here and in "
            "`results/grasp_hold`; the same seeds, so the same initial designs up to the placement; p: paired "
            "Wilcoxon over the pairs, UBO against BO):", "",
            "| object | default placement: BO / UBO (p, pairs) | side-wrap rule: BO / UBO (p, pairs) |",
            "|---|---|---|",
            *(f"| {name} | {held(d, 'bo')} / {held(d, 'ubo')} ({format_p(d.get('p'))}, {d.get('pairs', '—')}) | "
              f"{held(r, 'bo')} / {held(r, 'ubo')} ({format_p(r.get('p'))}, {r.get('pairs', '—')}) |"
              for name, r, d in rows), ""]


def placement_rule_table(sweep: dict) -> List[str]:
    """The placements compared on a lattice of grasps (``placement_rule.json``): how many held."""
    lines = ["| object | placement | facet / thumb | held at the nominal pose | held under the noise | "
             "approach collisions |", "|---|---|---|---|---|---|"]
    for name, entry in sweep["objects"].items():
        for label, found in entry.items():
            noisy = f"{found['held_noisy']} / {found['noisy_trials']} ({100 * found['held_noisy'] / found['noisy_trials']:.0f} %)"
            lines.append(f"| {name} | {label} | {found['facet']} / {found['thumb']} | {found['held_nominal']} / "
                         f"{found['grasps']} | {noisy} | {found['collided']} |")
    return lines


def engine_agreement_table(calibration: dict) -> List[str]:
    """The engine cross-check per class and object: grasps, agreement, held by each engine, Spearman of the slips."""
    first, second = calibration["engines"]
    lines = [f"| grasps of | grasps | agreement | held, {first} / {second} | held by one only, {first} / {second} | "
             "Spearman of the slips |", "|---|---|---|---|---|---|"]
    rows = [("all", calibration), *[(f"{name} ({', '.join(e['objects'])})", e) for name, e in calibration["classes"].items()],
            *calibration["objects"].items()]
    for name, e in rows:
        grasps = len(e["grasps"]) if isinstance(e["grasps"], list) else e["grasps"]  # the top level lists them
        lines.append(f"| {name} | {grasps} | {100 * e['agreement']:.1f} % | {e['held'][first]} / {e['held'][second]} "
                     f"| {e[f'{first}_only']} / {e[f'{second}_only']} | {format_number(e['rank_correlation'], 2)} |")
    return lines


def sweep_table(sweep: dict) -> List[str]:
    """Held trials of each answer over each swept protocol field, with the median slip."""
    lines = ["| answer | field | value | held | median slip (mm) |", "|---|---|---|---|---|"]
    for name, answer in sweep["answers"].items():
        for field, values in answer.items():
            if not isinstance(values, dict) or field in ("x", "source"):
                continue
            for value, e in values.items():
                lines.append(f"| {name} | {field} | {value} | {e['held']} / {e['trials']} | "
                             f"{1000 * e['slip_median_m']:.1f} |")
    return lines


#: The static metrics of the metric check, in table order, with their column names.
METRIC_COLUMNS = (("hold_margin", "hold margin"), ("ferrari_canny", "Ferrari–Canny ε"),
                  ("simox_volume", "Simox volume"), ("force_closure", "force closure"))


def metric_table(check: dict) -> List[str]:
    """Per object: grasps, how many hold, and each metric's Spearman ρ / AUROC (``metrics.json``)."""
    def cell(value: Optional[float]) -> str:
        return "n/a" if value is None else f"{value:.2f}"

    lines = ["| object | grasps | hold (held in >= half the trials) | mean held rate | "
             + " | ".join(f"{name}: ρ / AUROC" for _, name in METRIC_COLUMNS) + " |",
             "|---|---|---|---|" + "---|" * len(METRIC_COLUMNS)]
    for name, entry in check["objects"].items():
        lines.append(f"| {name} | {entry['grasps']} | {entry['holding']} | {entry['mean_held_rate']:.2f} | "
                     + " | ".join(f"{cell(entry['spearman'][key])} / {cell(entry['auroc'][key])}"
                                  for key, _ in METRIC_COLUMNS) + " |")
    return lines


def disagreement_table(disagreements: Dict[str, Any]) -> List[str]:
    """Per strip of ``disagreements.json``: each engine's verdict of the re-run, slip and turn, and the picture."""
    def verdict(entry: Dict[str, Any]) -> str:
        word = "held" if entry["held"] else ("dropped" if entry["in_contact"] else "fell out")
        return f"{word}, {1000 * entry['displacement']:.0f} mm, {entry['rotation']:.0f}°"

    lines = ["| object | grasp | PyBullet | MuJoCo | as in the cross-check | strip |", "|---|---|---|---|---|---|"]
    for strip in disagreements["strips"]:
        same = all(strip[e]["held"] == strip["recorded"][e] for e in ("pybullet", "mujoco"))
        lines.append(f"| {strip['object']} | {strip['index']} | {verdict(strip['pybullet'])} | "
                     f"{verdict(strip['mujoco'])} | {'yes' if same else 'no'} | [{Path(strip['file']).name}]({strip['file']}) |")
    return lines


def solver_settings_table(settings: dict) -> List[str]:
    """Per PyBullet setting and object class: agreement with the default protocol and with MuJoCo, ρ, seconds."""
    lines = ["| setting | grasps of | grasps | held, PyBullet / MuJoCo | agrees with the default | agrees with MuJoCo "
             "| Spearman of the slips with MuJoCo | s per trial | time / default |", "|---|---|---|---|---|---|---|---|---|"]
    for label, groups in settings["settings"].items():
        for group, e in groups.items():
            lines.append(f"| {label} | {group} | {e['grasps']} | {e['held']} / {e['mujoco_held']} | "
                         f"{100 * e['agreement_default']:.1f} % | {100 * e['agreement_mujoco']:.1f} % | "
                         f"{format_number(e['rank_correlation_mujoco'], 2)} | {e['seconds_per_trial']:.2f} | "
                         f"{e['over_default']:.2f} |")
    return lines

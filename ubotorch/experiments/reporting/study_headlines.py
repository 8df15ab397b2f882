"""The headline of each study, one table cell each, from the study's committed files.

:func:`headline_rows` feeds :func:`ubotorch.experiments.reporting.study_pages.headline_table`, the README's
table of results; a study whose folder or files are missing is left out of it.
"""
from __future__ import annotations

from pathlib import Path
from typing import Callable, Dict, List, Optional, Tuple

from ubotorch.experiments.studies.protocols import GRASP_EXTEND_METHODS, LIBRARY_DEFAULT_METHOD

from .report import compared_methods
from .study_tables import format_number as num
from .study_tables import format_p, pilot_counts, read_json

__all__ = ["HEADLINES", "headline_rows"]



def _labels(folder: Path) -> Dict[str, str]:
    return (read_json(folder, "experiment.json") or {}).get("problems", {})


def _bo_ubo(folder: Path, figure: str = "mean") -> Optional[str]:
    summary = read_json(folder, "summary.json")
    if summary is None:
        return None
    cells = [f"{label} {num(summary[p]['bo'][figure])} / {num(summary[p]['ubo'][figure])} "
             f"(p = {format_p(summary['p_values'][p][figure])})"
             for p, label in _labels(folder).items() if p in summary]
    return f"{figure} under the noise, BO / UBO: " + "; ".join(cells)


def _synthetic(folder: Path) -> Optional[str]:
    means, worst = _bo_ubo(folder, "mean"), _bo_ubo(folder, "worst")
    return None if means is None else f"{means}; {worst}"


def _grasp(folder: Path) -> Optional[str]:
    means = _bo_ubo(folder, "mean")
    validation = read_json(folder, "validation.json")
    if means is None or validation is None:
        return means
    return f"{means}; lifted and shaken, held BO / UBO: {_held(folder, validation)}"


def _held_rates(entry: dict) -> str:
    """``"62 / 60 %"``: the mean held rate of BO's and of UBO's answers of one ``validation.json`` problem."""
    bo, ubo = (entry["methods"][m]["mean"] for m in compared_methods(entry["methods"]))
    return f"{100 * bo:.0f} / {100 * ubo:.0f} %"


def _held(folder: Path, validation: dict) -> str:
    """Per problem, the mean held rate of BO's and of UBO's answers (``validation.json``)."""
    labels = _labels(folder)
    return "; ".join(f"{labels.get(problem, problem)} {_held_rates(entry)}"
                     for problem, entry in validation["problems"].items())


def _physical(folder: Path) -> Optional[str]:
    report = read_json(folder, "physical.json")
    if report is None:
        return None
    cells = [f"{obj} {num(e['physical~ubo']['mean']['mean'])} / {num(e['isotropic~ubo']['mean']['mean'])} / "
             f"{num(e['isotropic~bo']['mean']['mean'])}" for obj, e in report.items()]
    return "mean under the robot's pose noise, UBO-physical / UBO-isotropic / BO: " + "; ".join(cells)


def _robust(folder: Path) -> Optional[str]:
    summary = read_json(folder, "summary.json")
    if summary is None:
        return None
    pooled = summary["pooled"]["all"]
    return (f"best wins–losses against the paper's UBO ({pooled['reference']}), pooled over problems and runs: "
            f"{_best_counts(pooled)}")


def _best_counts(pooled: dict) -> str:
    """The three methods of a pooled comparison with the best net wins: "m w–l (p = ...)", joined."""
    rows = sorted(pooled["methods"].items(), key=lambda kv: kv[1]["losses"] - kv[1]["wins"])[:3]
    return "; ".join(f"{m} {e['wins']}–{e['losses']} (p = {format_p(e['p_sign'])})" for m, e in rows)


def _rules(folder: Path) -> Optional[str]:
    report = read_json(folder, "rule_accuracy.json")
    if report is None:
        return None
    fooled = {rule: [e["label"] for e in report["problems"].values()
                     if rule in e["rules"] and e["rules"][rule]["relative_regret"] > 0.5] for rule in report["rules"]}
    cells = [f"{rule} {', '.join(labels) if labels else 'none'}" for rule, labels in fooled.items()]
    return "problems where the rule's own optimum loses over half of the robust gain: " + "; ".join(cells)


def _ablations(folder: Path) -> Optional[str]:
    report = read_json(folder, "ablations.json")
    if report is None:
        return None
    arms = [(v, m, e) for v, methods in report.items() for m, e in methods.items()]
    significant = [f"{v} ({m}, mean {num(e['mean']['variant'])} vs {num(e['mean']['base'])})" for v, m, e in arms
                   if e["mean"]["p"] is not None and e["mean"]["p"] < 0.05]
    return (f"{len(significant)} of {len(arms)} switched settings change the mean significantly (p < 0.05): "
            + "; ".join(significant))


def _robust_extend(folder: Path) -> Optional[str]:
    summary = read_json(folder, "summary.json")
    if summary is not None:
        pooled = summary["pooled"]["d >= 4"]
        text = (f"at d >= 4, wins–losses against plain BO ({pooled['reference']}), pooled over problems and runs: "
                f"{_best_counts(pooled)}")
        default = summary.get("head_to_head", {}).get("d >= 4", {}).get(f"{LIBRARY_DEFAULT_METHOD} vs bo-mcmc")
        if default:
            text += (f"; the library's default ({LIBRARY_DEFAULT_METHOD}) against bo-mcmc {default['wins']}–{default['losses']} "
                     f"(p = {format_p(default['p_sign'])})")
        return text
    pilot = read_json(folder, "pilot.json")
    if pilot is None:
        return None
    counts = {m: pilot_counts(pilot["summary"], m) for m in next(iter(pilot["summary"].values())) if m != "bo"}
    return ("pilot at d >= 4, final regret's wins–losses against plain BO over seeds: "
            + "; ".join(f"{m} {w}–{l} (p = {format_p(p)})" for m, (w, l, p) in counts.items()))


def _robust_grasp_extend(folder: Path) -> Optional[str]:
    summary = read_json(folder, "summary.json")
    if summary is None:
        return None
    validation = (read_json(folder, "validation.json") or {}).get("problems", {})
    cells = []
    for problem, data in summary["problems"].items():
        methods = data["methods"]
        if set(GRASP_EXTEND_METHODS) <= set(methods):
            bo, ubo = (methods[m] for m in GRASP_EXTEND_METHODS)
            cell = (f"{data['label']} {num(bo['mean'])} / {num(ubo['mean'])} "
                    f"(p = {format_p(ubo['p_vs_reference'])}, {ubo['pairs']} pairs)")
            if problem in validation:
                held = validation[problem]
                cell += f", held {_held_rates(held)} (p = {format_p(held['ubo_vs_bo']['wilcoxon_p'])})"
            cells.append(cell)
    if not cells:
        return None
    return ("mean quality under the noise, plain BO / the library's UBO"
            + (", and the answers' held rate over noisy lift-and-shake trials" if validation else "")
            + ": " + "; ".join(cells))


def _lift_and_shake(folder: Path) -> Optional[str]:
    calibration = read_json(folder, "calibration.json")
    if calibration is None:
        return None
    classes = "; ".join(f"{name} {100 * e['agreement']:.1f} %" for name, e in calibration["classes"].items())
    return (f"{' and '.join(calibration['engines'])} agree on {100 * calibration['agreement']:.1f} % of "
            f"{len(calibration['grasps'])} grasps ({classes}); Spearman of the slips "
            f"{num(calibration['rank_correlation'], 2)}")


def _hold_answers(folder: Path) -> Optional[str]:
    """BO / UBO held rates of a hold folder's answers under the pose noise (None before validation)."""
    held = (read_json(folder, "summary.json") or {}).get("objects", {})
    cells = [f"{name} {100 * e['held_bo']:.0f} / {100 * e['held_ubo']:.0f} % (p = {format_p(e['p'])})"
             for name, e in held.items() if e["held_bo"] is not None and e["held_ubo"] is not None]
    trials = (read_json(folder, "validation.json") or {}).get("trials")
    return (f"BO / UBO on the hold margin, answers held under the robot's pose noise ({trials} trials each): "
            + "; ".join(cells)) if cells else None


def _grasp_hold(folder: Path) -> Optional[str]:
    check = read_json(folder, "metrics.json")
    if check is None or not check["objects"]:
        return None
    def rho(entry: dict, metric: str) -> str:
        return "n/a" if entry["spearman"][metric] is None else num(entry["spearman"][metric], 2)

    cells = [f"{name} {rho(e, 'hold_margin')} / {rho(e, 'ferrari_canny')}" for name, e in check["objects"].items()]
    grasps = sorted({e["grasps"] for e in check["objects"].values()})
    text = (f"Spearman ρ of the held rate, hold margin / Ferrari–Canny ε, {'/'.join(map(str, grasps))} grasps per "
            "object: " + "; ".join(cells))
    held = _hold_answers(folder)
    return f"{text}; {held}" if held else text


def _grasp_hold_rule(folder: Path) -> Optional[str]:
    held = _hold_answers(folder)
    return None if held is None else f"on the side-wrap placement rule with the guarded approach, {held}"


def _quality_maps(folder: Path) -> Optional[str]:
    stats = read_json(folder, "stats.json")
    if stats is None:
        return None
    return "share of the default facet that grasps at all: " + "; ".join(
        f"{name} {100 * e['fraction_positive']:.0f} % (max {e['max']:.3f})" for name, e in stats.items())


def _benchmarks(folder: Path) -> Optional[str]:
    summary = read_json(folder, "summary.json")
    if summary is None:
        return None
    default = summary.get("iteration_ratio_default_vs_botorch_input_perturbation_32_d6")
    return (f"one UBO iteration (MAP) takes {summary['iteration_ratio_vs_botorch_input_perturbation']:.2f}x the time "
            f"of BoTorch's risk-averse InputPerturbation loop at d = 2, "
            f"{summary['iteration_ratio_vs_botorch_input_perturbation_d6']:.2f}x at d = 6"
            + ("" if default is None else f"; the library's default (slice sampling, the continuous answer) "
                                          f"{default:.2f}x that of InputPerturbation with n_w = 32 at d = 6")
            + f"; {summary['grasps_per_second']:.0f} grasp evaluations per second on one core")


#: folder -> (the study's name in the table, its headline)
HEADLINES: Dict[str, Tuple[str, Callable[[Path], Optional[str]]]] = {
    "synthetic": ("Synthetic functions (paper, Table 1)", _synthetic),
    "grasp": ("Robot grasps (paper)", _grasp),
    "grasp_beyond": ("6-D poses, mesh objects", _grasp),
    "grasp_physical": ("Physical pose noise", _physical),
    "robust": ("Robust BO compared", _robust),
    "robust_extend": ("Robust BO, noise beyond the box", _robust_extend),
    "robust_grasp_extend": ("Robust BO, 6-D grasps beyond the box", _robust_grasp_extend),
    "robust_rules": ("Integration rules, no GP", _rules),
    "lift_and_shake": ("Lift and shake, two engines", _lift_and_shake),
    "grasp_hold": ("Grasps that hold", _grasp_hold),
    "grasp_hold_rule": ("Grasps that hold, on a placement rule", _grasp_hold_rule),
    "ablations": ("Departures from the paper", _ablations),
    "quality_maps": ("Grasp landscapes", _quality_maps),
    "benchmarks": ("Speed", _benchmarks),
}


def headline_rows(results: Path) -> List[Tuple[str, str, str]]:
    """``(folder, study, headline)`` for every study under ``results`` whose files are there."""
    rows = []
    for folder, (title, headline) in HEADLINES.items():
        text = headline(results / folder) if (results / folder).is_dir() else None
        if text:
            rows.append((folder, title, text))
    return rows

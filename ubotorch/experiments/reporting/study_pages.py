"""``ubotorch reproduce readme``: each study's page, ``results/<study>/README.md``, from its committed files.

A page says what the study compares, the command that reproduces it, then its tables and figures,
every number read from the study's committed JSON and Markdown files (nothing typed by hand), so
a page is regenerated, not edited. :func:`headline_table` is the README's one table of results,
built the same way; the tests check that the committed pages and that table are what this module
writes.
"""
from __future__ import annotations

import argparse
import os
from dataclasses import dataclass, field
from pathlib import Path
from typing import Callable, Dict, List, Sequence, Tuple

from . import grasp_physics_pages as physics
from . import study_tables as tables
from ubotorch.experiments.studies.protocols import LIBRARY_DEFAULT_METHOD
from ubotorch.loop.records import write_atomically

__all__ = ["PAGES", "StudyPage", "build_page", "configure_parser", "headline_table", "main", "write_page"]

GENERATED = ("*This page is written by `ubotorch reproduce readme {folder}` from the study's committed files; "
             "regenerate it rather than edit it.*")

Section = Callable[[Path], List[str]]


@dataclass(frozen=True)
class StudyPage:
    """What a study's page says besides its files' numbers.

    Attributes:
        title: the page's heading.
        about: what the study compares and how (no results: those come from the files).
        commands: the shell commands that produce the folder.
        sections: functions ``folder -> Markdown lines``, in page order.
    """

    title: str
    about: str
    commands: Tuple[str, ...]
    sections: Tuple[Section, ...] = field(default_factory=tuple)


def _labels(folder: Path) -> Dict[str, str]:
    experiment = tables.read_json(folder, "experiment.json") or {}
    return experiment.get("problems", {})


def _in_short(folder: Path) -> List[str]:
    """The study's row of the README's results table, as the page's first line of results."""
    from .study_headlines import HEADLINES

    headline = HEADLINES[folder.name][1](folder) if folder.name in HEADLINES else None
    return [f"**In short:** {headline}.", ""] if headline else []


def _embedded(name: str, heading: str) -> Section:
    def section(folder: Path) -> List[str]:
        path = folder / name
        return [f"## {heading}", "", f"(`{name}`, written by the study's report.)", "",
                tables.embed(path.read_text(), shift=2)] if path.is_file() else []
    return section


def _reading(folder: Path) -> List[str]:
    summary = tables.read_json(folder, "summary.json")
    if summary is None or "p_values" not in summary:
        return []
    lines = tables.bo_ubo_reading(summary, _labels(folder))
    return ["## Reading", "", "The final answer's robustness at the last iteration, mean over the paired runs "
            "(p: two-sided Wilcoxon signed-rank test on the pairs):", "", *lines, ""] if lines else []


def _validation(folder: Path) -> List[str]:
    validation = tables.read_json(folder, "validation.json")
    if validation is None:
        return []
    noises = sorted({entry["noise"] for entry in validation["problems"].values() if "noise" in entry})
    noise = f"the robot's pose noise ({', '.join(noises)})" if noises else "the input noise"
    return ["## Does the answer hold when lifted?", "",
            f"Every final answer re-grasped under {noise} with the object as a dynamic body, lifted and "
            "shaken (`ubotorch validate`; BO's and UBO's answers of one run meet the same perturbations):", "",
            *tables.validation_table(validation, _labels(folder)), ""]


def _validation_variants(folder: Path) -> List[str]:
    """The lift-and-shake re-runs with other constants (``validation_*.json``), beside the main one."""
    base = (tables.read_json(folder, "validation.json") or {}).get("protocol", {})
    lines = []
    for path in sorted(folder.glob("validation_*.json")):
        variant = tables.read_json(folder, path.name)
        changed = ", ".join(f"{key} = {value} (instead of {base.get(key)})"
                            for key, value in variant["protocol"].items() if base.get(key) != value)
        pairs = sorted({entry["ubo_vs_bo"]["pairs"] for entry in variant["problems"].values()})
        lines += [f"### `{path.name}`: {changed or 'the same constants'}", "",
                  f"On the first {'/'.join(map(str, pairs))} pairs of answers per problem "
                  f"(`ubotorch validate ... --protocol`):", "",
                  *tables.validation_table(variant, _labels(folder)), ""]
    return lines


def _robust_optimum(folder: Path) -> List[str]:
    optimum = tables.read_json(folder, "robust_optimum.json")
    if optimum is None:
        return []
    return ["## How close to the best possible?", "", *tables.robust_optimum_table(optimum, _labels(folder)), ""]


def _robust(folder: Path) -> List[str]:
    summary = tables.read_json(folder, "summary.json")
    return [] if summary is None else ["## Reading", "", *tables.robust_reading(summary), ""]


#: The extend study's comparisons of like with like: the slice-sampled arms against plain BO fitted the same way.
_SAME_FIT = (f"{LIBRARY_DEFAULT_METHOD} vs bo-mcmc", "ubo-auto-mcmc vs bo-mcmc",
             f"{LIBRARY_DEFAULT_METHOD} vs ubo-auto-mcmc")


def _same_fit(folder: Path) -> List[str]:
    summary = tables.read_json(folder, "summary.json")
    rows = [] if summary is None else tables.head_to_head_by_problem(summary, list(_SAME_FIT))
    if not rows:
        return []
    return ["## The library's default against plain BO, both slice-sampled", "",
            f"`{LIBRARY_DEFAULT_METHOD}` is `LoopConfig()` on each problem's protocol (the rule by dimension, the "
            "continuous answer, the lengthscale floor, slice sampling); per problem, against plain BO and the "
            "observed-point answer with the same fit (wins: a lower regret on the same initial design; two-sided "
            "Wilcoxon signed-rank p on each problem's pairs, not corrected for the many comparisons):", "", *rows, ""]


def _quality_maps(folder: Path) -> List[str]:
    stats = tables.read_json(folder, "stats.json")
    return [] if stats is None else ["## The default facets", "", *tables.quality_map_table(stats), ""]


def _boundary_pilot(folder: Path) -> List[str]:
    pilot, rescored = tables.read_json(folder, "pilot.json"), tables.read_json(folder, "bo_rescored.json")
    lines = []
    if pilot is not None:
        lines += ["## Pilot at d >= 4 under extend", "",
                  f"Final answer's regret J* - J(answer) over {len(pilot['command']['seeds'])} seeds "
                  f"({pilot['hyperparameters'].upper()} fits; `pilot.json`): plain BO, UBO with the answer among the "
                  "points tried (`incumbent=\"unscented\"`), UBO with `incumbent=\"continuous\"`, and the same with "
                  "`lengthscale_prior=\"dim-scaled\"`, none with the lengthscale floor. The methods share each "
                  "seed's initial design; the seeds are not the study's.", "",
                  *tables.pilot_table(pilot), ""]
    if rescored is not None:
        lines += ["## The committed plain-BO answers under both models", "",
                  "Plain BO's proposals do not depend on the boundary model, so its committed answers "
                  f"(`{rescored['source']}`) are scored exactly under extend and under reset (`bo_rescored.json`): "
                  "how far the problem itself moves.", "", *tables.rescore_table(rescored), ""]
    return lines


def _answer_pilot(folder: Path) -> List[str]:
    pilot = tables.read_json(folder, "answer_pilot.json")
    if pilot is None:
        return []
    summary, reference = pilot["summary"], "ubo-default"
    methods = [m for m in dict.fromkeys(m for entry in summary.values() for m in entry) if m not in ("bo", reference)]
    against = "; ".join(f"{m} {w}–{l} (p = {tables.format_p(p)})"
                        for m in methods for w, l, p in [tables.pilot_counts(summary, m, reference)])
    return ["## Where the default's answer loses at d >= 4", "",
            f"Final answer's regret over {len(pilot['command']['seeds'])} seeds of the d >= 4 problems (MAP fits; "
            "`answer_pilot.json`, the pilot's seeds, not the study's): plain BO; the library's default "
            "(`ubo-default`, `LoopConfig()`); the same with the answer's integral over 256 QMC points instead of "
            "the acquisition's rule (`incumbent_rule=\"qmc-256\"`, `ubo-accurate-answer`); that plus UEI measuring "
            "its improvement from the best unscented outcome (`best_f=\"unscented\"`, `ubo-robust-best-f`); and "
            "the 256-point answer on the points plain EI asks for (`ubo-ei-samples`). Against the default, seed by "
            f"seed over both problems: {against}.", "",
            *tables.pilot_table(pilot), ""]


def _refit_floor(folder: Path) -> List[str]:
    refit = tables.read_json(folder, "refit_floor.json")
    if refit is None:
        return []
    return ["## What the lengthscale floor changes", "",
            "Each finished run of the arms without the floor, resumed from its log and its last GP refitted by MAP "
            "on the same data, once as it was and once with every lengthscale at or above the input noise's std "
            "(`refit_floor.json`, `benchmarks/refit_floor.py`); the answer by the arm's own rule, scored exactly "
            "under extend. The data are the run's, so this is the floor's effect on the fit alone.", "",
            *tables.refit_floor_table(refit), ""]


def _figures(folder: Path) -> List[str]:
    pictures = sorted(path.name for path in folder.glob("*.png"))
    return ["## Figures", "", *[line for name in pictures for line in (tables.figure(name), "")]] if pictures else []


_PAIRED = ("paired BO / UBO runs: the same initial design and the same robustness perturbations for both methods "
           "of a pair, so every difference is the method's")

#: The study pages by folder name under ``results/``.
PAGES: Dict[str, StudyPage] = {
    "synthetic": StudyPage(
        "Synthetic functions (the paper's Table 1)",
        "BO against UBO on the paper's RKHS and G-Mix functions with the paper's protocol and the authors' fixed "
        f"signal variance and nugget; {_PAIRED}. The answer's robustness is measured on the true function by "
        "Monte Carlo under the input noise.",
        ("ubotorch reproduce synthetic --function all --runs 100 --workers 2 --out results/synthetic",
         "ubotorch reproduce report results/synthetic"),
        (_reading, _embedded("table.md", "Table"))),
    "grasp": StudyPage(
        "Robot grasps (the paper's grasp experiments)",
        "BO against UBO on the iCub's left hand grasping four procedural objects in PyBullet, with the paper's "
        f"grasp protocol and Simox-style quality; {_PAIRED}.",
        ("ubotorch reproduce grasp --objects bottle mug glass drill --runs 30 --workers 2 --out results/grasp",
         "ubotorch reproduce report results/grasp",
         "ubotorch validate results/grasp --trials 5 --workers 2"),
        (_reading, _embedded("table.md", "Table"), _robust_optimum, _validation, _validation_variants)),
    "grasp_beyond": StudyPage(
        "Beyond the paper: 6-D poses and objects from mesh files",
        "The grasp protocol on the full 6-D hand pose of the bottle and the glass, and on the 2-D placement of two "
        f"objects read from mesh files (a bunny and a carton, `simulators/meshes`); {_PAIRED}.",
        ("ubotorch reproduce beyond --runs 20 --workers 2 --out results/grasp_beyond",
         "ubotorch validate results/grasp_beyond --trials 5 --workers 2"),
        (_reading, _embedded("table.md", "Table"), _validation)),
    "grasp_physical": StudyPage(
        "Physical pose noise",
        "UBO whose unscented transform uses the covariance of the robot's joint encoder noise mapped into the grasp "
        "parameters, against UBO with the paper's isotropic noise and against BO, on the grasp study's seeds; every "
        "answer is measured under the physical noise in all six degrees of freedom.",
        ("ubotorch reproduce physical --problems bottle~isotropic bottle~physical mug~isotropic mug~physical "
         "glass~isotropic glass~physical drill~isotropic drill~physical --runs 20 --workers 2 "
         "--out results/grasp_physical",),
        (_embedded("physical.md", "The three arms"), _embedded("table.md", "BO against UBO with the isotropic noise"))),
    "grasp_hold": StudyPage(
        "Grasps that hold",
        "Does a static grasp metric say whether the grasp holds when lifted and shaken, and does UBO on the hold "
        "margin find grasps that hold? First, grasps drawn uniformly over each object's default facet (redrawn where "
        "the hand collides on the approach or fewer than two contacts form), each scored at its nominal pose by the "
        "hold margin, Ferrari–Canny's ε, the Simox volume and force closure, and lifted and shaken under the input "
        "noise. Then BO against UBO on the hold margin with the paper's grasp protocol (40 + 60 evaluations, "
        "sigma_x = 0.03) on each object's default placement; every answer is measured, and lifted and shaken, under "
        f"the robot's encoder noise (0.5 degrees on every arm joint, 6-DoF palm errors); {_PAIRED}.",
        ("ubotorch validate metrics --grasps 200 --trials 20 --workers 2 --out results/grasp_hold",
         "ubotorch reproduce hold --runs 10 --workers 2 --out results/grasp_hold",
         "ubotorch validate results/grasp_hold --trials 20 --workers 2",
         "python benchmarks/placement_rule.py --workers 2 --out results/grasp_hold/placement_rule.json"),
        (physics.metric_check_section, _reading, _embedded("table.md", "BO against UBO on the hold margin"), _validation,
         physics.placement_rule_section)),
    "grasp_hold_rule": StudyPage(
        "Grasps that hold, on a placement rule",
        "The hold study (`results/grasp_hold`: BO against UBO on the hold margin, the paper's grasp protocol, "
        "every answer measured and lifted and shaken under the robot's encoder noise) on a placement read off the "
        "bounding box by one rule for every object: the palm on the side facet whose horizontal extent is the "
        "smallest, the thumb down, the grasp centre kept half the four fingers' spread inside the facet's edges "
        "along the thumb's axis so that every finger lands on the object (`simulators.objects.side_wrap_placement`, "
        "`Placement.inset`), and the guarded approach that moves "
        "the open hand along the palm normal until it touches (`Placement.approach = \"contact\"`); the seeds of "
        f"the default placement's runs; {_PAIRED}. `runs/` holds every run file (the report reads only these); the "
        "loop logs are left out to keep `results/` small, and the same command with the same seeds makes them again.",
        ("ubotorch reproduce hold-rule --runs 20 --workers 2 --out results/grasp_hold_rule",
         "ubotorch validate results/grasp_hold_rule --trials 20 --workers 2"),
        (_reading, physics.placement_comparison_section, _validation,
         _embedded("table.md", "BO against UBO on the hold margin"))),
    "robust": StudyPage(
        "Robust BO compared",
        "Plain BO, UBO with every integration rule and BoTorch's risk-averse BO (InputPerturbation with qNEI on "
        "Expectation or VaR, with MAP or fully Bayesian hyperparameters) from the same initial designs with the same "
        "budgets, on synthetic robust-optimisation problems and the bottle grasp; the answer's regret against the "
        "robust optimum.",
        ("ubotorch reproduce robust --suite standard --runs 10 --workers 2 --out results/robust",
         "ubotorch reproduce report results/robust"),
        (_robust, _embedded("table.md", "Tables"))),
    "robust_extend": StudyPage(
        "Robust BO where the noise lands",
        "The robust study's problems under the boundary model \"extend\" (the objective evaluated where the noise "
        "lands, beyond the box), every method against plain BO from the same initial designs (what has run and what "
        "has not: `PLAN.md`); before it, a pilot of the options for d >= 4 and the committed plain-BO answers "
        "re-scored.",
        ("python benchmarks/boundary_pilot.py --out results/robust_extend/pilot.json --problems peak4 hartmann6 "
         "--seeds 0 1 2 3 4 5 6 7",
         "python benchmarks/rescore_extend.py --out results/robust_extend/bo_rescored.json",
         "ubotorch reproduce robust --suite extend --runs 10 --workers 2 --out results/robust_extend",
         "ubotorch reproduce report results/robust_extend",
         "python benchmarks/refit_floor.py --out results/robust_extend/refit_floor.json",
         "python benchmarks/boundary_pilot.py --out results/robust_extend/answer_pilot.json --problems peak4 hartmann6 "
         "--seeds 0 1 2 3 4 5 6 7 8 9 --workers 2 --methods bo ubo-default ubo-accurate-answer ubo-robust-best-f "
         "ubo-ei-samples"),
        (_robust, _same_fit, _refit_floor, _answer_pilot, _boundary_pilot, _embedded("table.md", "Tables"))),
    "robust_grasp_extend": StudyPage(
        "Robust BO on 6-D grasps where the noise lands",
        "The beyond study's 6-D bottle and glass poses with the input noise evaluated where it lands (a pose beyond "
        "the parameter box is simulated): plain BO against the library's default UBO (the rule by dimension, the "
        "continuous answer, the lengthscale floor), both slice-sampled, from the beyond study's initial designs; each "
        "answer's mean quality over noisy grasps (what has run: `PLAN.md`).",
        ("ubotorch reproduce robust --suite grasp-extend --runs 20 --workers 2 --out results/robust_grasp_extend",
         "ubotorch reproduce report results/robust_grasp_extend",
         "ubotorch validate results/robust_grasp_extend --trials 50 --workers 2"),
        (_robust, _validation, _embedded("table.md", "Tables"))),
    "lift_and_shake": StudyPage(
        "Does the grasp hold? The lift-and-shake check and its referee",
        "The object rests on a table, torque-limited fingers close until they stop, the hand lifts and shakes it "
        "(docs/lift_and_shake.md); the same trials in PyBullet and MuJoCo, and sweeps of the joint torque and the "
        "object's density on one answer.",
        ("ubotorch validate calibrate --grasps 120 --out results/lift_and_shake/calibration.json",
         "ubotorch validate strips --grasps 8 --out results/lift_and_shake/calibration.json",
         "python benchmarks/protocol_sweep.py --workers 2 --out results/lift_and_shake/sweep.json",
         "python benchmarks/solver_settings.py --workers 2 --out results/lift_and_shake/solver_settings.json"),
        (physics.lift_and_shake_section, physics.solver_settings_section)),
    "robust_rules": StudyPage(
        "Integration rules on the true functions",
        "Half of the robust study needs no BO run: each rule integrates the true function of every problem; its "
        "error in the expected value J, and the regret of the point the rule itself ranks best.",
        ("ubotorch reproduce rule_accuracy --out results/robust_rules",),
        (_embedded("rule_accuracy.md", "Table"),)),
    "ablations": StudyPage(
        "Departures from the paper",
        "Every known departure from the paper and the authors' code (FAITHFULNESS.md) as a switch of the loop's "
        "configuration or the simulator, paired run by run with the reproduction's seeds.",
        ("ubotorch reproduce ablation", "python benchmarks/final_samples.py"),
        (_embedded("ablations.md", "Switches"), _embedded("table.md", "Table"))),
    "quality_maps": StudyPage(
        "Grasp landscapes",
        "The grasp quality over the (dx, dy) grid of each object's default facet: the landscape UBO is for.",
        ("python benchmarks/quality_maps.py",),
        (_quality_maps,)),
    "benchmarks": StudyPage(
        "Performance",
        "One BO iteration of ubotorch against BoTorch's own loop, the cost of UEI against EI, and grasps per "
        "second, each ratio measured in one process with the contenders taking turns on one thread. Timings "
        "depend on the machine: re-run it for yours.",
        ("python -m ubotorch.benchmarks --quick --out results/benchmarks", "python benchmarks/lazy_qnei.py"),
        (_embedded("report.md", "Quick benchmark"), _embedded("lazy_qnei.md", "qNEI's kernel, evaluated lazily"))),
}


def build_page(folder: os.PathLike) -> str:
    """The Markdown of ``folder``'s page (its name picks the :data:`PAGES` entry)."""
    folder = Path(folder)
    if folder.name not in PAGES:
        raise ValueError(f"no study page for {folder} (known: {', '.join(PAGES)})")
    page = PAGES[folder.name]
    lines = [f"# {page.title}", "", GENERATED.format(folder=f"results/{folder.name}"), "", page.about, "",
             "```bash", *page.commands, "```", ""]
    for section in (_in_short, *page.sections, _figures):
        lines += section(folder)
    return "\n".join(lines).rstrip() + "\n"


def write_page(folder: os.PathLike) -> Path:
    """Write ``folder/README.md`` atomically; its path."""
    target = Path(folder) / "README.md"
    write_atomically(target, build_page(folder))
    return target


def headline_table(results: os.PathLike = "results") -> str:
    """The README's table of headline results: one row per study, numbers from its committed files."""
    from .study_headlines import headline_rows

    lines = ["| study | result | details |", "|---|---|---|"]
    lines += [f"| {title} | {result} | [{folder}](results/{folder}/README.md) |"
              for folder, title, result in headline_rows(Path(results))]
    return "\n".join(lines) + "\n"


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Options of ``ubotorch reproduce readme``."""
    parser.add_argument("folders", nargs="*", metavar="DIR",
                        help=f"study folders under results/ (default: every one of {', '.join(PAGES)} there)")
    parser.add_argument("--table", action="store_true",
                        help="print README.md's table of headline results (from results/) instead")


def main(args: argparse.Namespace) -> int:
    """Write the page of every folder named (or of every study under ``results/``)."""
    if args.table:
        print(headline_table(), end="")
        return 0
    folders: Sequence[Path] = [Path(f) for f in args.folders] or \
        [Path("results") / name for name in PAGES if (Path("results") / name).is_dir()]
    unknown = [str(f) for f in folders if f.name not in PAGES or not f.is_dir()]
    if unknown:
        raise SystemExit(f"ubotorch reproduce readme: not a study folder: {', '.join(unknown)} "
                         f"(studies: {', '.join(PAGES)})")
    for folder in folders:
        print(f"written {write_page(folder)}")
    return 0

"""``ubotorch reproduce grasp``: the paper's grasp experiments (REFERENCE section 4, Table 1, Figure 5).

Per object, 30 paired runs of BO (EI, best observation as the answer) and UBO (unscented EI,
unscented-outcome answer) on the 2-D hand placement (dx, dy) over the object's default facet:
40 Latin-hypercube grasps + 60 iterations, sigma_x = 0.03 (normalised units), output noise 1e-4,
slice-sampled GP hyperparameters. After every iteration the incumbent's robustness is measured
from 20 grasps under the input noise, and from 100 at the last iteration (the table's figures).

A simulation that fails even after ``GraspObjective``'s retry is recorded in the run's loop log
and enters the model as quality 0 (``on_failure=0.0``); the robustness measure scores such a
grasp 0 as well.

Besides the generic report (:func:`ubotorch.experiments.report.make_report`), it draws the paper's
Figure 5: per object, the UBO and BO incumbents of one run rendered side by side with their
robustness (``DIR/<object>_grasps.png``).

Also runnable as ``python -m ubotorch.experiments.grasp``.
"""
from __future__ import annotations

import argparse
import sys
import tempfile
from pathlib import Path
from typing import Dict, List, Optional, Sequence, Union

import torch

from ubotorch.experiments.runner import METHODS, Problem, RunSpec, read_jsonl, run_all

__all__ = ["OBJECTS", "PROTOCOL", "make_problem", "make_specs", "figure_grasps", "configure_parser", "main"]

OBJECTS = ("bottle", "mug", "glass", "drill")
# REFERENCE section 4: the paper's grasp protocol.
PROTOCOL = {"n_init": 40, "n_iter": 60, "input_noise_std": 0.03, "noise": 1e-4}
# Spelled out, not __name__: under ``python -m`` this module runs as __main__, which workers cannot import.
_FACTORY = "ubotorch.experiments.grasp:make_problem"


def make_problem(name: str) -> Problem:
    """The grasp problem of object ``name``: 2-D placement on its default facet, Simox quality.

    The loop's objective raises on a failed simulation (so the loop records it); the robustness
    measure's scores it 0 instead, so one failure cannot void a run's figures.
    """
    from simulators import GraspObjective
    from ubotorch.experiments.grasp_job import ZeroOnFailure

    if name not in OBJECTS:
        raise ValueError(f"object must be one of {OBJECTS}, got {name!r}")
    objective = GraspObjective(name, dims=2)
    bounds = torch.tensor([[0.0, 0.0], [1.0, 1.0]], dtype=torch.float64)
    return Problem(name=name, bounds=bounds, objective=objective, true_objective=ZeroOnFailure(objective),
                   label=name.capitalize())


def make_specs(
    objects: Sequence[str],
    runs: int,
    n_init: Optional[int] = None,
    n_iter: Optional[int] = None,
    base_seed: int = 0,
) -> List[RunSpec]:
    """BO and UBO specs for ``runs`` paired runs per object, the paper's protocol.

    Args:
        objects: names in :data:`OBJECTS`.
        runs: runs per object and method.
        n_init: override of the initial design size (smoke tests only).
        n_iter: override of the number of BO iterations (smoke tests only).
        base_seed: draws a different set of runs.

    Returns:
        Specs ordered run by run, object by object, BO before UBO: a reproduction stopped part
        way has the same number of finished pairs for every object.
    """
    protocol = dict(PROTOCOL)
    protocol["n_init"] = int(n_init if n_init is not None else protocol["n_init"])
    protocol["n_iter"] = int(n_iter if n_iter is not None else protocol["n_iter"])
    return [
        RunSpec(
            problem=name,
            method=method,
            run=run,
            factory=_FACTORY,
            robustness_samples=20,
            final_robustness_samples=100,
            hyperparameters="mcmc",
            base_seed=base_seed,
            loop_options={"on_failure": 0.0},
            **protocol,
        )
        for run in range(runs)
        for name in objects
        for method in METHODS
    ]


def _finished(out_dir: Path, name: str) -> Dict[str, Dict[int, dict]]:
    """``{method: {run: done record}}`` of the finished runs of object ``name``."""
    found: Dict[str, Dict[int, dict]] = {}
    for path in sorted((out_dir / "runs").glob(f"{name}-*.jsonl")):
        if path.name.endswith(".loop.jsonl"):
            continue
        records = read_jsonl(path)
        done = [r for r in records if r["type"] == "done" and r.get("final")]
        if records and done:
            spec = records[0]["spec"]
            found.setdefault(spec["method"], {})[spec["run"]] = done[-1]
    return found


def _crop(image, margin: int = 8):
    """The image cut to its non-white content plus a margin (the renders frame generously)."""
    content = (image[:, :, :3] < 0.98).any(axis=2)
    rows, cols = content.any(axis=1).nonzero()[0], content.any(axis=0).nonzero()[0]
    if not len(rows):
        return image
    return image[max(rows[0] - margin, 0):rows[-1] + margin + 1, max(cols[0] - margin, 0):cols[-1] + margin + 1]


def figure_grasps(out_dir: Union[str, Path], run: Optional[int] = None) -> List[Path]:
    """The paper's Figure 5: a safe and an unsafe grasp per object, from one pair of runs.

    Renders the UBO and the BO incumbent of the same run index (same initial design) side by
    side, each titled with its robustness at the last iteration (mean / worst / std over the
    final Monte Carlo grasps).

    Args:
        out_dir: experiment folder written by ``ubotorch reproduce grasp``.
        run: run index to show; ``None`` picks the pair where UBO's worst case exceeds BO's the
            most (the figure says so), which illustrates the difference rather than the average:
            the table gives the average.

    Returns:
        The PNGs written, ``out_dir/<object>_grasps.png``, for objects with a finished pair.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.image
    from matplotlib.figure import Figure

    from simulators import PyBulletGraspSimulator, render_grasp

    out_dir = Path(out_dir)
    written = []
    for name in OBJECTS:
        finished = _finished(out_dir, name)
        pairs = sorted(set(finished.get("bo", {})) & set(finished.get("ubo", {})))
        if run is not None:
            pairs = [r for r in pairs if r == run]
        if not pairs:
            continue
        if run is None:
            gain = {r: finished["ubo"][r]["final"]["worst"] - finished["bo"][r]["final"]["worst"] for r in pairs}
            chosen = max(pairs, key=gain.get)
            how = f"run {chosen}: of {len(pairs)} pairs, the largest worst-case gain of UBO over BO"
        else:
            chosen, how = run, f"run {run}"
        simulator = PyBulletGraspSimulator(name)
        figure = Figure(figsize=(9, 4.9), layout="constrained")
        with tempfile.TemporaryDirectory() as scratch:
            for ax, method in zip(figure.subplots(1, 2), ("ubo", "bo")):
                done = finished[method][chosen]
                picture = render_grasp(simulator.grasp(done["x_best"]), Path(scratch) / f"{method}.png", simulator=simulator)
                ax.imshow(_crop(matplotlib.image.imread(picture)))
                ax.set_axis_off()
                figures = done["final"]
                dx, dy = done["x_best"]
                ax.set_title(f"{method.upper()} incumbent (dx, dy) = ({dx:.3f}, {dy:.3f})\n"
                             f"mean {figures['mean']:.3f}  worst {figures['worst']:.3f}  std {figures['std']:.3f}",
                             fontsize=9)
        simulator.close()
        figure.suptitle(f"{name.capitalize()}: {how}", fontsize=10)
        path = out_dir / f"{name}_grasps.png"
        figure.savefig(path, dpi=110)
        written.append(path)
    return written


def configure_parser(parser: argparse.ArgumentParser) -> None:
    """Options of ``ubotorch reproduce grasp``."""
    parser.add_argument("--objects", nargs="+", choices=OBJECTS, default=list(OBJECTS),
                        help="objects (default: all four)")
    parser.add_argument("--runs", type=int, default=30, help="paired runs per object (default: 30)")
    parser.add_argument("--workers", type=int, default=2, help="local worker processes (default: 2)")
    parser.add_argument("--out", default="results/grasp", help="output folder (default: results/grasp)")
    parser.add_argument("--init", type=int, default=None, help="override the initial design size (smoke tests)")
    parser.add_argument("--iters", type=int, default=None, help="override the number of BO iterations (smoke tests)")
    parser.add_argument("--seed", type=int, default=0, help="base seed of the set of runs (default: 0)")
    parser.add_argument("--ray", default=None, metavar="ADDRESS",
                        help="run on a Ray cluster: an address, 'auto' or 'local' (needs ubotorch[ray])")
    parser.add_argument("--figure-run", type=int, default=None,
                        help="run index of the grasp pictures (default: the largest worst-case gain)")
    parser.add_argument("--no-report", action="store_true", help="skip the table, figures and pictures at the end")
    parser.add_argument("--quiet", action="store_true", help="no progress bars")


def main(args: argparse.Namespace) -> int:
    """Run (or resume) the grasp experiments, then write the report; 1 if any run failed."""
    if args.runs < 1:
        raise SystemExit("--runs must be >= 1")
    objects = list(dict.fromkeys(args.objects))  # keep the order, drop repeats
    specs = make_specs(objects, args.runs, n_init=args.init, n_iter=args.iters, base_seed=args.seed)
    outcomes = run_all(specs, args.out, workers=args.workers, ray_address=args.ray, progress=not args.quiet)
    failed = [s.stem for s, o in zip(specs, outcomes) if o["status"] == "failed"]
    if failed:
        print(f"{len(failed)} run(s) failed (see their run files; rerun to resume): {', '.join(failed)}")
    if not args.no_report:
        from ubotorch.experiments.report import make_report

        make_report(args.out)
        pictures = figure_grasps(args.out, run=args.figure_run)
        print(f"report written to {args.out}/table.md; grasp pictures: {', '.join(p.name for p in pictures)}")
    return 1 if failed else 0


if __name__ == "__main__":
    _parser = argparse.ArgumentParser(
        prog="python -m ubotorch.experiments.grasp", description="Reproduce the grasp results (BO vs UBO)."
    )
    configure_parser(_parser)
    sys.exit(main(_parser.parse_args()))

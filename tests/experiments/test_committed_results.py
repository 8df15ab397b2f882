"""The committed results stay valid: their run files' ``factory`` paths resolve, they report as before, they resume.

The run files under ``results/**/runs`` keep the ``"module:function"`` their spec line was written
with, from before ``ubotorch.experiments`` had sub-packages; ``canonical_path`` maps those.
"""
import json
import shutil
from pathlib import Path

import pytest

from ubotorch.experiments.framework.runner import run_one
from ubotorch.experiments.framework.spec import canonical_path, load_function, make_specs, same_spec
from ubotorch.experiments.reporting.report import study_report, write_report
from ubotorch.experiments.studies.protocols import STUDIES
from ubotorch.loop.records import JsonLines

ROOT = Path(__file__).resolve().parents[2]
RUN_FOLDERS = sorted(p.parent for p in (ROOT / "results").glob("*/runs") if any(p.glob("*.jsonl")))
# Spelled in pieces so that a rewrite of the project's dotted paths leaves these old ones alone.
OLD_SYNTHETIC = ".".join(("ubotorch", "experiments", "synthetic")) + ":make_problem"


def _factories(folder: Path) -> set:
    found = set()
    for path in (folder / "runs").glob("*.jsonl"):
        if path.name.endswith(".loop.jsonl"):
            continue
        with path.open() as handle:
            line = handle.readline()
        if line.strip():
            found.add(json.loads(line)["spec"]["factory"])
    return found


def test_canonical_path_maps_moved_modules_only():
    assert canonical_path(OLD_SYNTHETIC) == STUDIES["synthetic"].factory
    assert canonical_path(STUDIES["synthetic"].factory) == STUDIES["synthetic"].factory
    assert canonical_path("my_package.problems:make") == "my_package.problems:make"
    assert canonical_path(".".join(("ubotorch", "experiments", "cli")) + ":main") == "ubotorch.experiments.cli:main"
    assert load_function(OLD_SYNTHETIC) is load_function(STUDIES["synthetic"].factory)


@pytest.mark.parametrize("folder", RUN_FOLDERS, ids=lambda p: p.name)
def test_every_committed_factory_is_a_study_factory(folder):
    factories = _factories(folder)
    assert factories, f"no spec lines under {folder}/runs"
    study_factories = {study.factory for study in STUDIES.values()}
    for factory in factories:
        assert canonical_path(factory) in study_factories, factory
        assert callable(load_function(factory))


@pytest.mark.parametrize("name, study", [("grasp", "grasp"), ("robust", "robust")])
def test_a_committed_folder_reports_the_committed_files(tmp_path, name, study):
    source = ROOT / "results" / name
    copy = tmp_path / name
    shutil.copytree(source / "runs", copy / "runs")
    shutil.copy(source / "experiment.json", copy / "experiment.json")
    assert study_report(copy) == STUDIES[study].report
    write_report(copy, study_report(copy))
    for file in ("table.md", "summary.json"):
        assert (copy / file).read_text() == (source / file).read_text(), file


def test_a_run_written_with_the_old_factory_path_resumes(tmp_path):
    (spec,) = make_specs(STUDIES["synthetic"].protocols, OLD_SYNTHETIC, ["rkhs"], 1, n_init=3, n_iter=1,
                         methods=["bo"])
    assert spec.factory == STUDIES["synthetic"].factory
    assert run_one(spec, tmp_path)["status"] == "done"
    # Write the spec line as a run file from before the move holds it.
    run_file = tmp_path / "runs" / f"{spec.stem}.jsonl"
    lines = run_file.read_text().splitlines()
    first = json.loads(lines[0])
    first["spec"]["factory"] = OLD_SYNTHETIC
    run_file.write_text("\n".join([json.dumps(first), *lines[1:]]) + "\n")
    assert same_spec(JsonLines(run_file).read_raw()[0]["spec"], spec)
    assert run_one(spec, tmp_path)["status"] == "skipped"
    assert not same_spec({**first["spec"], "run": 1}, spec)

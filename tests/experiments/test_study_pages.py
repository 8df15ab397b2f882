"""Each study's page, results/<study>/README.md, is what the generator writes from the committed files."""
import json
import shutil
from pathlib import Path

import pytest

from ubotorch.experiments.cli import main as cli_main
from ubotorch.experiments.reporting.study_headlines import HEADLINES
from ubotorch.experiments.reporting.study_pages import PAGES, build_page, headline_table
from ubotorch.experiments.reporting.study_tables import embed, format_number

RESULTS = Path(__file__).resolve().parents[2] / "results"
STUDIES = sorted(path.name for path in RESULTS.iterdir() if path.is_dir())


def test_every_committed_study_has_a_page_and_a_headline():
    assert set(STUDIES) == set(PAGES) == set(HEADLINES)


@pytest.mark.parametrize("study", STUDIES)
def test_committed_page_is_the_generated_one(study):
    committed = (RESULTS / study / "README.md").read_text()
    assert committed == build_page(RESULTS / study), \
        f"results/{study}/README.md is stale: run `ubotorch reproduce readme results/{study}`"


@pytest.mark.parametrize("study", STUDIES)
def test_page_links_only_to_files_beside_it(study):
    import re

    for target in re.findall(r"\]\(([^)]+)\)", build_page(RESULTS / study)):
        assert (RESULTS / study / target).is_file(), f"results/{study}/README.md links to a missing {target}"


def test_numbers_come_from_the_files(tmp_path):
    # The page and the headline follow the committed summary: change a figure, and both change.
    shutil.copytree(RESULTS / "synthetic", tmp_path / "synthetic")
    summary_path = tmp_path / "synthetic" / "summary.json"
    summary = json.loads(summary_path.read_text())
    before_page, before_table = build_page(tmp_path / "synthetic"), headline_table(tmp_path)
    assert format_number(summary["rkhs"]["ubo"]["mean"]) in before_page
    assert format_number(summary["rkhs"]["ubo"]["mean"]) in before_table
    summary["rkhs"]["ubo"]["mean"] = 1.234567
    summary_path.write_text(json.dumps(summary))
    after_page, after_table = build_page(tmp_path / "synthetic"), headline_table(tmp_path)
    assert "1.235" in after_page and "1.235" in after_table
    assert format_number(summary["rkhs"]["bo"]["mean"]) in after_page


def test_cli_writes_the_page_and_refuses_other_folders(tmp_path, capsys):
    shutil.copytree(RESULTS / "quality_maps", tmp_path / "quality_maps")
    (tmp_path / "quality_maps" / "README.md").write_text("stale\n")
    assert cli_main(["reproduce", "readme", str(tmp_path / "quality_maps")]) == 0
    assert (tmp_path / "quality_maps" / "README.md").read_text() == (RESULTS / "quality_maps" / "README.md").read_text()
    assert sorted(p.name for p in (tmp_path / "quality_maps").iterdir()) == \
        sorted(p.name for p in (RESULTS / "quality_maps").iterdir()), "no temporary file is left behind"
    (tmp_path / "unknown").mkdir()
    with pytest.raises(SystemExit, match="not a study folder"):
        cli_main(["reproduce", "readme", str(tmp_path / "unknown")])


def test_embedded_files_keep_their_text_below_the_page_heading():
    assert embed("# Title\n\n## Part\ntext | a |\n", shift=2) == "### Title\n\n#### Part\ntext | a |\n"


def test_cli_prints_the_readme_table(capsys, monkeypatch):
    monkeypatch.chdir(RESULTS.parent)
    assert cli_main(["reproduce", "readme", "--table"]) == 0
    assert capsys.readouterr().out == headline_table(RESULTS)


def test_the_solver_settings_table_follows_its_file(tmp_path):
    shutil.copytree(RESULTS / "lift_and_shake", tmp_path / "lift_and_shake")
    path = tmp_path / "lift_and_shake" / "solver_settings.json"
    settings = json.loads(path.read_text())
    label = next(iter(settings["settings"]))
    assert f"| {label} | all |" in build_page(tmp_path / "lift_and_shake")
    settings["settings"][label]["all"]["agreement_mujoco"] = 0.1234
    path.write_text(json.dumps(settings))
    assert "| 12.3 % |" in build_page(tmp_path / "lift_and_shake")
    path.unlink()
    assert "A faster PyBullet" not in build_page(tmp_path / "lift_and_shake")

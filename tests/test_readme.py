"""The README's Python quickstart runs as written and does what it says."""
import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def _python_blocks():
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert len(blocks) >= 2, "README.md lost its quickstart or its custom-acquisition example"
    return blocks


def test_quickstart_runs_and_finds_the_safe_basin(capsys):
    namespace = {}
    exec(compile(_python_blocks()[0], "README.md quickstart", "exec"), namespace)
    assert namespace["result"].x_best.item() < 0.2
    assert "safe optimum:" in capsys.readouterr().out


def test_custom_acquisition_example_runs(capsys):
    from ubotorch.acquisition import available_acquisitions, unregister_acquisition

    namespace = {}
    try:
        exec(compile(_python_blocks()[1], "README.md custom acquisition", "exec"), namespace)
        assert {"lcb", "ulcb"} <= set(available_acquisitions())
        assert 0.0 <= namespace["result"].x_best.item() <= 1.0
        assert "ulcb answer:" in capsys.readouterr().out
    finally:
        for name in ("lcb", "ulcb"):
            if name in available_acquisitions():
                unregister_acquisition(name)


def test_readme_test_command_is_the_ci_command():
    ci = (README.parent / ".ci" / "run").read_text()
    assert "python -m pytest -q" in README.read_text()
    assert ci.strip().splitlines()[-1] == "python -m pytest -q"


def _tables(text):
    tables, current = [], []
    for line in text.splitlines() + [""]:
        if line.startswith("|"):
            current.append(line)
        elif current:
            tables.append(current)
            current = []
    return tables


def test_tables_quoted_from_committed_results_are_their_copies():
    # A README table with the header of a committed results table quotes it; after a re-run the
    # quote must be refreshed, so it may not differ from every committed table with that header.
    committed = {}
    for path in sorted((README.parent / "results").rglob("*.md")):
        for table in _tables(path.read_text()):
            committed.setdefault(table[0], []).append(table)
    quoted = [table for table in _tables(README.read_text()) if table[0] in committed]
    assert quoted, "README.md no longer quotes any committed results table"
    for table in quoted:
        assert table in committed[table[0]], f"README.md's table headed {table[0][:60]!r} is not a committed one"

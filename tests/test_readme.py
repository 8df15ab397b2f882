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

"""The README's Python quickstart runs as written and does what it says."""
import re
from pathlib import Path

README = Path(__file__).resolve().parents[1] / "README.md"


def test_quickstart_runs_and_finds_the_safe_basin(capsys):
    blocks = re.findall(r"```python\n(.*?)```", README.read_text(), flags=re.S)
    assert blocks, "README.md has no python block"
    namespace = {}
    exec(compile(blocks[0], "README.md quickstart", "exec"), namespace)
    assert namespace["result"].x_best.item() < 0.2
    assert "safe optimum:" in capsys.readouterr().out


def test_readme_test_command_is_the_ci_command():
    ci = (README.parent / ".ci" / "run").read_text()
    assert "python -m pytest -q" in README.read_text()
    assert ci.strip().splitlines()[-1] == "python -m pytest -q"

"""The documentation site's code runs as written; its quickstart is the README's (tested there)."""
import re
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]
DOCS = ROOT / "docs"


def _python_blocks(path):
    return re.findall(r"```python\n(.*?)```", path.read_text(), flags=re.S)


def test_getting_started_quickstart_is_the_readmes():
    readme_quickstart = _python_blocks(ROOT / "README.md")[0]
    quickstart = _python_blocks(DOCS / "getting_started.md")[0]
    strip = lambda code: [line.split("#")[0].rstrip() for line in code.splitlines()]  # noqa: E731
    assert strip(quickstart) == strip(readme_quickstart), "docs/getting_started.md's quickstart left the README's"


def test_plugin_page_example_registers_working_acquisitions():
    from ubotorch.acquisition import available_acquisitions, unregister_acquisition

    namespace = {}
    try:
        for code in _python_blocks(DOCS / "plugins.md"):
            exec(compile(code, "docs/plugins.md", "exec"), namespace)
        assert {"lcb", "ulcb"} <= set(available_acquisitions())
        result = namespace["optimizer"].run(namespace["RKHS"](), n_iter=2, progress=False)
        assert 0.0 <= result.x_best.item() <= 1.0
    finally:
        for name in ("lcb", "ulcb"):
            if name in available_acquisitions():
                unregister_acquisition(name)


def test_every_page_is_in_the_site_navigation():
    nav = (ROOT / "mkdocs.yml").read_text()
    pages = [p.relative_to(DOCS).as_posix() for p in DOCS.rglob("*.md")]
    assert pages and all(page in nav for page in pages), [page for page in pages if page not in nav]


def test_every_study_page_and_doc_is_in_the_sites_nav():
    # The strict build fails on a page left out of the nav; this says which, without building.
    nav = (ROOT / "mkdocs.yml").read_text()
    pages = [f"results/{page.parent.name}/README.md" for page in sorted((ROOT / "results").glob("*/README.md"))]
    pages += [page.name for page in sorted(DOCS.glob("*.md"))]
    missing = [page for page in pages if f": {page}" not in nav]
    assert not missing, f"mkdocs.yml's nav lacks {missing}"

"""The layers import one way (ARCHITECTURE.md), and no module of the project imports itself back.

tests, benchmarks, ubotorch.benchmarks -> ubotorch.experiments -> simulators -> kinematics; the
ubotorch core imports none of them, and ``import ubotorch`` loads neither PyBullet nor trimesh.
Inside ubotorch.experiments the sub-packages import one way too (``PARTS_ALLOWED``), and so do
those of simulators (``SIMULATOR_PARTS_ALLOWED``); of the core, only ``ubotorch.loop`` imports the loop.
No folder of the three packages holds more than ``MAX_MODULES_PER_FOLDER`` modules.
"""
import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGES = ("ubotorch", "simulators", "kinematics")
CLI_MODULES = {"ubotorch.experiments.cli", "ubotorch.experiments.job.grasp_cli", "ubotorch.experiments.reproduce",
               "ubotorch.experiments.validation.validate_cli"}
EXPERIMENTS = "ubotorch.experiments"
# Inside ubotorch.experiments, which sub-package may import which (the top-level modules are the
# command line: cli, reproduce). A study is found under studies/, the main job under job/, the
# report code under reporting/; the run framework and the loops import no study.
PARTS_ALLOWED = {
    "loops": {"loops"},
    "framework": {"framework", "loops"},
    "reporting": {"reporting", "framework", "studies.protocols"},
    "validation": {"validation", "framework", "reporting"},
    "studies": {"studies", "framework", "reporting"},
    "job": {"job", "studies.protocols", "studies.physical", "validation", "cli"},
    "cli": {"cli"},
    "reproduce": {"reproduce", "framework", "reporting", "loops", "studies.protocols"},
}
# Inside simulators, which sub-package may import which: the objects and the quality metrics
# import no other part, the static grasp builds on both, the lift-and-shake check on the grasp.
SIMULATORS = "simulators"
SIMULATOR_PARTS_ALLOWED = {
    "objects": {"objects"},
    "quality": {"quality"},
    "grasp": {"grasp", "objects", "quality"},
    "dynamic": {"dynamic", "grasp", "objects", "quality"},
    "meshes": {"meshes"},  # the mesh files and the script that writes them
}
# The BO loop sits on the rest of the core (models, acquisition, rules, unscented, design, boundary):
# no core module outside it imports it.
LOOP = "ubotorch.loop"
MAX_MODULES_PER_FOLDER = 12
# The lazy-export helper of every package __init__: standard library only, so every layer may use it.
EVERY_LAYER_MAY_IMPORT = "ubotorch.lazy_exports"


def _module_name(path: Path) -> str:
    parts = list(path.relative_to(ROOT).with_suffix("").parts)
    return ".".join(parts[:-1] if parts[-1] == "__init__" else parts)


def _modules():
    return {_module_name(p): p for package in PACKAGES for p in (ROOT / package).rglob("*.py")}


def _imports(name: str, path: Path, known) -> set:
    """Project modules ``name`` imports anywhere in its file (module level or inside functions)."""
    package = name if path.name == "__init__.py" else name.rpartition(".")[0]
    found = set()
    for node in _runtime_nodes(ast.parse(path.read_text())):
        if isinstance(node, ast.Import):
            targets = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            base = node.module or ""
            if node.level:
                anchor = package.split(".")[: len(package.split(".")) - node.level + 1]
                base = ".".join(anchor + ([base] if base else []))
            targets = [f"{base}.{alias.name}" for alias in node.names] + [base]
        else:
            continue
        for target in targets:
            while target and target not in known:
                target = target.rpartition(".")[0]
            if target and target != name:
                found.add(target)
    return found


def _runtime_nodes(tree):
    """Every node of ``tree`` but those under ``if TYPE_CHECKING:`` (annotations only, never imported)."""
    stack = [tree]
    while stack:
        node = stack.pop()
        yield node
        for child in ast.iter_child_nodes(node):
            if isinstance(child, ast.If) and getattr(child.test, "id", getattr(child.test, "attr", None)) == "TYPE_CHECKING":
                stack.extend(child.orelse)
                continue
            stack.append(child)


@pytest.fixture(scope="module")
def graph():
    modules = _modules()
    return {name: _imports(name, path, modules) for name, path in modules.items()}


def _layer(module: str) -> str:
    if module.startswith("ubotorch.benchmarks"):
        return "benchmarks"
    if module.startswith("ubotorch.experiments"):
        return "experiments"
    return module.split(".")[0]


def test_layers_import_one_way(graph):
    allowed = {
        "ubotorch": {"ubotorch"},
        "kinematics": {"kinematics"},
        "simulators": {"simulators", "kinematics"},
        "experiments": {"experiments", "ubotorch", "simulators", "kinematics"},
        "benchmarks": {"benchmarks", "experiments", "ubotorch", "simulators", "kinematics"},
    }
    wrong = [(m, t) for m, targets in graph.items() for t in targets
             if _layer(t) not in allowed[_layer(m)] and t != EVERY_LAYER_MAY_IMPORT]
    assert not wrong, f"imports against the layers: {wrong}"


def _part(module: str) -> str:
    """``studies.physical`` for ``ubotorch.experiments.studies.physical``; ``framework`` for a framework module."""
    parts = module[len(EXPERIMENTS) + 1:].split(".")
    return ".".join(parts[:2])


def _part_allowed(source: str, target: str) -> bool:
    allowed = PARTS_ALLOWED[_part(source).split(".")[0]]
    return any(_part(target) == name or _part(target).startswith(name + ".") for name in allowed)


def _imports_within(graph, package: str):
    """The (module, target) pairs of imports from one module of ``package`` to another."""
    inside = [(m, t) for m, targets in graph.items() if m.startswith(package + ".")
              for t in targets if t.startswith(package + ".")]
    assert inside, f"no imports between the sub-packages of {package} found"
    return inside


def test_experiments_subpackages_import_one_way(graph):
    wrong = [(m, t) for m, t in _imports_within(graph, EXPERIMENTS) if not _part_allowed(m, t)]
    assert not wrong, f"imports against the sub-packages' layers: {wrong}"


def test_the_subpackage_check_has_teeth():
    assert not _part_allowed("ubotorch.experiments.framework.runner", "ubotorch.experiments.studies.grasp")
    assert not _part_allowed("ubotorch.experiments.job.grasp_job", "ubotorch.experiments.studies.grasp")
    assert _part_allowed("ubotorch.experiments.job.grasp_job", "ubotorch.experiments.studies.physical")
    assert _part_allowed("ubotorch.experiments.studies.grasp", "ubotorch.experiments.framework.spec")


def _simulator_part(module: str) -> str:
    """``grasp`` for ``simulators.grasp.pybullet_sim``; ``""`` for the package ``simulators`` itself."""
    return module[len(SIMULATORS) + 1:].split(".")[0]


def test_simulators_subpackages_import_one_way(graph):
    wrong = [(m, t) for m, t in _imports_within(graph, SIMULATORS) if not _simulator_part_allowed(m, t)]
    assert not wrong, f"imports against the simulators' sub-packages' layers: {wrong}"


def _simulator_part_allowed(source: str, target: str) -> bool:
    return _simulator_part(target) in SIMULATOR_PARTS_ALLOWED[_simulator_part(source)]


def test_the_simulators_check_has_teeth():
    assert _simulator_part_allowed("simulators.dynamic.render", "simulators.grasp.render")
    assert not _simulator_part_allowed("simulators.grasp.pybullet_sim", "simulators.dynamic.validator")
    assert not _simulator_part_allowed("simulators.quality.hold_margin", "simulators.grasp.result")


def test_every_simulator_module_is_in_a_subpackage():
    # A module at the top of simulators would be a part of its own, unknown to SIMULATOR_PARTS_ALLOWED.
    assert {_simulator_part(m) for m in _modules() if m.startswith(SIMULATORS + ".")} == set(SIMULATOR_PARTS_ALLOWED)


def test_only_the_loop_imports_the_loop(graph):
    core = [m for m in graph if _layer(m) == "ubotorch"]
    assert any(m.startswith(LOOP + ".") for m in core)
    wrong = [(m, t) for m in core if not (m == LOOP or m.startswith(LOOP + ".")) for t in graph[m]
             if t == LOOP or t.startswith(LOOP + ".")]
    assert not wrong, f"core modules below the loop import it: {wrong}"


def _module_counts():
    folders = [ROOT / package for package in PACKAGES]
    folders += [init.parent for package in PACKAGES for init in (ROOT / package).rglob("*/__init__.py")]
    return {str(folder.relative_to(ROOT)): len([f for f in folder.glob("*.py") if f.name != "__init__.py"])
            for folder in folders}


def test_no_folder_holds_more_than_a_dozen_modules():
    counts = _module_counts()
    assert {"ubotorch", "ubotorch/experiments/job", "simulators/grasp", "kinematics"} <= set(counts), counts
    assert not {k: v for k, v in counts.items() if v > MAX_MODULES_PER_FOLDER}, counts


def test_no_library_module_imports_a_cli_module(graph):
    wrong = [(m, t) for m, targets in graph.items() if m not in CLI_MODULES for t in targets if t in CLI_MODULES]
    assert not wrong, wrong


def test_no_import_cycles(graph):
    # Depth-first search for a back edge; the cycle is reported as the chain of modules.
    state, stack = {}, []

    def visit(module):
        state[module] = "open"
        stack.append(module)
        for target in sorted(graph.get(module, ())):
            if state.get(target) == "open":
                raise AssertionError("import cycle: " + " -> ".join(stack[stack.index(target):] + [target]))
            if target not in state:
                visit(target)
        stack.pop()
        state[module] = "done"

    for module in sorted(graph):
        if module not in state:
            visit(module)


def test_the_cycle_check_has_teeth():
    with pytest.raises(AssertionError, match="a -> b -> a"):
        test_no_import_cycles({"a": {"b"}, "b": {"a"}})


def test_the_helper_every_layer_imports_imports_nothing_of_the_project(graph):
    assert graph[EVERY_LAYER_MAY_IMPORT] <= {"ubotorch"}


def test_import_ubotorch_loads_no_simulator():
    code = ("import sys, ubotorch, ubotorch.loop.bayesian_optimizer, ubotorch.acquisition, ubotorch.unscented, ubotorch.evaluation; "
            "from ubotorch import BayesianOptimizer, RKHS; "
            "print(sorted(m for m in ('pybullet', 'trimesh', 'kinematics', 'simulators', 'ubotorch.experiments', "
            "'botorch') if m in sys.modules))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    assert out.strip() == "[]"


def test_a_bad_option_is_refused_before_torch_loads():
    code = ("import sys\nfrom ubotorch.experiments.cli import main\ntry:\n    main(['grasp', '--iters', '-3'])\n"
            "except SystemExit as exit:\n    print(exit.code, 'torch' in sys.modules, 'pybullet' in sys.modules)")
    result = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True)
    assert result.stdout.split() == ["2", "False", "False"]
    assert "--iters must be >= 0" in result.stderr

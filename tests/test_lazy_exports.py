"""The lazy-export helper of the packages' ``__init__``: names resolve on first use, once, and only listed ones."""
import subprocess
import sys
from pathlib import Path

import pytest

from ubotorch.lazy_exports import lazy_exports

ROOT = Path(__file__).resolve().parents[1]


def test_a_name_is_imported_on_first_use_and_bound():
    namespace = {}
    exported, getattr_, dir_ = lazy_exports("json", {"decoder": ("JSONDecoder",), "encoder": ("JSONEncoder",)},
                                            namespace)
    assert exported == ["JSONDecoder", "JSONEncoder"]
    import json.decoder

    assert getattr_("JSONDecoder") is json.decoder.JSONDecoder
    assert namespace == {"JSONDecoder": json.decoder.JSONDecoder}
    assert dir_() == ["JSONDecoder", "JSONEncoder"]
    with pytest.raises(AttributeError, match="'json' has no attribute 'nothing'"):
        getattr_("nothing")


def test_a_name_listed_twice_is_refused():
    with pytest.raises(ValueError, match="'x' is exported by both 'a' and 'b'"):
        lazy_exports("package", {"a": ("x",), "b": ("x",)}, {})


@pytest.mark.parametrize("package", ["ubotorch", "ubotorch.loop", "ubotorch.benchmarks", "kinematics", "simulators",
                                     "simulators.objects", "simulators.quality", "simulators.grasp",
                                     "simulators.dynamic"])
def test_every_exported_name_resolves(package):
    code = (f"import importlib; p = importlib.import_module({package!r}); "
            "missing = [n for n in p.__all__ if getattr(p, n, None) is None]; "
            "print(missing, set(dir(p)) >= set(p.__all__))")
    out = subprocess.run([sys.executable, "-c", code], cwd=ROOT, capture_output=True, text=True, check=True).stdout
    assert out.split() == ["[]", "True"]

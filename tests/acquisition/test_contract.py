"""The plug-in contract: every registered acquisition passes check_acquisition; plug-ins load by
module path, by file and by entry point, once, with clear errors."""
import sys

import pytest

from ubotorch.acquisition import (
    available_acquisitions,
    get_acquisition,
    load_entry_point_plugins,
    load_plugin,
    register_acquisition,
    unregister_acquisition,
)
from ubotorch.acquisition import registry as registry_module
from ubotorch.testing import PROPERTIES, check_acquisition

# How each built-in combines its m per-sample values (check_acquisition's default is "mean").
# LogEI is log(mean_i EI_i); ULogEI sums w_j log(mean_i EI_i(x_j)), a function of the m samples
# jointly that no per-sample value determines, so only order/duplication invariance applies.
REDUCTIONS = {"logei": "logmeanexp", "ulogei": None}

PLUGIN_SOURCE = '''
import torch
from torch import nn
from ubotorch.acquisition import register_acquisition


@register_acquisition("{name}")
class LowerBound(nn.Module):
    """LB(x) = 1/m sum_i (mu_i - 2 sigma_i)."""

    def __init__(self, model):
        super().__init__()
        self.model = model

    def forward(self, X):
        mean, variance = self.model.posterior(X.squeeze(-2))
        return (mean - 2.0 * variance.clamp_min(1e-12).sqrt()).mean(0)
'''


@pytest.mark.parametrize("name", available_acquisitions())
def test_every_registered_acquisition_passes_the_contract(name):
    assert check_acquisition(name, hyperparameter_reduction=REDUCTIONS.get(name, "mean")) == list(PROPERTIES)


@pytest.fixture
def plugin_dir(tmp_path, monkeypatch):
    monkeypatch.syspath_prepend(str(tmp_path))
    before = set(registry_module._REGISTRY)
    modules = set(sys.modules)
    yield tmp_path
    for name in set(registry_module._REGISTRY) - before:
        unregister_acquisition(name)
    for name in set(sys.modules) - modules:
        if name.startswith(("ubotorch_plugin_", "my_acq")):
            del sys.modules[name]


def test_load_plugin_by_module_path_registers_once(plugin_dir):
    (plugin_dir / "my_acq_module.py").write_text(PLUGIN_SOURCE.format(name="test-lb-module"))
    module = load_plugin("my_acq_module")
    cls = get_acquisition("test-lb-module")
    assert cls is module.LowerBound
    assert load_plugin("my_acq_module") is module  # a second load is harmless: same module, same class
    check_acquisition("test-lb-module", dims=(2,))


def test_load_plugin_by_file_is_idempotent(plugin_dir):
    path = plugin_dir / "lb-file.py"
    path.write_text(PLUGIN_SOURCE.format(name="test-lb-file"))
    module = load_plugin(str(path))
    assert get_acquisition("test-lb-file") is module.LowerBound
    assert load_plugin(str(path)) is module
    assert available_acquisitions().count("test-lb-file") == 1


def test_a_second_file_with_a_taken_name_is_a_collision(plugin_dir):
    (plugin_dir / "first.py").write_text(PLUGIN_SOURCE.format(name="test-lb-clash"))
    (plugin_dir / "second.py").write_text(PLUGIN_SOURCE.format(name="test-lb-clash"))
    load_plugin(str(plugin_dir / "first.py"))
    with pytest.raises(ImportError, match="second.py.*already registered") as info:
        load_plugin(str(plugin_dir / "second.py"))
    assert isinstance(info.value.__cause__, ValueError)
    with pytest.raises(ValueError, match="'ei' is already registered"):
        register_acquisition("ei")(get_acquisition("test-lb-clash"))
    # override=True replaces on purpose (re-running a notebook cell that defines the class).
    replacement = type("Replacement", (get_acquisition("test-lb-clash"),), {})
    register_acquisition("test-lb-clash", override=True)(replacement)
    assert get_acquisition("test-lb-clash") is replacement


def test_plugin_errors_name_the_argument(plugin_dir):
    with pytest.raises(FileNotFoundError, match="plugin 'nowhere/acq.py': no such file"):
        load_plugin("nowhere/acq.py")
    with pytest.raises(ImportError, match="plugin 'no_such_module_xyz': no module named 'no_such_module_xyz'"):
        load_plugin("no_such_module_xyz")
    (plugin_dir / "my_acq_broken.py").write_text("import no_such_dependency_xyz\n")
    with pytest.raises(ImportError, match="plugin 'my_acq_broken': importing it raised ModuleNotFoundError"):
        load_plugin("my_acq_broken")
    (plugin_dir / "raises.py").write_text("raise RuntimeError('boom')\n")
    with pytest.raises(ImportError, match=r"raises.py.*RuntimeError: boom"):
        load_plugin(str(plugin_dir / "raises.py"))
    assert not any(name.startswith("ubotorch_plugin_raises") for name in sys.modules)  # no half-imported module
    with pytest.raises(ValueError, match="plugin must be"):
        load_plugin("  ")


def test_entry_points_load_each_once(plugin_dir):
    (plugin_dir / "my_acq_ep.py").write_text(PLUGIN_SOURCE.format(name="test-lb-ep-module"))
    (plugin_dir / "my_acq_ep_obj.py").write_text(PLUGIN_SOURCE.replace('@register_acquisition("{name}")\n', ""))
    dist = plugin_dir / "my_acq_dist-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: my-acq-dist\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text(
        "[ubotorch.test_acquisitions]\nmodule-style = my_acq_ep\ntest-lb-ep-object = my_acq_ep_obj:LowerBound\n"
    )
    loaded = load_entry_point_plugins("ubotorch.test_acquisitions")
    assert sorted(loaded) == ["module-style", "test-lb-ep-object"]
    assert get_acquisition("test-lb-ep-module").__module__ == "my_acq_ep"
    assert get_acquisition("test-lb-ep-object") is sys.modules["my_acq_ep_obj"].LowerBound
    assert load_entry_point_plugins("ubotorch.test_acquisitions") == []  # each entry point once
    registry_module._LOADED_ENTRY_POINTS.clear()
    assert sorted(load_entry_point_plugins("ubotorch.test_acquisitions")) == loaded  # re-loading is harmless
    registry_module._LOADED_ENTRY_POINTS.clear()


def test_a_broken_entry_point_names_itself(plugin_dir):
    dist = plugin_dir / "broken_dist-1.0.dist-info"
    dist.mkdir()
    (dist / "METADATA").write_text("Metadata-Version: 2.1\nName: broken-dist\nVersion: 1.0\n")
    (dist / "entry_points.txt").write_text("[ubotorch.test_broken]\nbad = no_such_module_xyz\n")
    with pytest.raises(ImportError, match="entry point 'bad' = 'no_such_module_xyz'.*broken-dist"):
        load_entry_point_plugins("ubotorch.test_broken")


def test_the_default_group_loads_without_error():
    load_entry_point_plugins()  # whatever is installed (usually nothing) loads cleanly

"""simulators.objects.catalog: object names, Placement validation and overrides, default placements, cheap import."""

import dataclasses
import subprocess
import sys

import pytest

from simulators.objects.catalog import OBJECT_NAMES, Placement, default_placement


def test_object_names_exist_once():
    from simulators.objects import shapes as objects

    assert OBJECT_NAMES == ("bottle", "mug", "glass", "drill")
    assert objects.OBJECT_NAMES is OBJECT_NAMES


def test_default_placements():
    assert default_placement("bottle") == Placement(facet=2, thumb=1, reach=0.095, lateral=-0.024)
    assert default_placement("glass") == Placement()
    for name in ("mug", "drill", "my_mesh.obj", None):
        assert default_placement(name) == Placement()
    generic = Placement()
    assert (generic.facet, generic.thumb, generic.reach, generic.lateral) == (0, 0, 0.06, 0.0)
    assert (generic.standoff, generic.opposition, generic.dz_range) == (0.005, 0.9, 0.02)


def test_placement_is_frozen_and_overrides():
    placement = default_placement("bottle")
    with pytest.raises(dataclasses.FrozenInstanceError):
        placement.facet = 3
    assert placement.override() is placement
    assert placement.override(facet=None, thumb=None) is placement
    changed = placement.override(thumb=3, standoff=0.01)
    assert changed == Placement(facet=2, thumb=3, reach=0.095, lateral=-0.024, standoff=0.01)
    with pytest.raises(TypeError, match="no field colour"):
        placement.override(colour=1)


@pytest.mark.parametrize("kwargs, match", [
    ({"facet": 6}, "facet"), ({"facet": -1}, "facet"), ({"facet": 1.0}, "facet"), ({"facet": True}, "facet"),
    ({"thumb": 4}, "thumb"), ({"standoff": -0.001}, "standoff"), ({"dz_range": -1.0}, "dz_range"),
    ({"reach": float("nan")}, "reach"), ({"lateral": "0"}, "lateral"), ({"opposition": float("inf")}, "opposition"),
])
def test_bad_placements(kwargs, match):
    with pytest.raises(ValueError, match=match):
        Placement(**kwargs)


def test_catalog_import_is_cheap():
    code = ("import sys, simulators.objects.catalog, kinematics\n"
            "heavy = [m for m in ('pybullet', 'trimesh', 'torch', 'simulators.grasp.pybullet_sim') if m in sys.modules]\n"
            "print(heavy)\n")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, check=True)
    assert out.stdout.strip() == "[]", out.stdout + out.stderr


def test_lazy_exports_resolve():
    import kinematics
    import simulators

    for package in (kinematics, simulators):
        for name in package.__all__:
            assert getattr(package, name) is not None
        assert set(package.__all__) <= set(dir(package))
        with pytest.raises(AttributeError, match="no attribute"):
            getattr(package, "nope")
    assert callable(simulators.quality_map)  # the function (of simulators.quality.maps), not a submodule

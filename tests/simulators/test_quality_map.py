"""quality_map on a small grid, and its heat map."""

import numpy as np

from simulators.pybullet_sim import PyBulletGraspSimulator
from simulators.quality_map import quality_map, save_quality_map_png


def test_small_quality_map(tmp_path):
    simulator = PyBulletGraspSimulator("bottle")
    values, path = quality_map(simulator, 4, tmp_path / "map.png")
    simulator.close()
    assert values.shape == (4, 4)
    assert np.all(values >= 0) and np.isfinite(values).all()
    assert open(path, "rb").read(8) == b"\x89PNG\r\n\x1a\n"


def test_save_quality_map_png(tmp_path):
    path = save_quality_map_png(np.arange(9.0).reshape(3, 3), tmp_path / "m.png", title="t")
    assert open(path, "rb").read(8) == b"\x89PNG\r\n\x1a\n"

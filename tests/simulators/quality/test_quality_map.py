"""quality_grid (cell centres, rows dy, trailing 0.5), quality_map on a small grid, and its heat map."""

import numpy as np
import pytest
import torch

from simulators.grasp.pybullet_sim import PyBulletGraspSimulator
from simulators.quality.maps import quality_grid, quality_map, save_quality_map_png


def test_quality_grid_cells_and_trailing_params():
    seen = []

    def objective(x):
        assert isinstance(x, torch.Tensor) and x.dtype == torch.float64
        seen.append(x.tolist())
        return 10 * float(x[1]) + float(x[0]) + float(x[2:].sum())

    values = quality_grid(objective, 4, dims=4)
    centres = (np.arange(4) + 0.5) / 4
    assert values.shape == (4, 4) and values.dtype == np.float64
    # Rows are dy, columns dx, the trailing parameters stay at 0.5.
    np.testing.assert_array_equal(values, 10 * centres[:, None] + centres[None, :] + 1.0)
    assert seen[1] == [centres[1], centres[0], 0.5, 0.5]
    assert len(seen) == 16


@pytest.mark.parametrize("kwargs, match", [
    ({"resolution": 0}, "resolution"), ({"resolution": 2.0}, "resolution"), ({"resolution": True}, "resolution"),
    ({"resolution": 2, "dims": 1}, "dims"),
])
def test_quality_grid_bad_arguments(kwargs, match):
    with pytest.raises(ValueError, match=match):
        quality_grid(lambda x: 0.0, **kwargs)


def test_quality_grid_does_not_catch():
    def failing(x):
        raise RuntimeError("boom")

    with pytest.raises(RuntimeError, match="boom"):
        quality_grid(failing, 2)


def test_small_quality_map(tmp_path):
    simulator = PyBulletGraspSimulator("bottle")
    values, path = quality_map(simulator, 4, tmp_path / "map.png")
    centres = (np.arange(4) + 0.5) / 4
    assert values[1, 2] == simulator.grasp([centres[2], centres[1]]).quality
    simulator.close()
    assert values.shape == (4, 4)
    assert np.all(values >= 0) and np.isfinite(values).all()
    assert open(path, "rb").read(8) == b"\x89PNG\r\n\x1a\n"


def test_save_quality_map_png(tmp_path):
    path = save_quality_map_png(np.arange(9.0).reshape(3, 3), tmp_path / "m.png", title="t")
    assert open(path, "rb").read(8) == b"\x89PNG\r\n\x1a\n"

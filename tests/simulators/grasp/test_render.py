"""render_grasp writes a real PNG with a non-trivial picture."""

import struct

import numpy as np
import pytest

from simulators.grasp.pybullet_sim import PyBulletGraspSimulator
from simulators.grasp.render import render_grasp


@pytest.fixture(scope="module")
def simulator():
    sim = PyBulletGraspSimulator("bottle")
    yield sim
    sim.close()


def test_render_writes_png(simulator, tmp_path):
    result = simulator.grasp([0.5, 0.5])
    path = render_grasp(result, tmp_path / "grasp.png", simulator=simulator, width=160, height=120)
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", data[16:24])
    assert (width, height) == (160, 120)
    import matplotlib.image

    pixels = matplotlib.image.imread(path)
    assert pixels.shape[:2] == (120, 160)
    assert np.unique(pixels.reshape(-1, pixels.shape[-1]), axis=0).shape[0] > 20


def test_render_from_the_result_alone_matches(simulator, tmp_path):
    import matplotlib.image

    result = simulator.grasp([0.5, 0.5])
    with_simulator = render_grasp(result, tmp_path / "a.png", simulator=simulator, width=96, height=96)
    alone = render_grasp(result, tmp_path / "b.png", width=96, height=96)
    np.testing.assert_array_equal(matplotlib.image.imread(with_simulator), matplotlib.image.imread(alone))


def test_rendering_leaves_the_matplotlib_backend_alone(simulator, tmp_path):
    # A notebook's inline backend must survive a render (and a saved quality map).
    import matplotlib

    from simulators.quality.maps import save_quality_map_png

    previous = matplotlib.get_backend()
    matplotlib.use("svg")
    try:
        render_grasp(simulator.grasp([0.5, 0.5]), tmp_path / "grasp.png", simulator=simulator, width=64, height=64)
        save_quality_map_png(np.eye(3), tmp_path / "map.png")
        assert matplotlib.get_backend() == "svg"
    finally:
        matplotlib.use(previous)

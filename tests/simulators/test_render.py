"""render_grasp writes a real PNG with a non-trivial picture."""

import struct

import numpy as np
import pytest

from simulators.pybullet_sim import PyBulletGraspSimulator
from simulators.render import render_grasp


@pytest.fixture(scope="module")
def simulator():
    sim = PyBulletGraspSimulator("bottle")
    yield sim
    sim.close()


def test_render_writes_png(simulator, tmp_path):
    result = simulator.grasp([0.5, 0.5])
    path = render_grasp(simulator, result, tmp_path / "grasp.png", width=160, height=120)
    data = open(path, "rb").read()
    assert data[:8] == b"\x89PNG\r\n\x1a\n"
    width, height = struct.unpack(">II", data[16:24])
    assert (width, height) == (160, 120)
    import matplotlib.image

    pixels = matplotlib.image.imread(path)
    assert pixels.shape[:2] == (120, 160)
    assert np.unique(pixels.reshape(-1, pixels.shape[-1]), axis=0).shape[0] > 20

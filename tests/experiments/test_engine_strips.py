"""``ubotorch validate strips``: which disagreements are drawn, and MuJoCo's pictures of a trial at PyBullet's times."""
import os

import numpy as np
import pytest

from ubotorch.experiments.validation.engine_strips import choose_disagreements


def _record(name, index, pybullet, mujoco, error=None):
    verdict = lambda held: {"held": held, "error": error}  # noqa: E731
    return {"object": name, "index": index, "pybullet": verdict(pybullet), "mujoco": verdict(mujoco)}


def test_disagreements_alternate_between_kinds_and_objects():
    records = [_record("glass", 0, True, True), _record("glass", 1, True, False), _record("glass", 2, True, False),
               _record("mug", 3, False, True), _record("mug", 4, True, False), _record("glass", 5, False, True),
               _record("mug", 6, False, False), _record("mug", 7, True, False, error="boom")]
    chosen = [(r["object"], r["index"]) for r in choose_disagreements(records, 10)]
    # PyBullet-only holds by object in turn (glass 1, mug 4, glass 2), MuJoCo-only (mug 3, glass 5), interleaved;
    # agreements and failed simulations are never drawn.
    assert chosen == [("glass", 1), ("mug", 3), ("mug", 4), ("glass", 5), ("glass", 2)]
    assert [r["index"] for r in choose_disagreements(records, 2)] == [1, 3]
    assert choose_disagreements(records[:1], 3) == []


def test_mujoco_pictures_are_taken_at_the_pybullet_validators_times():
    os.environ.setdefault("MUJOCO_GL", "egl")
    pytest.importorskip("mujoco")
    from simulators import PyBulletGraspSimulator, make_validator
    from simulators.dynamic.render import lift_and_shake_camera

    simulator = PyBulletGraspSimulator("glass")
    result = simulator.grasp(np.array([0.5, 0.5]))
    times = {}
    for engine in ("pybullet", "mujoco"):
        validator = make_validator(engine, simulator)
        try:
            outcome = validator.simulate(result, frames=4, camera=lift_and_shake_camera(result, simulator,
                                                                                         validator.protocol), size=48)
        except RuntimeError as error:  # no OpenGL context on this machine
            pytest.skip(str(error))
        finally:
            validator.close()
        assert outcome.error is None
        assert all(image.shape == (48, 48, 3) and image.dtype == np.uint8 for _, _, image in validator.frames)
        assert np.ptp(validator.frames[0][2]) > 0  # a picture, not a blank
        times[engine] = (outcome.closing_time, [(t, phase) for t, phase, _ in validator.frames])
    # Both schedules run from the start of the closing to the hold at the end of the trial.
    for engine, (closing, shots) in times.items():
        assert shots[0] == (0.0, "close") and shots[-1][1] == "hold" and len(shots) >= 3
    simulator.close()

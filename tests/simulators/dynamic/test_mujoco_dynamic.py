"""The MuJoCo referee of the lift and shake: the same object and hand, the same verdicts on clear
cases (a firm glass grasp holds, no contact drops), and the cross-check command (smoke size)."""
import json
import types

import numpy as np
import pytest

pytest.importorskip("mujoco")

from simulators.dynamic.validator import DynamicGraspValidator, LiftAndShake  # noqa: E402
from simulators.dynamic.engines import make_validator  # noqa: E402
from simulators.dynamic.mujoco_model import convex_parts  # noqa: E402
from ubotorch.experiments.validation.calibrate import calibrate, engine_agreement  # noqa: E402
from ubotorch.experiments.cli import main as cli_main  # noqa: E402
from ubotorch.experiments.validation.validate import validate_result  # noqa: E402

FIRM = (0.6, 0.4)


@pytest.fixture(scope="module")
def referee(glass, cache):
    validator = make_validator("mujoco", glass, LiftAndShake(), cache)
    yield validator
    validator.close()


def test_the_mujoco_world_has_the_same_object_and_hand(referee, glass, cache):
    world = referee.world
    assert world.model.body_mass[world.item] == pytest.approx(referee.mass, rel=1e-12)
    assert np.allclose(world.model.body_inertia[world.item], referee.item.moments, rtol=1e-9)
    parts = convex_parts(referee.parts)
    assert len(world.item_geoms) == len(parts) == referee.parts.read_text().count("\no ") + \
        referee.parts.read_text().startswith("o ")
    assert len(world.hand_qpos) == 11 and world.model.dof_armature[world.hand_dof[0]] == referee.protocol.armature
    assert referee.mass == DynamicGraspValidator(glass, cache_dir=cache).mass


def test_a_firm_grasp_holds_and_no_contact_drops_in_mujoco(referee, glass):
    outcome = referee.trial(FIRM)
    assert outcome.error is None and outcome.held and outcome.in_contact and outcome.displacement < 0.01
    assert outcome.lifted == pytest.approx(referee.protocol.lift_height, abs=0.003)
    assert outcome.lift_force is not None and outcome.lift_force[2] > 0.8  # the hand carries the weight
    pose = glass.hand_pose(FIRM)
    pose[:3, 3] += 0.3 * np.array(glass.obb.facet(glass.facet).normal)  # 30 cm away from the facet
    missed = referee.simulate(glass.grasp_at(pose))
    assert not missed.held and not missed.in_contact and missed.error is None and missed.lift_force is None


def test_the_cross_check_writes_both_engines_and_their_agreement(tmp_path, cache):
    out = tmp_path / "calibration.json"
    summary = calibrate(out, grasps=2, objects=["glass"], cache_dir=cache)
    written = json.loads(out.read_text())
    assert written["engines"] == ["pybullet", "mujoco"] and len(written["grasps"]) == 2
    assert 0.0 <= written["agreement"] <= 1.0 and written["classes"]["light"]["grasps"] == 2
    assert written["classes"]["heavy"]["grasps"] == 0 and summary["agreement"] == written["agreement"]
    for record in written["grasps"]:
        assert {"pybullet", "mujoco"} <= set(record) and record["pybullet"]["quality"] == record["quality"]
    before = out.read_text()
    calibrate(out, grasps=2, objects=["glass"], cache_dir=cache)  # a rerun keeps what it holds
    assert json.loads(out.read_text())["grasps"] == json.loads(before)["grasps"]
    other = {**written, "grasps": [*written["grasps"], {**written["grasps"][0], "object": "mug"}]}
    out.write_text(json.dumps(other))
    calibrate(out, grasps=2, objects=["glass"], cache_dir=cache)  # an object not asked for stays
    assert [r["object"] for r in json.loads(out.read_text())["grasps"]] == ["glass", "glass", "mug"]
    kept = out.read_text()
    with pytest.raises(ValueError, match="other settings \\(grasps_per_object\\)"):
        calibrate(out, grasps=3, objects=["glass"], cache_dir=cache)
    assert out.read_text() == kept


def test_agreement_counts_each_disagreement():
    def record(a, b, slip_a, slip_b):
        return {"pybullet": {"held": a, "displacement": slip_a, "error": None},
                "mujoco": {"held": b, "displacement": slip_b, "error": None}}

    records = [record(True, True, 0.001, 0.002), record(False, True, 0.1, 0.01), record(False, False, 0.2, 0.15),
               record(True, False, 0.003, 0.12)]
    summary = engine_agreement(records)
    assert summary["agreement"] == 0.5 and summary["pybullet_only"] == 1 and summary["mujoco_only"] == 1
    assert summary["both_held"] == 1 and summary["both_dropped"] == 1
    # Ranks (1, 3, 4, 2) against (1, 2, 4, 3): 1 - 6 Σd² / (n (n² - 1)) = 1 - 12 / 60.
    assert summary["rank_correlation"] == pytest.approx(0.8)


def test_the_validate_command_runs_the_referee_and_the_calibration(tmp_path, cache, capsys):
    job = {"job": {"object": "glass", "dims": 2, "input_noise": 0.03, "seed": 0, "facet": 2, "thumb": 0},
           "x_best": list(FIRM), "object": "glass", "method": "ubo"}
    (tmp_path / "result.json").write_text(json.dumps(job))
    summary = validate_result(tmp_path / "result.json", 1, cache_dir=cache, engine="mujoco")
    assert summary["engine"] == "mujoco" and summary["nominal"]["held"] and "picture" not in summary
    assert json.loads((tmp_path / "validation.jsonl").read_text().splitlines()[0])["engine"] == "mujoco"
    with pytest.raises(SystemExit):
        cli_main(["validate", "calibrate", "--grasps", "0", "--out", str(tmp_path / "c.json")])
    assert "--grasps must be >= 1" in capsys.readouterr().err


def test_mujoco_keeps_its_own_step_whatever_the_protocol_step():
    from simulators.dynamic.mujoco_validator import PHYSICS_STEP, MuJoCoGraspValidator

    for step, substeps in ((1.0 / 240.0, 4), (1.0 / 160.0, 6), (1.0 / 120.0, 8)):
        fake = types.SimpleNamespace(protocol=LiftAndShake(time_step=step))
        assert MuJoCoGraspValidator.substeps.fget(fake) == substeps
        assert step / substeps == pytest.approx(PHYSICS_STEP)

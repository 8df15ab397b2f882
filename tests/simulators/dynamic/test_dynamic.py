"""Lift-and-shake validation: the same grasp gives the same outcome, the motors and the schedule
are what the protocol says, and broken meshes or failed PyBullet calls give a clear error or a
recorded failure, never a lost batch (the physics itself: ``test_lift_and_shake_physics``)."""
import dataclasses
import math
import types

import numpy as np
import pybullet as p
import pytest
import trimesh

import simulators.dynamic.validator as dynamic
import simulators.dynamic.body as dynamic_body
from simulators.dynamic.validator import DynamicGraspValidator, LiftAndShake
from simulators.dynamic.outcome import unsimulated
from simulators.dynamic.lift_and_shake import parse_override
from simulators.dynamic.body import convex_decomposition, mass_properties
from simulators.dynamic.render import render_lift_and_shake

# The glass from the side (facet 2, thumb 0): the fingers wrap around it and the thumb opposes them.
FIRM = (0.6, 0.4)
# A trial of about a second of simulated time, for the tests that need not run the real protocol.
SHORT = LiftAndShake(close_time=0.5, rest_time=0.1, lift_height=0.05, lift_time=0.2, shake_frequency=5.0,
                     shake_cycles=1, hold_time=0.1)


@pytest.fixture(scope="module")
def validator(glass, cache):
    validator = DynamicGraspValidator(glass, cache_dir=cache)
    yield validator
    validator.close()


def _same(a, b):
    return {k: v for k, v in a.to_dict().items() if k != "seconds"} == \
        {k: v for k, v in b.to_dict().items() if k != "seconds"}


def test_the_same_grasp_gives_the_same_outcome(glass, validator, cache):
    first, again = validator.trial(FIRM), validator.trial(FIRM)
    other = DynamicGraspValidator(glass, cache_dir=cache)
    try:
        assert _same(first, again) and _same(first, other.trial(FIRM))
    finally:
        other.close()


def test_the_validator_leaves_the_static_grasp_unchanged(glass, validator):
    before = glass.grasp(FIRM)
    validator.trial(FIRM)
    after = glass.grasp(FIRM)
    assert after.quality == before.quality and np.array_equal(after.joint_angles, before.joint_angles)


def test_an_approach_collision_is_not_simulated_and_not_held(glass, validator):
    collided = dataclasses.replace(glass.grasp(FIRM), collided_at_approach=True)
    outcome = validator.simulate(collided)
    assert outcome.collided_at_approach and not outcome.held and math.isnan(outcome.displacement)
    assert outcome == unsimulated(collided)
    failed = unsimulated(None, error="static grasp: boom")
    assert failed.error == "static grasp: boom" and not failed.collided_at_approach and failed.quality == 0.0
    assert failed.to_dict()["displacement"] is None


def test_a_failed_pybullet_call_is_a_recorded_failure_and_the_next_trial_works(glass, cache, monkeypatch):
    validator = DynamicGraspValidator(glass, SHORT, cache_dir=cache)
    reference = validator.trial(FIRM)

    def broken(*args, **kwargs):
        raise p.error("the physics server died")

    with monkeypatch.context() as patch:
        patch.setattr(dynamic.p, "stepSimulation", broken)
        failed = validator.trial(FIRM)
    assert not failed.held and "the physics server died" in failed.error and failed.quality == reference.quality
    assert _same(validator.trial(FIRM), reference)  # a rebuilt client, the same outcome
    with monkeypatch.context() as patch:
        patch.setattr(glass, "grasp", broken)
        static = validator.trial(FIRM)
    assert static.error.startswith("static grasp") and not static.held
    validator.close()


def test_a_mesh_without_volume_is_a_clear_error(glass, cache):
    box = trimesh.creation.box(extents=(0.05, 0.05, 0.1))
    broken = trimesh.Trimesh(box.vertices, box.faces[1:], process=False)  # one triangle missing
    stub = types.SimpleNamespace(mesh=broken, synergy=glass.synergy, hand=glass.hand)
    with pytest.raises(ValueError, match="enclose a volume"):
        DynamicGraspValidator(stub, cache_dir=cache)


def test_a_failed_decomposition_is_a_clear_error_and_leaves_no_file(tmp_path, monkeypatch):
    box = trimesh.creation.box(extents=(0.05, 0.05, 0.1))

    def broken(*args, **kwargs):
        raise p.error("vhacd crashed")

    monkeypatch.setattr(dynamic_body.p, "vhacd", broken)
    with pytest.raises(ValueError, match="V-HACD convex decomposition failed: vhacd crashed"):
        convex_decomposition(box, tmp_path)
    monkeypatch.setattr(dynamic_body.p, "vhacd", lambda *args, **kwargs: None)  # writes nothing
    with pytest.raises(ValueError, match="no convex part"):
        convex_decomposition(box, tmp_path)
    assert not list(tmp_path.rglob("*.obj"))


def test_the_decomposition_is_computed_once_per_mesh(tmp_path, monkeypatch):
    box = trimesh.creation.box(extents=(0.05, 0.05, 0.1))
    calls = []
    real = dynamic_body.p.vhacd
    monkeypatch.setattr(dynamic_body.p, "vhacd", lambda *args, **kwargs: calls.append(1) or real(*args, **kwargs))
    first = convex_decomposition(box, tmp_path)
    assert convex_decomposition(box, tmp_path) == first and len(calls) == 1
    monkeypatch.setenv(dynamic_body.VHACD_CACHE_ENV, str(tmp_path))
    assert convex_decomposition(box) == first and len(calls) == 1
    assert "o " in first.read_text()


def test_mass_is_density_times_volume_with_the_box_inertia():
    box = trimesh.creation.box(extents=(0.02, 0.04, 0.10))
    mass, centre, moments, axes = mass_properties(box, 850.0)
    assert mass == pytest.approx(850.0 * 0.02 * 0.04 * 0.10, rel=1e-12)
    assert np.allclose(centre, 0.0, atol=1e-15)
    # I = m/12 (b² + c²) about each axis, ascending: about x (0.04, 0.10) is the largest.
    expected = mass / 12.0 * np.array([0.02**2 + 0.04**2, 0.02**2 + 0.10**2, 0.04**2 + 0.10**2])
    assert np.allclose(moments, expected, rtol=1e-10)
    assert np.allclose(axes @ np.diag(moments) @ axes.T, box.moment_inertia * 850.0, atol=1e-15)
    assert np.linalg.det(axes) == pytest.approx(1.0)


def test_the_fingers_start_backed_off_and_close_towards_full_closure_along_the_synergy(validator, glass):
    angles = glass.grasp(FIRM).joint_angles
    start = validator.shifted(angles, -0.1)
    span, lower = glass.synergy.span.numpy(), glass.synergy.preset.numpy()
    for joints, widest in zip(validator._fingers, validator._widest):
        assert start[widest] == pytest.approx(max(angles[widest] - 0.1, lower[widest]))
        for j in joints:  # the synergy: every flexion joint in proportion to its range
            assert start[j] - angles[j] == pytest.approx((start[widest] - angles[widest]) * span[j] / span[widest])
    others = [j for j in range(11) if all(j not in joints for joints in validator._fingers)]
    assert np.array_equal(start[others], angles[others])
    targets, speeds, torques = validator.motors(angles)
    flexion = span > 0
    assert np.allclose(targets[flexion], (lower + span)[flexion]) and np.array_equal(targets[others], angles[others])
    assert speeds.max() == pytest.approx(validator.protocol.joint_speed)
    assert np.all(torques[flexion] == validator.protocol.joint_torque)
    assert np.all(torques[others] == validator.protocol.preset_torque)


def test_the_protocol_motion_has_its_closed_forms():
    protocol = LiftAndShake()
    h, a, f = protocol.lift_height, protocol.shake_amplitude, protocol.shake_frequency
    assert protocol.peak_lift_acceleration == pytest.approx(h / 2 * (math.pi / protocol.lift_time) ** 2)
    assert protocol.peak_shake_acceleration == pytest.approx(a * (2 * math.pi * f) ** 2)
    ends = dict(protocol.phases)
    assert ends["hold"] == protocol.duration == pytest.approx(4.5)
    assert np.allclose(protocol.hand_offset(ends["rest"]), 0.0)
    assert protocol.lift_acceleration(ends["rest"] + 1e-9) == pytest.approx(protocol.peak_lift_acceleration)
    assert np.allclose(protocol.hand_offset(ends["lift"]), [0.0, 0.0, h])
    half = 0.5 / f
    assert np.allclose(protocol.hand_offset(ends["lift"] + half), [2 * a, 0.0, h])  # x first, peak 2A
    assert np.allclose(protocol.hand_offset(ends["lift"] + protocol.shake_cycles / f + half), [0.0, 0.0, h + 2 * a])
    assert np.allclose(protocol.hand_offset(ends["shake"]), [0.0, 0.0, h])
    times = np.arange(0.0, protocol.duration, protocol.time_step)
    path = np.array([protocol.hand_offset(t) for t in times])
    # Continuous: no step moves the hand more than the peak speed allows (2πfA or the lift's πh/2T).
    assert np.abs(np.diff(path, axis=0)).max() <= 2 * math.pi * f * a * protocol.time_step * 1.001


def test_the_protocol_intervals_are_times_not_step_counts():
    from simulators.dynamic.lift_and_shake import CHECK_INTERVAL, LIFT_FORCE_WINDOW, STOP_INTERVAL

    fine, coarse = LiftAndShake(), LiftAndShake(time_step=1.0 / 160.0)
    assert [fine.steps(t) for t in (CHECK_INTERVAL, STOP_INTERVAL, LIFT_FORCE_WINDOW)] == [24, 6, 24]
    assert [coarse.steps(t) for t in (CHECK_INTERVAL, STOP_INTERVAL, LIFT_FORCE_WINDOW)] == [16, 4, 16]
    assert LiftAndShake(time_step=1.0).steps(STOP_INTERVAL) == 1  # never zero steps


@pytest.mark.parametrize("field, value", [("density", 0.0), ("threshold", -1.0), ("time_step", math.nan),
                                          ("shake_cycles", 1.5), ("joint_torque", True),
                                          ("spinning_friction", -0.001)])
def test_a_bad_protocol_value_names_its_field(field, value):
    with pytest.raises(ValueError, match=field):
        LiftAndShake(**{field: value})
    with pytest.raises(ValueError, match="shake_axes"):
        LiftAndShake(shake_axes=("x", "w"))


def test_an_override_is_parsed_as_its_field_wants():
    assert parse_override("time_step=1/160") == ("time_step", 1 / 160)
    name, value = parse_override("solver_iterations=60")
    assert (name, value) == ("solver_iterations", 60) and isinstance(value, int)
    assert parse_override("shake_axes=x,y") == ("shake_axes", ("x", "y"))
    assert parse_override("solver_iterations=2.5") == ("solver_iterations", 2.5)  # refused by the protocol
    for bad, message in (("grip=3", "FIELD one of density"), ("time_step", "FIELD=VALUE"),
                         ("density=heavy", "density must be a number"), ("time_step=1/0", "time_step must")):
        with pytest.raises(ValueError, match=message):
            parse_override(bad)


def test_the_strip_shows_the_trial(glass, cache, tmp_path):
    import matplotlib.image

    validator = DynamicGraspValidator(glass, SHORT, cache_dir=cache)
    outcome = render_lift_and_shake(validator, glass.grasp(FIRM), tmp_path / "strip.png", frames=3, size=96,
                                    title="glass")
    validator.close()
    assert outcome.error is None and [phase for _, phase, _ in validator.frames][0] == "close"
    assert len(validator.frames) == 3 and validator.frames[-1][1] == "hold"
    pixels = matplotlib.image.imread(tmp_path / "strip.png")
    assert np.unique(pixels.reshape(-1, pixels.shape[-1]), axis=0).shape[0] > 20
    with pytest.raises(ValueError, match="frames"):
        render_lift_and_shake(validator, glass.grasp(FIRM), None, frames=1)

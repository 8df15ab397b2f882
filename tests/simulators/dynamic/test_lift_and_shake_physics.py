"""The physics of the lift-and-shake check, not its constants: at lift-off the hand carries the
object's weight and no stored squeeze, a grasp without contact drops, a firm enveloping grasp of
the light glass holds with less than 5 mm of slip, and the held rate grows with the joint torque
and the friction and falls with the density. The old protocol, the object welded in place while
position-controlled fingers squeeze past it and then released, fails these tests (asserted here)."""

import numpy as np
import pybullet as p
import pytest

from simulators.dynamic.validator import DynamicGraspValidator, LiftAndShake

# The glass from the side (facet 2, thumb 0): the fingers wrap around it and the thumb opposes them.
FIRM = (0.6, 0.4)
# The old protocol's squeeze past the static closure (rad, widest joint) and its welded time (s).
OLD_SQUEEZE, OLD_WELD_TIME = 0.3, 0.5


class WeldAndRelease(DynamicGraspValidator):
    """The old protocol as a mutant: no table, gravity off, the object welded to the world while
    the fingers are driven by position control ``OLD_SQUEEZE`` past the static closure, then the
    weld is removed and gravity switched on; the schedule after closing is the protocol's."""

    def _build(self, result):
        world = super()._build(result)
        cid = self.client
        p.setGravity(0.0, 0.0, 0.0, physicsClientId=cid)
        p.resetBasePositionAndOrientation(world.table, [0.0, 0.0, -10.0], [0.0, 0.0, 0.0, 1.0], physicsClientId=cid)
        for j, target in enumerate(self.shifted(result.joint_angles, OLD_SQUEEZE)):
            p.setJointMotorControl2(world.hand, j, p.POSITION_CONTROL, targetPosition=float(target),
                                    force=self.protocol.joint_torque, physicsClientId=cid)
        position, orientation = p.getBasePositionAndOrientation(world.body, physicsClientId=cid)
        self._weld = p.createConstraint(world.body, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0], position,
                                        childFrameOrientation=orientation, physicsClientId=cid)
        p.changeConstraint(self._weld, maxForce=self.protocol.hand_force, physicsClientId=cid)
        return world

    def _close_fingers(self, world, shoot):
        steps = int(round(OLD_WELD_TIME / self.protocol.time_step))
        for k in range(steps):
            shoot(k, "close")
            self._step(world)
        p.removeConstraint(self._weld, physicsClientId=self.client)
        p.setGravity(0.0, 0.0, -9.81, physicsClientId=self.client)
        return steps


def _validator(simulator, cache, kind=DynamicGraspValidator, **protocol):
    return kind(simulator, LiftAndShake(**protocol), cache_dir=cache)


def check_lift_off_carries_the_weight(validator, grasp):
    """The hand's net force on the object at lift-off is ``m (g + a)`` upward, nothing sideways."""
    outcome = validator.trial(grasp)
    assert outcome.lift_force is not None, "the object never left the table in the hand"
    protocol = validator.protocol
    # Lift-off comes within a few millimetres of the lift's start, where a ≈ its peak.
    expected = 1.0 + protocol.peak_lift_acceleration / 9.81
    force = np.asarray(outcome.lift_force)
    assert force[2] == pytest.approx(expected, abs=0.1) and np.hypot(force[0], force[1]) < 0.1


def check_a_firm_enveloping_grasp_holds(validator, grasp):
    outcome = validator.trial(grasp)
    assert outcome.error is None and outcome.held and outcome.in_contact
    assert outcome.displacement < 0.005 and outcome.rotation < 5.0  # slip and turn, settling included
    assert outcome.lifted == pytest.approx(validator.protocol.lift_height, abs=0.002)  # the hand did rise


def test_at_lift_off_the_hand_carries_the_weight_and_no_stored_squeeze(glass, cache):
    check_lift_off_carries_the_weight(_validator(glass, cache), FIRM)


def test_a_firm_enveloping_grasp_of_the_glass_holds_with_under_5_mm_of_motion(glass, cache):
    validator = _validator(glass, cache)
    check_a_firm_enveloping_grasp_holds(validator, FIRM)
    outcome = validator.trial(FIRM)
    assert outcome.quality > 0.3 and outcome.force_closure and outcome.num_contacts >= 8
    assert 0.0 < outcome.closing_time < validator.protocol.close_time  # the fingers stopped on the glass


def test_a_grasp_with_no_contact_drops_the_object(glass, cache):
    validator = _validator(glass, cache)
    pose = glass.hand_pose(FIRM)
    pose[:3, 3] += 0.3 * np.array(glass.obb.facet(glass.facet).normal)  # 30 cm away from the facet
    result = glass.grasp_at(pose)
    assert result.num_contacts == 0
    outcome = validator.simulate(result)
    assert not outcome.held and not outcome.in_contact and outcome.error is None
    assert outcome.displacement > 5 * validator.protocol.threshold and outcome.lift_force is None
    assert outcome.ended_at < validator.protocol.close_time + dict(validator.protocol.phases)["lift"]


def test_the_mutant_weld_and_release_protocol_fails_the_physics_tests(glass, cache):
    mutant = _validator(glass, cache, WeldAndRelease)
    failed = []
    for name, check in (("lift-off force", check_lift_off_carries_the_weight),
                        ("firm grasp holds", check_a_firm_enveloping_grasp_holds)):
        try:
            check(mutant, FIRM)
        except AssertionError:
            failed.append(name)
    # Released under the squeeze, the object is kicked (about 0.3 weights up, 0.9 sideways in the
    # hand's first 0.1 s) and slides about 2 cm.
    assert failed == ["lift-off force", "firm grasp holds"]


def held_count(simulator, cache, grasps, **protocol):
    validator = _validator(simulator, cache, **protocol)
    try:
        return sum(validator.trial(x).held for x in grasps)
    finally:
        validator.close()


def assert_monotone(counts, slack=1):
    """Non-decreasing within ``slack`` trials between neighbours, and the ends apart (not flat)."""
    assert all(b >= a - slack for a, b in zip(counts, counts[1:])), counts
    assert counts[-1] > counts[0], counts


# Grasps of the glass across the static-quality range (both ends of the facet, near and far).
SPREAD = ((0.2, 0.2), (0.4, 0.2), (0.5, 0.2), (0.6, 0.4), (0.8, 0.8))
WIDE = SPREAD + ((0.6, 0.2), (0.8, 0.2), (0.8, 0.4), (0.8, 0.5), (0.8, 0.6))


def test_the_held_count_grows_with_the_friction(glass, cache):
    counts = [held_count(glass, cache, SPREAD, lateral_friction=mu) for mu in (0.3, 1.0, 2.0)]
    assert_monotone(counts)
    assert counts[0] == 0  # friction 0.3 cannot carry the glass on these grasps


@pytest.mark.slow
def test_the_held_count_grows_with_the_joint_torque(glass, cache):
    assert_monotone([held_count(glass, cache, WIDE, joint_torque=tau) for tau in (0.05, 0.2, 1.0)])


@pytest.mark.slow
def test_the_held_count_falls_with_the_density(glass, cache):
    counts = [held_count(glass, cache, WIDE, density=rho) for rho in (300.0, 850.0, 3000.0)]
    assert_monotone(counts[::-1])

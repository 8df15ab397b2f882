"""The guarded approach: a search along a line that stops where the open hand first touches."""

import dataclasses

import numpy as np
import pytest

from simulators.grasp.approach import RESOLUTION, STRIDE, TRAVEL, approach_distance


def wall(at, thickness=np.inf):
    """``collides(s)`` of a slab ``at <= s <= at + thickness`` along the approach line."""
    return lambda s: at <= s <= at + thickness


@pytest.mark.parametrize("at", [0.0123, 0.0401, -0.0377, 1e-5])
def test_it_stops_free_within_the_resolution_of_the_surface(at):
    stop = approach_distance(wall(at))
    assert at - RESOLUTION <= stop < at  # free, and the surface lies within one resolution ahead


def test_a_wall_thinner_than_a_few_strides_is_not_stepped_through():
    thin = 1.2 * STRIDE
    assert at_most_one_resolution_before(approach_distance(wall(0.0321, thin)), 0.0321)


def at_most_one_resolution_before(stop, at):
    return stop is not None and at - RESOLUTION <= stop < at


def test_nothing_on_the_line_and_no_way_out_give_none():
    assert approach_distance(lambda s: False) is None  # the line misses the object
    assert approach_distance(lambda s: True) is None  # inside it as far back as the travel goes
    assert approach_distance(wall(TRAVEL + STRIDE)) is None  # beyond the travel


def test_bad_search_settings_are_refused():
    with pytest.raises(ValueError, match="travel, stride and resolution"):
        approach_distance(wall(0.01), stride=0.0)


@pytest.fixture(scope="module")
def bottles():
    from simulators import PyBulletGraspSimulator
    from simulators.objects.catalog import default_placement

    placement = default_placement("bottle")
    fixed = PyBulletGraspSimulator("bottle")
    guarded = PyBulletGraspSimulator("bottle", placement=placement.override(approach="contact"))
    yield fixed, guarded
    fixed.close()
    guarded.close()


def _open_hand_collides(simulator, result, pose):
    """Whether the open hand at ``pose`` intersects the object (``result`` lends its other fields)."""
    simulator.show(dataclasses.replace(result, hand_pose=pose, joint_angles=simulator.synergy.preset.numpy()))
    return simulator.approach_collides()


def test_the_guarded_hand_touches_without_entering_along_the_palm_normal(bottles):
    fixed, guarded = bottles
    normal = -(fixed.hand_pose([0.5, 0.5])[:3, :3] @ fixed.palm_in_base.numpy()[:3, :3])[:, 2]
    for x in ([0.5, 0.5], [0.3, 0.6], [0.7, 0.4]):
        start, result = fixed.hand_pose(x), guarded.grasp(np.array(x))
        assert not result.collided_at_approach and result.num_contacts >= 2
        shift = result.hand_pose[:3, 3] - start[:3, 3]
        np.testing.assert_allclose(np.cross(shift, normal), 0.0, atol=1e-12)  # moved along the palm normal only
        np.testing.assert_array_equal(result.hand_pose[:3, :3], start[:3, :3])
        assert not _open_hand_collides(guarded, result, result.hand_pose)
        ahead = result.hand_pose.copy()
        ahead[:3, 3] += 1.01 * RESOLUTION * normal
        assert _open_hand_collides(guarded, result, ahead)  # within one resolution of the first touch


def test_an_approach_collision_of_the_fixed_stand_off_becomes_a_grasp(bottles):
    fixed, guarded = bottles
    lattice = [np.array([a, b]) for a in np.linspace(0.3, 0.7, 3) for b in np.linspace(0.3, 0.7, 3)]
    collided = [x for x in lattice if fixed.grasp(x).collided_at_approach]
    assert collided  # the bottle's default stand-off puts the open hand inside it at some of these
    for x in collided:
        result = guarded.grasp(x)
        assert not result.collided_at_approach and result.quality >= 0.0


def test_a_line_that_misses_the_object_grasps_nothing(bottles):
    _, guarded = bottles
    aside = guarded.hand_pose([0.5, 0.5])
    aside[:3, 3] += 0.5 * guarded.hand_pose([0.5, 0.5])[:3, 0]  # half a metre sideways
    result = guarded.grasp_at(aside)
    assert (result.num_contacts, result.quality, result.collided_at_approach) == (0, 0.0, False)


def test_the_fixed_approach_is_the_default_and_a_bad_one_is_refused():
    from simulators.objects.catalog import Placement

    assert Placement().approach == "fixed"
    with pytest.raises(ValueError, match="approach must be one of fixed, contact"):
        Placement(approach="slam")

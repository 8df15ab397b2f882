"""PyBulletGraspSimulator: centred grasp works, far pose is empty, intersecting pose is flagged,
several simulators in one process do not interfere."""

import numpy as np
import pybullet as p
import pytest

from simulators.grasp.result import GraspResult
from simulators.grasp.pybullet_sim import PyBulletGraspSimulator


@pytest.fixture(scope="module")
def bottle():
    simulator = PyBulletGraspSimulator("bottle")
    yield simulator
    simulator.close()


def test_centred_grasp_on_the_bottle(bottle):
    result = bottle.grasp([0.5, 0.5])
    assert isinstance(result, GraspResult)
    assert not result.collided_at_approach
    assert result.num_contacts >= 2 and result.num_contacts == len(result.contacts)
    assert result.quality > 0 and result.force_closure
    assert result.joint_angles.shape == (11,) and result.hand_pose.shape == (4, 4)
    lower, upper = (t.numpy() for t in bottle.hand.joint_limits)
    assert np.all(result.joint_angles >= lower - 1e-12) and np.all(result.joint_angles <= upper + 1e-12)
    for contact in result.contacts:
        assert abs(np.linalg.norm(contact.normal) - 1.0) < 1e-6
        assert contact.distance <= bottle.contact_distance
        # Normals point from the object towards the finger: outward, away from the body's axis.
        radial = contact.point[:2] - bottle.mesh.vertices[:, :2].mean(axis=0)
        assert contact.normal[:2] @ radial > 0 or contact.normal[2] > 0.5


def test_far_pose_has_no_contacts():
    simulator = PyBulletGraspSimulator("bottle", standoff=0.3)
    result = simulator.grasp([0.5, 0.5])
    assert result.num_contacts == 0 and result.quality == 0.0 and not result.collided_at_approach
    simulator.close()


def test_intersecting_pose_is_flagged(bottle):
    # dz = 0 pulls the palm 2 cm below the facet plane: into the bottle.
    simulator = PyBulletGraspSimulator(bottle.mesh, dims=3, standoff=0.0, dz_range=0.02, hand=bottle.hand)
    result = simulator.grasp([0.5, 0.5, 0.0])
    assert result.collided_at_approach and result.quality == 0.0 and result.num_contacts == 0
    simulator.close()


def test_two_simulators_interleaved_agree(bottle):
    other = PyBulletGraspSimulator("bottle", hand=bottle.hand)
    assert other.client != bottle.client
    points = [[0.5, 0.5], [0.3, 0.6], [0.7, 0.4]]
    alone = [other.grasp(x).quality for x in points]
    interleaved = []
    for x in points:
        bottle.grasp([0.1, 0.9])
        interleaved.append(other.grasp(x).quality)
    assert alone == interleaved
    assert [bottle.grasp(x).quality for x in points] == alone
    other.close()


def test_closing_stops_before_collision(bottle):
    bottle.grasp([0.5, 0.5])
    hits = p.getClosestPoints(bottle.hand_id, bottle.object_id, 0.0, physicsClientId=bottle.client)
    assert not any(point[8] < 0 for point in hits)


def test_strided_closing_equals_single_fine_steps(bottle):
    # The stride + bisection shortcut must stop every finger at the same fine step as Simox's
    # one-step-at-a-time closing, on grasps that touch the bottle in many different ways.
    single = PyBulletGraspSimulator("bottle", hand=bottle.hand)
    single._stride = [1] * len(single._stride)
    assert max(bottle._stride) > 1, "the shortcut must be in use for this test to mean anything"
    points = np.random.default_rng(0).random((12, 2))
    touching = 0
    for x in points:
        fast, slow = bottle.grasp(x), single.grasp(x)
        np.testing.assert_array_equal(fast.joint_angles, slow.joint_angles)
        assert fast.quality == slow.quality
        touching += fast.num_contacts > 0
    assert touching >= 6
    single.close()


def test_bad_arguments():
    with pytest.raises(ValueError, match="metric"):
        PyBulletGraspSimulator("bottle", metric="nope")
    with pytest.raises(ValueError, match="object"):
        PyBulletGraspSimulator("teapot")


def test_placement_defaults_and_overrides(bottle):
    from simulators.objects.catalog import Placement, default_placement

    assert bottle.placement == default_placement("bottle")
    assert (bottle.facet, bottle.thumb) == (2, 1)
    other = PyBulletGraspSimulator(bottle.mesh, placement=Placement(facet=4, reach=0.05), standoff=0.01,
                                   hand=bottle.hand)
    assert other.placement == Placement(facet=4, reach=0.05, standoff=0.01)
    assert other.object_name == "mesh" and (other.pose.standoff, other.pose.reach) == (0.01, 0.05)
    other.close()
    with pytest.raises(ValueError, match="placement"):
        PyBulletGraspSimulator("bottle", placement=(2, 1, 0.095, -0.024), hand=bottle.hand)
    with pytest.raises(ValueError, match="facet"):
        PyBulletGraspSimulator("bottle", facet=7, hand=bottle.hand)


def test_no_grasp_results_are_complete(bottle):
    far = PyBulletGraspSimulator("bottle", standoff=0.3, hand=bottle.hand)
    result = far.grasp([0.2, 0.7])
    far.close()
    assert result.object_mesh is far.mesh
    assert (result.quality, result.epsilon, result.volume, result.force_closure) == (0.0, 0.0, 0.0, False)
    assert result.contacts == () and result.num_contacts == 0 and not result.collided_at_approach
    np.testing.assert_array_equal(result.params, [0.2, 0.7])
    assert result.hand_pose.shape == (4, 4) and result.joint_angles.shape == (11,)


def test_link_pose_is_where_pybullet_puts_the_hand(bottle):
    """PyBullet places the base's inertial frame: the FK's links at link_pose are PyBullet's
    link frames (1e-6 m), for a pose and joint angles that are not the identity."""
    import torch
    from scipy.spatial.transform import Rotation

    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_rotvec([0.3, -0.5, 0.2]).as_matrix()
    pose[:3, 3] = [0.05, -0.02, 0.1]
    joints = np.linspace(0.1, 0.6, bottle.hand.num_joints)
    bottle._set_hand(pose, joints)
    frames = bottle.hand(torch.as_tensor(joints).reshape(1, -1))
    checked = 0
    for name, index in bottle._link_index.items():
        if index < 0 or name not in frames:
            continue
        expected = (bottle.link_pose(pose) @ frames[name][0].double().numpy())[:3, 3]
        state = p.getLinkState(bottle.hand_id, index, computeForwardKinematics=True, physicsClientId=bottle.client)
        np.testing.assert_allclose(state[4], expected, atol=1e-6)
        checked += 1
    assert checked >= 10
    # The iCub hand's inertial origin is 29 mm from its link frame, so the offset is not a no-op.
    assert np.linalg.norm(bottle.link_in_base[:3, 3]) > 0.02
    palm = bottle.palm_in_base.numpy()
    np.testing.assert_allclose(pose @ palm, bottle.link_pose(pose) @ bottle.hand.palm_frame.double().numpy())
    np.testing.assert_array_equal(bottle.link_pose(np.stack([pose, pose]))[1], bottle.link_pose(pose))

"""HandKinematics: URDF resolution, FK against PyBullet, conventions checked on the meshes."""

import numpy as np
import pybullet as p
import pytest
import torch

from kinematics import HandKinematics, PowerGrasp


@pytest.fixture(scope="module")
def hand():
    return HandKinematics()


@pytest.fixture(scope="module")
def bullet(hand):
    client = p.connect(p.DIRECT)
    body = p.loadURDF(str(hand.urdf_path), useFixedBase=True, physicsClientId=client)
    yield client, body
    p.disconnect(client)


def _rotation_angle(r1, r2):
    """Angle (rad) of the relative rotation r1ᵀ r2."""
    cos = (np.trace(r1.T @ r2) - 1.0) / 2.0
    return float(np.arccos(np.clip(cos, -1.0, 1.0)))


def test_urdf_is_resolved_and_outside_the_source_tree(hand):
    text = hand.urdf_path.read_text()
    assert "package://" not in text
    assert hand.urdf_path.is_absolute()
    assert "/work/main/kinematics" not in str(hand.urdf_path)


def test_joint_names_and_limits(hand, bullet):
    client, body = bullet
    assert len(hand.joint_names) == 11
    names = [p.getJointInfo(body, j, physicsClientId=client)[1].decode() for j in range(11)]
    assert names == hand.joint_names
    lower, upper = hand.joint_limits
    assert lower.dtype == torch.float64 and (upper > lower).all()
    thumb = hand.joint_names.index("l_hand_thumb_rotation_joint")
    assert float(lower[thumb]) == pytest.approx(-1.2217304763960306)
    assert "lower" in dict(hand.named_buffers())


def test_forward_kinematics_matches_pybullet(hand, bullet):
    client, body = bullet
    lower, upper = hand.joint_limits
    generator = torch.Generator().manual_seed(0)
    joints = lower + torch.rand(8, 11, generator=generator, dtype=torch.float64) * (upper - lower)
    frames = hand(joints)
    assert all(f.shape == (8, 4, 4) for f in frames.values())
    link_of_joint = {p.getJointInfo(body, j, physicsClientId=client)[12].decode(): j for j in range(11)}
    for b in range(8):
        for j in range(11):
            p.resetJointState(body, j, float(joints[b, j]), physicsClientId=client)
        for link, j in link_of_joint.items():
            # [4:6] is the URDF link frame; [0:2] would be the inertial (COM) frame.
            state = p.getLinkState(body, j, computeForwardKinematics=True, physicsClientId=client)
            position = np.array(state[4])
            rotation = np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)
            ours = frames[link][b].numpy()
            assert np.abs(ours[:3, 3] - position).max() < 1e-5, link
            assert _rotation_angle(ours[:3, :3], rotation) < 1e-5, link
        assert np.allclose(frames[hand.palm_link][b].numpy(), np.eye(4))


def test_batched_equals_loop(hand):
    lower, upper = hand.joint_limits
    joints = lower + torch.rand(5, 11, dtype=torch.float64) * (upper - lower)
    batched = hand(joints)
    for b in range(5):
        single = hand(joints[b])
        for name in hand.link_names:
            assert torch.allclose(single[name][0], batched[name][b], atol=1e-12)


def test_palm_faces_minus_z_and_fingers_flex_towards_it(hand):
    """The mesh check behind the approach direction: closing moves the fingertips along it."""
    grasp = PowerGrasp(hand, opposition=0.0)
    open_tips = hand.fingertip_frames(grasp(torch.zeros(1, 4, dtype=torch.float64)))
    closed_tips = hand.fingertip_frames(grasp(torch.full((1, 4), 0.6, dtype=torch.float64)))
    approach = hand.approach_direction
    assert torch.allclose(approach, torch.tensor([0.0, 0.0, -1.0], dtype=torch.float64))
    palm_z = float(hand.palm_frame[2, 3])
    for finger in ("index", "medium", "pinky"):
        moved = closed_tips[finger][0, :3, 3] - open_tips[finger][0, :3, 3]
        assert float(moved @ approach) > 0.03, finger
        # Closed fingertips end up in front of the palm's skin.
        assert float(closed_tips[finger][0, 2, 3]) < palm_z - 0.03, finger
    # Opposition swings the thumb tip in front of the palm too.
    opposed = hand.fingertip_frames(PowerGrasp(hand, opposition=1.2)(torch.zeros(1, 4, dtype=torch.float64)))
    assert float((opposed["thumb"][0, :3, 3] - open_tips["thumb"][0, :3, 3]) @ approach) > 0.03
    # The palm's skin (where the palm frame sits) is the lowest part of the palm mesh along z.
    assert palm_z < 0.0
    # Fingers point along +x, the thumb sits on the -y side.
    assert float(open_tips["medium"][0, 0, 3]) > 0.05
    assert float(open_tips["thumb"][0, 1, 3]) < -0.03


def test_to_dtype(hand):
    single = HandKinematics().to(torch.float32)
    frames = single(torch.zeros(2, 11))
    assert frames["l_hand_medium_fingertip_link"].dtype == torch.float32
    assert single.palm_frame.dtype == torch.float32
    reference = hand(torch.zeros(2, 11, dtype=torch.float64))["l_hand_medium_fingertip_link"]
    assert torch.allclose(frames["l_hand_medium_fingertip_link"].double(), reference, atol=1e-6)


def test_wrong_joint_width_is_rejected(hand):
    with pytest.raises(ValueError, match="joints"):
        hand(torch.zeros(2, 10, dtype=torch.float64))

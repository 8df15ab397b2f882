"""ArmKinematics: the iCub's torso + left arm chain against PyBullet, Jacobians, IK, bad inputs."""

import math

import numpy as np
import pybullet as p
import pytest
import torch

from kinematics.arm import ARM_JOINTS, DEFAULT_ROBOT, ArmKinematics, resolve_robot_urdf


@pytest.fixture(scope="module")
def arm():
    return ArmKinematics()


@pytest.fixture(scope="module")
def bullet(arm):
    client = p.connect(p.DIRECT)
    body = p.loadURDF(str(arm.urdf_path), useFixedBase=True, physicsClientId=client)
    joints, links = {}, {}
    for j in range(p.getNumJoints(body, physicsClientId=client)):
        info = p.getJointInfo(body, j, physicsClientId=client)
        joints[info[1].decode()] = j
        links[info[12].decode()] = j
    yield client, body, joints, links
    p.disconnect(client)


def _bullet_palm(bullet, q):
    client, body, joints, links = bullet
    for name, value in zip(ARM_JOINTS, q.tolist()):
        p.resetJointState(body, joints[name], value, physicsClientId=client)

    def frame(link):
        state = p.getLinkState(body, links[link], computeForwardKinematics=True, physicsClientId=client)
        out = np.eye(4)
        out[:3, :3] = np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)
        out[:3, 3] = state[4]
        return out

    return np.linalg.inv(frame("root_link")) @ frame("l_hand_dh_frame")


def test_default_robot_and_resolved_urdf(arm):
    assert arm.model == DEFAULT_ROBOT
    text = arm.urdf_path.read_text()
    assert "<texture" not in text and "package://" not in text
    assert tuple(arm.joint_names) == ARM_JOINTS and arm.num_joints == 10
    assert (arm.lower < arm.nominal).all() and (arm.nominal < arm.upper).all()
    # The nominal posture is at least 10 degrees inside every limit.
    margin = torch.minimum(arm.nominal - arm.lower, arm.upper - arm.nominal)
    assert float(margin.min()) >= math.radians(10) - 1e-9


def test_fk_matches_pybullet_on_the_same_urdf(arm, bullet):
    generator = torch.Generator().manual_seed(0)
    q = arm.lower + (arm.upper - arm.lower) * torch.rand(8, 10, generator=generator, dtype=torch.float64)
    ours = arm(q).numpy()
    for k in range(q.shape[0]):
        theirs = _bullet_palm(bullet, q[k])
        assert np.abs(ours[k, :3, 3] - theirs[:3, 3]).max() < 1e-6
        assert np.abs(ours[k, :3, :3] - theirs[:3, :3]).max() < 1e-6


def _finite_difference_twists(arm, q, h=1e-6):
    """Body-frame twist columns log(T(q)^-1 T(q + h e_j)) / h by central differences."""
    from kinematics.se3 import se3_log

    base = torch.linalg.inv(arm(q)[0])
    columns = []
    for j in range(10):
        step = torch.zeros(10, dtype=torch.float64)
        step[j] = h
        plus, minus = se3_log(base @ arm(q + step)[0]), se3_log(base @ arm(q - step)[0])
        columns.append((plus - minus) / (2 * h))
    return torch.stack(columns, dim=1)


def test_jacobian_columns_against_finite_differences(arm):
    # pytorch-kinematics parses the URDF origins in float32: its rotations are orthonormal to
    # ~1e-7 only, which bounds the agreement of any Jacobian with the FK's differences (3e-7).
    for q in (arm.nominal, torch.zeros(10, dtype=torch.float64), arm.nominal + 0.1):
        body = arm.jacobian(q, frame="palm")[0]
        torch.testing.assert_close(body, _finite_difference_twists(arm, q, h=1e-5), atol=1e-6, rtol=0)
        # Root-frame Jacobian: linear part = d p / d q, the same twist rotated.
        root = arm.jacobian(q, frame="root")[0]
        rotation = arm(q)[0, :3, :3]
        torch.testing.assert_close(root[:3], rotation @ body[:3], atol=1e-6, rtol=0)
        torch.testing.assert_close(root[3:], rotation @ body[3:], atol=1e-6, rtol=0)


def test_batched_fk_and_jacobian_shapes(arm):
    q = arm.nominal.expand(5, 10)
    assert arm(q).shape == (5, 4, 4)
    assert arm.jacobian(q).shape == (5, 6, 10)
    assert arm(arm.nominal).shape == (1, 4, 4)


def test_inverse_kinematics_reaches_nearby_palm_poses(arm):
    from kinematics.se3 import se3_exp

    generator = torch.Generator().manual_seed(1)
    twists = torch.randn(16, 6, generator=generator, dtype=torch.float64) * torch.tensor([0.02] * 3 + [0.1] * 3)
    target = arm(arm.nominal) @ se3_exp(twists)
    q, residual = arm.inverse_kinematics(target)
    assert float(residual.max()) < 1e-4
    assert (q >= arm.lower).all() and (q <= arm.upper).all()
    torch.testing.assert_close(arm(q)[:, :3, 3], target[:, :3, 3], atol=1e-4, rtol=0)


def test_bad_inputs_give_clear_errors(arm):
    with pytest.raises(ValueError, match="unknown iCub model 'iCubNowhere'.*installed: .*iCubLisboa01"):
        ArmKinematics("iCubNowhere")
    with pytest.raises(ValueError, match="unknown iCub model"):
        resolve_robot_urdf("nope")
    with pytest.raises(ValueError, match="joints must have 10 columns"):
        arm(torch.zeros(3, 7))
    with pytest.raises(ValueError, match="frame must be 'palm' or 'root'"):
        arm.jacobian(arm.nominal, frame="world")


def test_the_default_falls_back_with_a_warning(monkeypatch, tmp_path):
    import kinematics.arm as module

    original = module.ArmKinematics._load

    def refuse_default(model, cache_dir):
        if model == DEFAULT_ROBOT:
            raise ValueError("simulated: does not load")
        return original(model, cache_dir)

    monkeypatch.setattr(module.ArmKinematics, "_load", staticmethod(refuse_default))
    with pytest.warns(UserWarning, match=f"default robot {DEFAULT_ROBOT} did not load.*using iCubGenova04"):
        fallback = module.ArmKinematics(cache_dir=tmp_path)
    assert fallback.model == "iCubGenova04"

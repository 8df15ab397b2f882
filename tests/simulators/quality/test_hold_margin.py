"""Tests of simulators.quality.hold_margin: closed forms on a cube, scaling laws, a mutant without the
torque bound, and the hand's Jacobians against PyBullet's own."""

import numpy as np
import pybullet as p
import pytest

import simulators.quality.hold_margin as hm
from simulators.quality import hold_lp
from kinematics import HandKinematics
from kinematics.jacobian import HandJacobian
from simulators.quality.hold_margin import HoldSettings, hold_margin, lift_and_shake_loads
from simulators.quality.wrench_space import METRICS, evaluate_grasp_quality

HALF = 0.03  # half width of the cube: the contacts are at x = -HALF and x = +HALF
LEVER = 0.04  # joint-to-contact lever (m) of the synthetic fingers
MASS = 0.1
POINTS = np.array([[-HALF, 0.0, 0.0], [HALF, 0.0, 0.0]])
NORMALS = np.array([[-1.0, 0.0, 0.0], [1.0, 0.0, 0.0]])  # object towards finger: the fingers push inwards
CENTRE = np.zeros(3)


def pinch_jacobians(kind="normal"):
    """One joint per finger. "normal": the joint's torque is LEVER times the normal force (a finger
    pressing straight in); "revolute": a real revolute joint about y at LEVER outside the contact
    along its normal, so the torque is LEVER times the vertical (friction) force and the normal
    force costs none."""
    jacobians = np.zeros((2, 6, 2))
    for i in range(2):
        inward = -NORMALS[i]
        if kind == "normal":
            jacobians[i, :3, i] = LEVER * inward
        else:
            axis, origin = np.array([0.0, 1.0, 0.0]), POINTS[i] - LEVER * inward
            jacobians[i, :3, i] = np.cross(axis, POINTS[i] - origin)
            jacobians[i, 3:, i] = axis
    return jacobians


def weight(mass=MASS, g=9.81):
    return np.array([[0.0, 0.0, -mass * g, 0.0, 0.0, 0.0]])


def pinch(loads, settings, kind="normal"):
    return hold_margin(POINTS, NORMALS, pinch_jacobians(kind), CENTRE, loads, settings, joint_names=("left", "right"))


def check_closed_forms():
    """The closed forms of the antipodal pinch; raises AssertionError if one is off."""
    for mu in (0.5, 1.0):
        settings = HoldSettings(friction=mu, joint_torque=0.2, torsional_friction=0.004)
        force = settings.joint_torque / LEVER  # the largest normal force of a finger
        g, a = settings.gravity, settings.shake_acceleration
        # Weight: each finger carries half of it by friction, mu times its largest normal force.
        result = pinch(weight(), settings)
        np.testing.assert_allclose(result.alpha, 2 * mu * force / (MASS * g), rtol=1e-7)
        # Shake along the pinch (hand accelerating +x): the left finger also pushes m a, so the
        # right one presses less, and moment balance about y gives both the same vertical share:
        # m g / 2 <= mu (F - alpha m a) per unit alpha.
        load = np.array([[-MASS * a, 0.0, -MASS * g, 0.0, 0.0, 0.0]])
        result = pinch(load, settings)
        np.testing.assert_allclose(result.alpha, mu * force / (MASS * (g / 2 + mu * a)), rtol=1e-7)
        assert result.binding_joint == "left"
        # Torsion about the pinch axis: only the soft fingers' moments resist it, gamma F each.
        moment = 0.01
        result = pinch(np.array([[0.0, 0.0, 0.0, moment, 0.0, 0.0]]), settings)
        np.testing.assert_allclose(result.alpha, 2 * settings.torsional_friction * force / moment, rtol=1e-7)
        # Revolute joints loaded by the friction force: alpha m g / 2 <= tau / LEVER per finger.
        result = pinch(weight(), settings, kind="revolute")
        np.testing.assert_allclose(result.alpha, 2 * settings.joint_torque / (LEVER * MASS * g), rtol=1e-7)


def test_antipodal_pinch_closed_forms():
    check_closed_forms()


def test_mutant_without_the_torque_bound_fails_the_closed_forms(monkeypatch):
    # The mutant drops every joint-torque row: friction cones alone are cones, so alpha runs to the cap.
    monkeypatch.setattr(hm, "_torque_rows", lambda torque_map: np.zeros(0, dtype=int))
    with pytest.raises(AssertionError):
        check_closed_forms()
    assert pinch(weight(), HoldSettings()).capped


def test_lift_and_shake_loads_and_the_binding_load():
    settings = HoldSettings(friction=0.3)  # not 0.5, where the x and z shakes tie
    names, loads = lift_and_shake_loads(MASS, settings)
    assert names == ("weight", "lift", "shake +x", "shake -x", "shake +z", "shake -z")
    a, g = settings.shake_acceleration, settings.gravity
    assert a == pytest.approx(0.02 * (4 * np.pi) ** 2) and a == pytest.approx(3.158, abs=1e-3)
    np.testing.assert_allclose(loads[2], [-MASS * a, 0, -MASS * g, 0, 0, 0])
    np.testing.assert_allclose(loads[4], [0, 0, -MASS * (g + a), 0, 0, 0])
    np.testing.assert_allclose(loads[:, 3:], 0.0)
    # Under every load at once the margin is the smallest single-load margin, and the binding
    # load is the one that gives it (the upward shake: g + a against g / 2 + mu a along x).
    together = pinch(loads, settings)
    alone = [pinch(load[None], settings).alpha for load in loads]
    assert together.alpha == pytest.approx(min(alone), rel=1e-7)
    result = hold_margin(POINTS, NORMALS, pinch_jacobians(), CENTRE, loads, settings, load_names=names)
    assert result.binding_load == names[int(np.argmin(alone))] == "shake +z"


def test_the_quality_entry_point_weighs_the_mesh():
    # A 6 cm cube of 850 kg/m^3 pinched across x: the smaller of the shakes' closed forms binds.
    import trimesh

    cube = trimesh.creation.box(extents=(2 * HALF,) * 3)
    settings = HoldSettings()
    quality = evaluate_grasp_quality(POINTS, NORMALS, cube, metric="hold-margin", jacobians=pinch_jacobians(),
                                     settings=settings)
    mass, force = 850.0 * (2 * HALF) ** 3, settings.joint_torque / LEVER
    g, a = settings.gravity, settings.shake_acceleration
    expected = min(force / (mass * (g / 2 + a)), 2 * force / (mass * (g + a)))
    assert quality.quality == quality.hold.alpha == pytest.approx(expected, rel=1e-7)
    assert quality.force_closure and quality.volume == 0.0


def test_no_force_closure_gives_zero():
    settings = HoldSettings()
    # Both fingers press down on the top face: nothing holds the weight up.
    top = hold_margin(np.array([[-0.01, 0, HALF], [0.01, 0, HALF]]), np.array([[0, 0, 1.0], [0, 0, 1.0]]),
                      pinch_jacobians(), CENTRE, weight(), settings)
    assert top.alpha == 0.0 and top.binding_joint is None
    # One side contact alone cannot balance its own push.
    side = hold_margin(POINTS[:1], NORMALS[:1], pinch_jacobians()[:1], CENTRE, weight(), settings)
    assert side.alpha == 0.0
    assert hold_margin(np.zeros((0, 3)), np.zeros((0, 3)), np.zeros((0, 6, 2)), CENTRE, weight()).alpha == 0.0


def test_palm_support_is_capped():
    # Two palm contacts (no joint moves them) under the object: the arm carries any weight.
    points = np.array([[-0.01, 0, -HALF], [0.01, 0, -HALF]])
    normals = np.array([[0, 0, -1.0], [0, 0, -1.0]])
    result = hold_margin(points, normals, np.zeros((2, 6, 2)), CENTRE, lift_and_shake_loads(MASS)[1])
    assert result.capped and result.alpha == pytest.approx(HoldSettings().alpha_cap)
    assert result.binding_load is None and result.binding_joint is None


@pytest.fixture(scope="module")
def glass():
    from simulators.grasp.pybullet_sim import PyBulletGraspSimulator

    simulator = PyBulletGraspSimulator("glass", metric="hold-margin")
    yield simulator
    simulator.close()


@pytest.fixture(scope="module")
def holding_grasp(glass):
    rng = np.random.default_rng(0)
    for x in rng.random((60, 2)):
        result = glass.grasp(x)
        if 0 < result.quality < glass._hold.settings.alpha_cap:
            return result
    pytest.fail("no grasp of the glass with a positive, uncapped margin among 60 random poses")


def rescored(glass, result, **changes):
    settings = HoldSettings(**changes)
    scorer = hm.HoldMarginScorer(glass.hand, glass.mesh, settings)
    contacts = result.contacts
    return scorer([c.link for c in contacts], [c.point for c in contacts], [c.normal for c in contacts],
                  result.joint_angles, glass.link_pose(result.hand_pose)).hold


def test_simulated_grasp_reports_the_margin(glass, holding_grasp):
    hold = holding_grasp.hold
    assert "hold-margin" in METRICS
    assert holding_grasp.quality == hold.alpha and holding_grasp.force_closure
    assert hold.binding_load in lift_and_shake_loads(1.0)[0]
    assert hold.binding_joint in glass.hand.joint_names
    # The binding joint is at its bound in the binding load, and no joint exceeds it.
    torques = np.abs(hold.joint_torques)
    assert torques.max() <= 0.2 * (1 + 1e-6)
    assert torques[glass.hand.joint_names.index(hold.binding_joint)] == pytest.approx(0.2, rel=1e-6)
    assert rescored(glass, holding_grasp).alpha == pytest.approx(hold.alpha, rel=1e-9)


def test_torque_bound_and_mass_scale_the_margin(glass, holding_grasp):
    alpha = holding_grasp.quality
    assert rescored(glass, holding_grasp, joint_torque=0.4).alpha == pytest.approx(2 * alpha, rel=1e-6)
    assert rescored(glass, holding_grasp, density=1700.0).alpha == pytest.approx(alpha / 2, rel=1e-6)
    loads = lift_and_shake_loads(2 * MASS)[1]
    assert pinch(loads, HoldSettings()).alpha == pytest.approx(pinch(loads / 2, HoldSettings()).alpha / 2, rel=1e-7)


def test_jacobians_agree_with_pybullet():
    hand = HandKinematics()
    jacobian = HandJacobian(hand)
    client = p.connect(p.DIRECT)
    try:
        body = p.loadURDF(str(hand.urdf_path), useFixedBase=True, physicsClientId=client)
        index = {p.getJointInfo(body, j, physicsClientId=client)[12].decode(): j
                 for j in range(p.getNumJoints(body, physicsClientId=client))}
        assert [p.getJointInfo(body, j, physicsClientId=client)[1].decode() for j in range(len(index))] == \
            hand.joint_names
        rng = np.random.default_rng(1)
        lower, upper = (limit.numpy() for limit in hand.joint_limits)
        for _ in range(3):
            joints = lower + rng.random(len(lower)) * (upper - lower)
            links = sorted(index)
            local = rng.normal(scale=0.01, size=(len(links), 3))
            for j, q in enumerate(joints):
                p.resetJointState(body, j, q, physicsClientId=client)
            points = []
            for link, offset in zip(links, local):
                state = p.getLinkState(body, index[link], computeForwardKinematics=True, physicsClientId=client)
                rotation = np.array(p.getMatrixFromQuaternion(state[5])).reshape(3, 3)
                points.append(np.array(state[4]) + rotation @ offset)
            # The URDF base frame in the world: PyBullet reports its inertial frame's pose.
            position, orientation = p.getBasePositionAndOrientation(body, physicsClientId=client)
            inertial = _pose(position, orientation)
            base = inertial @ np.linalg.inv(_pose(*p.getDynamicsInfo(body, -1, physicsClientId=client)[3:5]))
            ours = jacobian(joints, links, np.array(points), base)
            rotation = base[:3, :3]
            for k, (link, offset) in enumerate(zip(links, local)):
                # PyBullet's localPosition is in the URDF link frame; its Jacobian in the base frame.
                linear, angular = p.calculateJacobian(body, index[link], offset.tolist(), joints.tolist(),
                                                      [0.0] * len(joints), [0.0] * len(joints), physicsClientId=client)
                in_base = np.vstack([rotation.T @ ours[k][:3], rotation.T @ ours[k][3:]])
                np.testing.assert_allclose(in_base, np.vstack([linear, angular]), atol=2e-6)
    finally:
        p.disconnect(client)


def test_batched_jacobians_equal_one_grasp_at_a_time():
    hand = HandKinematics()
    jacobian = HandJacobian(hand)
    rng = np.random.default_rng(2)
    lower, upper = (limit.numpy() for limit in hand.joint_limits)
    joints = lower + rng.random((3, len(lower))) * (upper - lower)
    bases = np.stack([np.eye(4)] * 3)
    bases[:, :3, 3] = rng.normal(size=(3, 3))
    links = ["l_hand_thumb_fingertip_link", "l_hand_palm_link", "l_hand_index_medial_link",
             "l_hand_pinky_fingertip_link"]
    points, index = rng.normal(size=(4, 3)), np.array([0, 2, 1, 2])
    batched = jacobian(joints, links, points, bases, grasp_index=index)
    for k, g in enumerate(index):
        np.testing.assert_allclose(batched[k], jacobian(joints[g], links[k:k + 1], points[k:k + 1], bases[g])[0],
                                   atol=1e-12)
    np.testing.assert_array_equal(batched[1], 0.0)  # the palm: no joint moves it
    # Older pytorch-kinematics: the per-link forward kinematics gives the same frames.
    jacobian._frame_index = None
    np.testing.assert_allclose(jacobian(joints, links, points, bases, grasp_index=index), batched, atol=1e-12)


def _pose(position, orientation):
    """``4 x 4`` from PyBullet's position and ``xyzw`` quaternion."""
    pose = np.eye(4)
    pose[:3, :3] = np.array(p.getMatrixFromQuaternion(orientation)).reshape(3, 3)
    pose[:3, 3] = position
    return pose


def test_scipy_linprog_gives_the_same_programme(monkeypatch, glass, holding_grasp):
    # highspy is optional: without it SciPy's linprog solves the same programme (ranged rows split).
    settings = HoldSettings(friction=0.3)
    names, loads = lift_and_shake_loads(MASS, settings)
    fast = hold_margin(POINTS, NORMALS, pinch_jacobians(), CENTRE, loads, settings, load_names=names)
    alpha = holding_grasp.quality

    def no_highspy(*args):
        raise ImportError("highspy")

    monkeypatch.setattr(hold_lp, "run_highs", no_highspy)
    slow = hold_margin(POINTS, NORMALS, pinch_jacobians(), CENTRE, loads, settings, load_names=names)
    assert slow.alpha == pytest.approx(fast.alpha, rel=1e-8) and slow.binding_load == fast.binding_load
    assert slow.binding_joint == fast.binding_joint
    assert rescored(glass, holding_grasp).alpha == pytest.approx(alpha, rel=1e-7)
    check_closed_forms()


def test_dominated_loads_are_dropped():
    names, loads = lift_and_shake_loads(MASS)
    assert [names[i] for i in hm.distinct_loads(loads)] == ["shake +x", "shake -x", "shake +z"]


def test_the_main_job_offers_every_metric():
    from ubotorch.experiments.job.grasp_options import GRASP_METRICS, GraspJobOptions

    assert GRASP_METRICS == METRICS
    assert not [m for m in GraspJobOptions(metric="hold-margin").problems() if "--metric" in m]
    assert any("--metric" in m for m in GraspJobOptions(metric="margin").problems())


def test_bad_input_names_the_argument():
    with pytest.raises(ValueError, match="joint_torque"):
        HoldSettings(joint_torque=0.0)
    with pytest.raises(ValueError, match="shake_axes"):
        HoldSettings(shake_axes="xz")
    with pytest.raises(ValueError, match="jacobians"):
        hold_margin(POINTS, NORMALS, np.zeros((2, 6)), CENTRE, weight())
    with pytest.raises(ValueError, match="jacobians"):
        evaluate_grasp_quality(POINTS, NORMALS, None, metric="hold-margin")
    with pytest.raises(ValueError, match="mass"):
        lift_and_shake_loads(0.0)

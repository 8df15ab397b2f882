"""The PyBullet world of one lift-and-shake trial: a floating hand, the object on a table, the motors.

The object stands in its mesh frame (gravity along −z: the revolved objects upright, the drill on
its side) on a static table whose top touches the lowest point of its convex parts; the table
collides with the object only (the hand may reach below the object's base). The hand floats: a
fixed constraint to the world, moved every step, carries it, so its links have real velocities
and friction acts. Every finger's flexion joints are driven towards full closure at most
``joint_speed`` (widest joint; the others in proportion, the synergy) with at most
``joint_torque`` N m: a finger stops on the object with a bounded grip, or at its limit.
"""

from __future__ import annotations

from pathlib import Path
from typing import List, NamedTuple, Sequence

import numpy as np
import pybullet as p
from scipy.spatial.transform import Rotation

__all__ = ["GRAVITY", "ObjectBody", "World", "build_world", "contact_force", "enforce_limits", "flexion_speeds", "lowest_point"]

GRAVITY = 9.81
# The hand's links and the table get friction 1 and no spinning or rolling friction: Bullet
# combines lateral friction as the product of the two bodies' and spinning (rolling) friction as
# ``spinning_a · friction_b + spinning_b · friction_a``, so every contact's coefficients are then
# the object's (the protocol's).
_UNIT_FRICTION = 1.0
_TABLE_HALF = (0.5, 0.5, 0.01)



class ObjectBody(NamedTuple):
    """The object as a dynamic body: convex parts, mesh for the pictures, mass properties.

    Attributes:
        parts: OBJ file of the convex parts.
        vertices, indices: the visual mesh (flat lists).
        mass: kg; com: ``(3,)`` centre of mass; moments: ``(3,)`` principal moments; axes: ``[x, y, z, w]``.
        lowest: the lowest z (m) of the parts, where the table's top is.
    """

    parts: Path
    vertices: list
    indices: list
    mass: float
    com: np.ndarray
    moments: np.ndarray
    axes: list
    lowest: float


class World(NamedTuple):
    """One trial's bodies: ids ``hand``, ``body`` (the object), ``carrier`` (the hand's constraint),
    ``table``; the carrier's start pose ``origin`` ``(3,)`` and ``orientation`` ``[x, y, z, w]``."""

    hand: int
    body: int
    carrier: int
    table: int
    origin: np.ndarray
    orientation: tuple


def lowest_point(parts: Path) -> float:
    """The lowest z (m) of the vertices of an OBJ file."""
    lowest = np.inf
    for line in Path(parts).read_text().splitlines():
        if line.startswith("v "):
            lowest = min(lowest, float(line.split()[3]))
    return float(lowest)


def build_world(cid: int, urdf: Path, hand_pose: np.ndarray, start: Sequence[float], closed: Sequence[float],
                speeds: Sequence[float], torques: Sequence[float], item: ObjectBody, protocol) -> World:
    """A fresh world in client ``cid`` (``resetSimulation``), gravity on.

    Args:
        urdf: the hand's URDF.
        hand_pose: ``4 x 4`` pose of the hand's base (inertial frame, as the static simulator places it).
        start: ``(11,)`` joint angles to start from.
        closed: ``(11,)`` motor targets (full closure on the flexion joints, the start elsewhere).
        speeds: ``(11,)`` largest joint speeds (rad/s).
        torques: ``(11,)`` largest joint torques (N m).
        item: the object.
        protocol: the ``LiftAndShake`` protocol.
    """
    p.resetSimulation(physicsClientId=cid)
    p.setPhysicsEngineParameter(fixedTimeStep=protocol.time_step, numSolverIterations=int(protocol.solver_iterations),
                                deterministicOverlappingPairs=1, physicsClientId=cid)
    p.setGravity(0.0, 0.0, -GRAVITY, physicsClientId=cid)
    hand = p.loadURDF(str(urdf), useFixedBase=False, physicsClientId=cid)
    pose = np.asarray(hand_pose, dtype=np.float64)
    p.resetBasePositionAndOrientation(hand, pose[:3, 3].tolist(), Rotation.from_matrix(pose[:3, :3]).as_quat().tolist(),
                                      physicsClientId=cid)
    for j, angle in enumerate(start):
        p.resetJointState(hand, j, float(angle), physicsClientId=cid)
    # No joint damping: the URDF's 1 N m s/rad on links of about 1e-6 kg m² is applied
    # explicitly and diverges at any usable step (the floating hand flies off at 10 m/s).
    for link in range(p.getNumJoints(hand, physicsClientId=cid)):
        # The armature as link inertia (PyBullet has no rotor inertia): the phalanges' 1e-6 kg m²
        # against the object's 1e-4 leave the solver unconverged, and the grip vibrates.
        inertia = np.maximum(p.getDynamicsInfo(hand, link, physicsClientId=cid)[2], protocol.armature)
        p.changeDynamics(hand, link, localInertiaDiagonal=inertia.tolist(), physicsClientId=cid)
    for link in range(-1, p.getNumJoints(hand, physicsClientId=cid)):
        p.changeDynamics(hand, link, lateralFriction=_UNIT_FRICTION, spinningFriction=0.0, rollingFriction=0.0,
                         jointDamping=0.0, frictionAnchor=1, physicsClientId=cid)
    for j, (target, speed, torque) in enumerate(zip(closed, speeds, torques)):
        p.setJointMotorControl2(hand, j, p.POSITION_CONTROL, targetPosition=float(target), force=float(torque),
                                maxVelocity=float(speed), physicsClientId=cid)
    shape = p.createCollisionShape(p.GEOM_MESH, fileName=str(item.parts), physicsClientId=cid)
    visual = p.createVisualShape(p.GEOM_MESH, vertices=item.vertices, indices=item.indices,
                                 rgbaColor=[0.85, 0.65, 0.2, 1.0], physicsClientId=cid)
    body = p.createMultiBody(item.mass, shape, visual, [0.0, 0.0, 0.0], baseInertialFramePosition=item.com.tolist(),
                             baseInertialFrameOrientation=item.axes, physicsClientId=cid)
    # Friction anchors: without them a gripped object creeps through the fingers (about 1 cm/s
    # under a grip ten times its weight) and every light grasp drops in the lift.
    p.changeDynamics(body, -1, lateralFriction=protocol.lateral_friction, spinningFriction=protocol.spinning_friction,
                     rollingFriction=protocol.rolling_friction, localInertiaDiagonal=item.moments.tolist(),
                     frictionAnchor=1, physicsClientId=cid)
    top = p.createCollisionShape(p.GEOM_BOX, halfExtents=list(_TABLE_HALF), physicsClientId=cid)
    look = p.createVisualShape(p.GEOM_BOX, halfExtents=list(_TABLE_HALF), rgbaColor=[0.6, 0.6, 0.65, 1.0],
                               physicsClientId=cid)
    table = p.createMultiBody(0.0, top, look, [0.0, 0.0, item.lowest - _TABLE_HALF[2]], physicsClientId=cid)
    p.changeDynamics(table, -1, lateralFriction=_UNIT_FRICTION, spinningFriction=0.0, rollingFriction=0.0,
                     physicsClientId=cid)
    for link in range(-1, p.getNumJoints(hand, physicsClientId=cid)):
        p.setCollisionFilterPair(hand, table, link, -1, 0, physicsClientId=cid)
    position, orientation = p.getBasePositionAndOrientation(hand, physicsClientId=cid)
    carrier = p.createConstraint(hand, -1, -1, -1, p.JOINT_FIXED, [0, 0, 0], [0, 0, 0], position,
                                 childFrameOrientation=orientation, physicsClientId=cid)
    p.changeConstraint(carrier, maxForce=protocol.hand_force, physicsClientId=cid)
    return World(hand, body, carrier, table, np.asarray(position), orientation)


def contact_force(cid: int, hand: int, body: int) -> np.ndarray:
    """``(3,)`` net contact force (N, world frame) of the hand on the object now (normal and friction)."""
    total = np.zeros(3)
    for point in p.getContactPoints(hand, body, physicsClientId=cid):
        # The normal points from B towards A and the friction directions act on B; PyBullet may
        # list the object as A or as B.
        on_b = -point[9] * np.asarray(point[7]) + point[10] * np.asarray(point[11]) + point[12] * np.asarray(point[13])
        total += on_b if point[2] == body else -on_b
    return total


def enforce_limits(cid: int, hand: int, joints: Sequence[int], lower: np.ndarray, upper: np.ndarray) -> None:
    """Stop the joints that went past their limits there (inelastic: the outward speed is dropped).

    PyBullet's own limits do not hold on some of the iCub's finger joints (the index's and
    the thumb's distal joints pass their 0 by half a radian when the object pushes them open).
    """
    for j, (angle, speed, *_) in zip(joints, p.getJointStates(hand, list(joints), physicsClientId=cid)):
        if angle < lower[j]:
            p.resetJointState(hand, j, float(lower[j]), max(speed, 0.0), physicsClientId=cid)
        elif angle > upper[j]:
            p.resetJointState(hand, j, float(upper[j]), min(speed, 0.0), physicsClientId=cid)


def flexion_speeds(cid: int, hand: int, joints: List[int]) -> np.ndarray:
    """``(len(joints),)`` joint speeds (rad/s) now."""
    return np.array([state[1] for state in p.getJointStates(hand, joints, physicsClientId=cid)])

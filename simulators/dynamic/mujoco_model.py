"""The lift-and-shake world in MuJoCo: the same iCub URDF, the same convex parts, the same protocol.

The hand's URDF (``HandKinematics.urdf_path``, its STL meshes) gets a floating root so that MuJoCo
compiles the palm as a free body; a weld to a mocap body carries it, as PyBullet's constraint
does. The object is one body with a free joint and one mesh geom per V-HACD part (the file
PyBullet loads), with the same mass, centre of mass and principal inertia; the table is a box
whose top touches the parts' lowest point and that collides with the object only (contype
bits). The hand's link inertias are PyBullet's (from the static simulator's client), every finger
joint gets the protocol's ``armature`` as rotor inertia, and every geom the protocol's sliding,
torsional and rolling friction (MuJoCo combines two geoms' coefficients by their maximum).
"""

from __future__ import annotations

import math
import re
from pathlib import Path
from typing import Dict, List, NamedTuple, Sequence

import mujoco
import numpy as np
import pybullet as p

__all__ = ["MuJoCoWorld", "build_mujoco_world", "convex_parts"]

_FLOAT_ROOT = ('<link name="ubotorch_world_root"/>\n<joint name="ubotorch_float" type="floating">'
               '<parent link="ubotorch_world_root"/><child link="{root}"/></joint>\n')
# Contact bits: the hand touches the object only, the table the object only.
_HAND, _TABLE, _OBJECT = (1, 0), (2, 2), (3, 3)
_TABLE_HALF = (0.5, 0.5, 0.01)
# The carrier's weld: time constant 1/120 s (a stiffer one shakes the hand), critically damped.
_WELD_TIME, _WELD_DAMPING = 1.0 / 120.0, 1.0
# Stiffness (N m/rad) and damping (N m s/rad) of the servos that hold the preset joints.
_PRESET_KP, _PRESET_KV = 50.0, 0.5


class MuJoCoWorld(NamedTuple):
    """A compiled world and the ids a trial needs.

    Attributes:
        model, data: MuJoCo's.
        palm: the palm's body id; item: the object's body id; mocap: the carrier's mocap index.
        hand_qpos: ``(11,)`` qpos addresses of the finger joints (``HandKinematics`` order);
        hand_dof: their dof addresses; palm_qpos, item_qpos: the free joints' qpos addresses.
        hand_geoms, item_geoms, table_geom: geom ids.
        flexion_actuators, preset_actuators: actuator ids per joint index.
    """

    model: object
    data: object
    palm: int
    item: int
    mocap: int
    hand_qpos: np.ndarray
    hand_dof: np.ndarray
    palm_qpos: int
    item_qpos: int
    hand_geoms: frozenset
    item_geoms: frozenset
    table_geom: int
    actuators: Dict[int, int]


def convex_parts(parts: Path) -> List[np.ndarray]:
    """The vertices ``(n_i, 3)`` of each ``o`` group of a V-HACD OBJ file."""
    groups: List[List[List[float]]] = []
    for line in Path(parts).read_text().splitlines():
        if line.startswith("o ") or (line.startswith("v ") and not groups):
            groups.append([])
        if line.startswith("v "):
            groups[-1].append([float(v) for v in line.split()[1:4]])
    return [np.asarray(g, dtype=np.float64) for g in groups if len(g) >= 4]


def _quat_wxyz(xyzw: Sequence[float]) -> List[float]:
    x, y, z, w = xyzw
    return [w, x, y, z]


def _pybullet_inertials(urdf: Path) -> Dict[str, tuple]:
    """``{link name: (mass, inertia diagonal, inertial position, inertial [x, y, z, w])}`` of the floating hand in PyBullet."""
    cid = p.connect(p.DIRECT)
    try:
        hand = p.loadURDF(str(urdf), useFixedBase=False, physicsClientId=cid)
        links = {p.getBodyInfo(hand, physicsClientId=cid)[0].decode(): -1}
        links.update({p.getJointInfo(hand, j, physicsClientId=cid)[12].decode(): j
                      for j in range(p.getNumJoints(hand, physicsClientId=cid))})
        return {name: tuple(p.getDynamicsInfo(hand, link, physicsClientId=cid)[i] for i in (0, 2, 3, 4))
                for name, link in links.items()}
    finally:
        p.disconnect(physicsClientId=cid)


def build_mujoco_world(simulator, item, protocol, joint_names: Sequence[str], flexion: Sequence[int],
                       substeps: int = 4) -> MuJoCoWorld:
    """Compile the world of ``simulator``'s hand and ``item`` (a ``dynamic_world.ObjectBody``).

    Args:
        simulator: the static ``PyBulletGraspSimulator`` (its URDF, and its client for the link inertias).
        item: the object.
        protocol: the ``LiftAndShake`` protocol (friction, torques, armature, step).
        joint_names: the 11 finger joints in ``HandKinematics`` order.
        flexion: indices of the joints the synergy closes (velocity-driven); the others are held.
        substeps: MuJoCo steps per protocol step (``MuJoCoGraspValidator.substeps``).

    Raises:
        ValueError: MuJoCo cannot compile the URDF or a part.
    """
    text = re.sub(r"<texture[^>]*/>", "", Path(simulator.hand.urdf_path).read_text())
    root = re.search(r'<link name="([^"]+)"', text).group(1)
    text = re.sub(r"(<robot[^>]*>)", lambda m: m.group(1) + "\n" + _FLOAT_ROOT.format(root=root), text, count=1)
    try:
        spec = mujoco.MjSpec.from_string(text)
    except Exception as error:  # noqa: BLE001 - MuJoCo raises its own error types
        raise ValueError(f"MuJoCo cannot read the hand's URDF: {error}") from None
    spec.option.timestep = protocol.time_step / substeps
    spec.option.gravity = [0.0, 0.0, -9.81]
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    # Elliptic friction cones with impratio 10 (MuJoCo's advice for grasping): with the default
    # pyramidal cones every light grasp slid out of the fingers before the lift.
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    spec.option.impratio = 10.0
    friction = [protocol.lateral_friction, protocol.spinning_friction, protocol.rolling_friction]
    # PyBullet's inertias (it computes them from the collision shapes; the URDF's 0.01 kg m² are placeholders).
    inertials = _pybullet_inertials(simulator.hand.urdf_path)
    for name, (mass, inertia, position, orientation) in inertials.items():
        body = spec.body(name)
        body.explicitinertial = True
        body.mass, body.inertia, body.ipos, body.iquat = mass, list(inertia), list(position), _quat_wxyz(orientation)
        body.fullinertia = [math.nan] * 6  # unset: the URDF's full tensor would override the diagonal
        for geom in body.geoms:
            geom.contype, geom.conaffinity = _HAND
            geom.friction, geom.condim = friction, 6
    for name in joint_names:
        joint = spec.joint(name)
        joint.armature = protocol.armature
        joint.damping = np.zeros_like(np.atleast_1d(joint.damping), dtype=np.float64)  # as in PyBullet
    spec.body(root).pos = [0.0, 0.0, 0.0]
    spec.worldbody.add_body(name="ubotorch_carrier", mocap=True)
    weld = spec.add_equality(type=mujoco.mjtEq.mjEQ_WELD, objtype=mujoco.mjtObj.mjOBJ_BODY, name1=root,
                             name2="ubotorch_carrier")
    weld.data[:11] = [0, 0, 0, 0, 0, 0, 1, 0, 0, 0, 1]
    weld.solref = [_WELD_TIME, _WELD_DAMPING]
    body = spec.worldbody.add_body(name="ubotorch_object")
    body.add_freejoint(name="ubotorch_object_free")
    body.explicitinertial = True
    body.mass, body.ipos, body.inertia = item.mass, item.com.tolist(), item.moments.tolist()
    body.iquat = _quat_wxyz(item.axes)
    for i, vertices in enumerate(convex_parts(item.parts)):
        spec.add_mesh(name=f"ubotorch_part{i}", uservert=vertices.ravel().tolist())
        geom = body.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"ubotorch_part{i}", name=f"ubotorch_part{i}")
        geom.contype, geom.conaffinity = _OBJECT
        geom.friction, geom.condim, geom.density = friction, 6, 0.0
    table = spec.worldbody.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, name="ubotorch_table", size=list(_TABLE_HALF),
                                    pos=[0.0, 0.0, item.lowest - _TABLE_HALF[2]])
    table.contype, table.conaffinity = _TABLE
    table.friction, table.condim = friction, 6
    actuators = {}
    for j, name in enumerate(joint_names):
        actuator = spec.add_actuator(name=f"ubotorch_motor{j}", target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
        actuator.forcelimited = True
        if j in flexion:  # velocity servo: closes at the commanded speed until its torque saturates
            actuator.set_to_velocity(kv=protocol.joint_torque / (0.1 * protocol.joint_speed))
            actuator.forcerange = [-protocol.joint_torque, protocol.joint_torque]
        else:
            actuator.set_to_position(kp=_PRESET_KP, kv=_PRESET_KV)
            actuator.forcerange = [-protocol.preset_torque, protocol.preset_torque]
        actuators[j] = j
    try:
        model = spec.compile()
    except Exception as error:  # noqa: BLE001
        raise ValueError(f"MuJoCo cannot compile the lift-and-shake world: {error}") from None
    data = mujoco.MjData(model)

    def body_id(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, name)

    def joint_id(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

    palm, item_body = body_id(root), body_id("ubotorch_object")
    hand_bodies = {body_id(name) for name in inertials}
    geoms_of = lambda bodies: frozenset(g for g in range(model.ngeom) if model.geom_bodyid[g] in bodies)  # noqa: E731
    return MuJoCoWorld(model, data, palm, item_body, int(model.body_mocapid[body_id("ubotorch_carrier")]),
                       np.array([model.jnt_qposadr[joint_id(n)] for n in joint_names]),
                       np.array([model.jnt_dofadr[joint_id(n)] for n in joint_names]),
                       int(model.jnt_qposadr[joint_id("ubotorch_float")]),
                       int(model.jnt_qposadr[joint_id("ubotorch_object_free")]),
                       geoms_of(hand_bodies), geoms_of({item_body}),
                       mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "ubotorch_table"), actuators)

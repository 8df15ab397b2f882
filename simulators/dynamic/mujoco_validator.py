"""The lift-and-shake trial in MuJoCo, the referee of the PyBullet one (``simulators.dynamic.validator``).

The same protocol (``LiftAndShake``), the same static grasps, the same start and the same
measurements, in the world of ``simulators.dynamic.mujoco_model``: the fingers start backed off from the
static grasp, velocity servos close them at ``joint_speed`` with at most ``joint_torque`` until they
stop, then the carrier rests, lifts, shakes and holds; slip and rotation of the object's centre
of mass in the palm frame are measured from the end of closing. Needs the ``mujoco`` package
(the ``mujoco`` extra); pictures need an OpenGL context MuJoCo can open without a display
(``MUJOCO_GL=egl`` set before ``mujoco`` is imported).
"""

from __future__ import annotations

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from simulators.dynamic.validator import DynamicGraspValidator
from simulators.dynamic.mujoco_model import MuJoCoWorld, build_mujoco_world

__all__ = ["MuJoCoGraspValidator"]

#: MuJoCo's own step (s): at the protocol's step (1/240 s and longer) the velocity servos and the
#: phalanges' contacts vibrate and no finger comes to rest, so each protocol step is split.
PHYSICS_STEP = 1.0 / 960.0


class MuJoCoGraspValidator(DynamicGraspValidator):
    """Lift-and-shake trials in MuJoCo (module docstring); the interface of ``DynamicGraspValidator``.

    Pictures (``simulate(frames=...)``) are taken at the PyBullet validator's times with its camera, so
    that the two engines' strips of one trial can be set side by side.
    """

    engine = "mujoco"

    @property
    def substeps(self) -> int:
        """MuJoCo steps per protocol step (``model.opt.timestep = time_step / substeps`` <= ``PHYSICS_STEP``)."""
        return max(1, int(round(self.protocol.time_step / PHYSICS_STEP)))

    def _connect(self) -> None:
        synergy = self.simulator.synergy
        flexion = [j for j in range(len(synergy.span)) if float(synergy.span[j]) > 0]
        self.world: MuJoCoWorld = build_mujoco_world(self.simulator, self.item, self.protocol,
                                                     list(self.simulator.hand.joint_names), flexion, self.substeps)
        self.client = 0

    def close(self) -> None:
        """Nothing to release (MuJoCo's model lives in this process)."""
        self.client = -1

    def _pose(self, body: int, com: bool = False) -> np.ndarray:
        data = self.world.data
        pose = np.eye(4)
        pose[:3, :3] = (data.ximat if com else data.xmat)[body].reshape(3, 3)
        pose[:3, 3] = (data.xipos if com else data.xpos)[body]
        return pose

    def _touching(self, geoms) -> bool:
        world, data = self.world, self.world.data
        for i in range(data.ncon):
            g1, g2 = data.contact[i].geom1, data.contact[i].geom2
            if (g1 in world.item_geoms and g2 in geoms) or (g2 in world.item_geoms and g1 in geoms):
                return True
        return False

    # MuJoCo's steps of the trial (``DynamicGraspValidator.simulate`` runs them); the state is
    # the carrier's start pose, 4 x 4.
    _failure = "dynamic simulation (mujoco):"
    _renderer = None  # the open camera of a pictured trial

    def _start(self, result) -> np.ndarray:
        """Set the start state of ``result``'s trial; the carrier's start pose (``4 x 4``)."""
        world, model, data = self.world, self.world.model, self.world.data
        mujoco.mj_resetData(model, data)
        palm = self.simulator.link_pose(result.hand_pose)
        quat = Rotation.from_matrix(palm[:3, :3]).as_quat()
        wxyz = [quat[3], quat[0], quat[1], quat[2]]
        data.qpos[world.palm_qpos:world.palm_qpos + 7] = [*palm[:3, 3], *wxyz]
        data.qpos[world.item_qpos:world.item_qpos + 7] = [0, 0, 0, 1, 0, 0, 0]
        angles = np.asarray(result.joint_angles, dtype=np.float64)
        data.qpos[world.hand_qpos] = self.shifted(angles, -self.protocol.backoff)
        data.mocap_pos[world.mocap], data.mocap_quat[world.mocap] = palm[:3, 3], wxyz
        targets, speeds, _ = self.motors(angles)
        for j, actuator in world.actuators.items():
            data.ctrl[actuator] = speeds[j] if j in self._flexion else targets[j]
        mujoco.mj_forward(model, data)
        return palm

    def _step(self, palm: np.ndarray) -> None:
        mujoco.mj_step(self.world.model, self.world.data, self.substeps)

    def _flexion_speed(self, palm: np.ndarray) -> float:
        return float(np.abs(self.world.data.qvel[self.world.hand_dof[self._flexion]]).max())

    def _relative(self, palm: np.ndarray) -> np.ndarray:
        world = self.world
        return np.linalg.inv(self._pose(world.palm)) @ self._pose(world.item, com=True)

    def _on_table(self, palm: np.ndarray) -> bool:
        return self._touching({self.world.table_geom})

    def _hand_force(self, palm: np.ndarray) -> np.ndarray:
        """``(3,)`` net contact force (N, world) of the hand on the object now."""
        world, model, data = self.world, self.world.model, self.world.data
        total, wrench = np.zeros(3), np.zeros(6)
        for i in range(data.ncon):
            contact = data.contact[i]
            g1, g2 = contact.geom1, contact.geom2
            if g1 in world.item_geoms and g2 in world.hand_geoms:
                sign = -1.0  # the force in the contact frame acts on geom2 (the hand) from geom1
            elif g2 in world.item_geoms and g1 in world.hand_geoms:
                sign = 1.0
            else:
                continue
            mujoco.mj_contactForce(model, data, i, wrench)
            # contact.frame's rows are the normal and two tangents; the normal points from geom1 to geom2.
            total += sign * contact.frame.reshape(3, 3).T @ wrench[:3]
        return total

    def _carry(self, palm: np.ndarray, offset: np.ndarray) -> None:
        self.world.data.mocap_pos[self.world.mocap] = palm[:3, 3] + offset

    def _touching_hand(self, palm: np.ndarray) -> bool:
        return self._touching(self.world.hand_geoms)

    def _lifted(self, palm: np.ndarray) -> float:
        return float(self.world.data.xpos[self.world.palm][2] - palm[2, 3])

    def _open_camera(self, camera, size: int):
        self._renderer = _Pictures(self.world.model, camera, size)
        return lambda: self._renderer(self.world.data)

    def _close_camera(self) -> None:
        if self._renderer is not None:
            self._renderer.close()
            self._renderer = None


class _Pictures:
    """MuJoCo pictures of a world from the PyBullet validator's ``(eye, target, up)`` camera (z up).

    Raises:
        RuntimeError: MuJoCo cannot open an OpenGL context (set ``MUJOCO_GL=egl`` before importing it).
    """

    def __init__(self, model, camera, size: int) -> None:
        eye, target, _ = (np.asarray(v, dtype=np.float64) for v in camera)
        try:
            self.renderer = mujoco.Renderer(model, size, size)
        except Exception as error:  # noqa: BLE001 - MuJoCo's GL errors are of several types
            raise RuntimeError(f"MuJoCo cannot draw pictures here ({type(error).__name__}: {error}); set "
                               "MUJOCO_GL=egl before mujoco is imported") from None
        forward = (target - eye) / np.linalg.norm(target - eye)
        model.vis.global_.fovy = 40.0  # the PyBullet pictures' field of view
        self.camera = mujoco.MjvCamera()
        self.camera.lookat[:] = target
        self.camera.distance = float(np.linalg.norm(target - eye))
        self.camera.azimuth = float(np.degrees(np.arctan2(forward[1], forward[0])))
        self.camera.elevation = float(np.degrees(np.arcsin(forward[2])))

    def __call__(self, data) -> np.ndarray:
        self.renderer.update_scene(data, self.camera)
        return np.ascontiguousarray(self.renderer.render())

    def close(self) -> None:
        self.renderer.close()

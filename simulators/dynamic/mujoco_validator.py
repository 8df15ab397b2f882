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

import math
import time
from typing import List

import mujoco
import numpy as np
from scipy.spatial.transform import Rotation

from simulators.dynamic.validator import DynamicGraspValidator
from simulators.dynamic.outcome import DynamicOutcome, moved, picture_steps, unsimulated
from simulators.dynamic.world import GRAVITY
from simulators.dynamic.lift_and_shake import ABORT_FACTOR, CHECK_INTERVAL, LIFT_FORCE_WINDOW, STOP_INTERVAL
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

    def _relative(self, hand=None, body=None) -> np.ndarray:
        world = self.world
        return np.linalg.inv(self._pose(world.palm)) @ self._pose(world.item, com=True)

    def _touching(self, geoms) -> bool:
        world, data = self.world, self.world.data
        for i in range(data.ncon):
            g1, g2 = data.contact[i].geom1, data.contact[i].geom2
            if (g1 in world.item_geoms and g2 in geoms) or (g2 in world.item_geoms and g1 in geoms):
                return True
        return False

    def _hand_force(self) -> np.ndarray:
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

    def _reset(self, result) -> np.ndarray:
        """Set the start state of ``result``'s trial; the carrier's start pose (``4 x 4``)."""
        world, model, data = self.world, self.world.model, self.world.data
        mujoco.mj_resetData(model, data)
        palm = np.asarray(result.hand_pose, dtype=np.float64) @ self.simulator.link_in_base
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

    def simulate(self, result, frames: int = 0, camera=None, size: int = 320) -> DynamicOutcome:
        """The lift-and-shake trial of a static ``GraspResult`` in MuJoCo; never raises."""
        if frames and camera is None:
            raise ValueError("camera must be given with frames (see simulators.dynamic.render)")
        started, protocol, dt = time.perf_counter(), self.protocol, self.protocol.time_step
        self.frames = []
        if result.collided_at_approach:
            return unsimulated(result)
        world, model, data = self.world, self.world.model, self.world.data
        shots = picture_steps(protocol, frames)
        renderer = _Pictures(model, camera, size) if frames else None

        def shoot(k: int, phase: str) -> None:
            if k in shots:
                self.frames.append((k * dt, phase, renderer(data)))

        try:
            palm = self._reset(result)
            limit, closed = int(round(protocol.close_time / dt)), 0
            while closed < limit:
                shoot(closed, "close")
                mujoco.mj_step(model, data, self.substeps)
                closed += 1
                if closed % protocol.steps(STOP_INTERVAL) == 0 and \
                        np.abs(data.qvel[world.hand_dof[self._flexion]]).max() < protocol.stop_speed:
                    break
            shots = picture_steps(protocol, frames, closed)
            reference = self._relative()
            steps, rested = int(round(protocol.duration / dt)), int(round(protocol.rest_time / dt))
            check, window = protocol.steps(CHECK_INTERVAL), protocol.steps(LIFT_FORCE_WINDOW)
            settle, slip, angle, k = math.nan, 0.0, 0.0, 0
            forces: List[np.ndarray] = []
            on_table = True
            for k in range(steps + 1):
                if shots:
                    shoot(closed + k, protocol.phase_at(k * dt))
                if k == rested:
                    settle = moved(reference, self._relative())[0]
                if on_table:
                    on_table = self._touching({world.table_geom})
                if not on_table and len(forces) < window:
                    forces.append(self._hand_force() / (self.mass * GRAVITY))
                if k % check == 0 or k == steps:
                    slip, angle = moved(reference, self._relative())
                    if not frames and slip > ABORT_FACTOR * protocol.threshold:
                        break
                if k == steps:
                    break
                data.mocap_pos[world.mocap] = palm[:3, 3] + protocol.hand_offset((k + 1) * dt)
                mujoco.mj_step(model, data, self.substeps)
            touching = self._touching(world.hand_geoms)
            lifted = float(data.xpos[world.palm][2] - palm[2, 3])
        except Exception as error:  # noqa: BLE001 - a failed simulation is a failed trial
            if renderer is not None:
                renderer.close()
            self._connect()
            return unsimulated(result, error=f"dynamic simulation (mujoco): {type(error).__name__}: {error}",
                               seconds=time.perf_counter() - started)
        if renderer is not None:
            renderer.close()
        if math.isnan(settle):
            settle = slip
        lift_force = tuple(float(v) for v in np.mean(forces, axis=0)) if forces else None
        return DynamicOutcome(bool(touching and slip < protocol.threshold), float(slip), float(angle), float(settle),
                              touching, lifted, float(result.quality), bool(result.force_closure),
                              int(result.num_contacts), seconds=time.perf_counter() - started,
                              ended_at=(closed + k) * dt, closing_time=closed * dt, lift_force=lift_force)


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

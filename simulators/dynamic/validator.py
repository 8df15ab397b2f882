"""Dynamic validation of a grasp: close on the object resting on a table, lift and shake it (PyBullet).

The static grasp (``PyBulletGraspSimulator``) places the hand and closes it kinematically; here the
same placement starts a dynamic simulation in the validator's own PyBullet client
(``simulators.dynamic.world``), under the protocol ``simulators.dynamic.lift_and_shake.LiftAndShake``:

1. *close*: the object rests on the table under gravity; the fingers start ``backoff`` radians
   more open than the static grasp and close towards full closure, torque- and speed-limited,
   until every flexion joint has stopped (at most ``close_time``). Nothing holds the object but
   the table and the fingers, so no squeeze is stored to be released later.
2. *rest, lift, shake, hold* (``LiftAndShake.hand_offset``). The slip (``displacement``) and the
   rotation of the object's centre of mass in the palm frame are measured from the end of
   closing, so the settling of the grip counts. The grasp *held* when the object still touches
   the hand at the end and slipped less than ``threshold``.

Every trial starts from ``resetSimulation``, so a grasp gives the same outcome bit for bit; a
failed PyBullet call is an outcome with ``error`` set, never an exception out of
:meth:`DynamicGraspValidator.trial` or :meth:`~DynamicGraspValidator.simulate`.
"""

from __future__ import annotations

import contextlib
import dataclasses
import math
import os
import time
from typing import List, Optional, Tuple

import numpy as np
import pybullet as p
from scipy.spatial.transform import Rotation

from kinematics import FINGERS
from simulators.dynamic.body import convex_decomposition, mass_properties
from simulators.dynamic.outcome import DynamicOutcome, moved, picture_steps, pose_matrix, unsimulated
from simulators.dynamic.world import (GRAVITY, ObjectBody, World, build_world, contact_force, enforce_limits,
                                      flexion_speeds, lowest_point)
from simulators.dynamic.lift_and_shake import (ABORT_FACTOR, CHECK_INTERVAL, LIFT_FORCE_WINDOW, STOP_INTERVAL,
                                               LiftAndShake)

__all__ = ["DynamicGraspValidator", "DynamicOutcome", "LiftAndShake"]


class DynamicGraspValidator:
    """Lift-and-shake trials of the grasps of one ``PyBulletGraspSimulator`` (module docstring).

    :meth:`simulate` runs the protocol's schedule once for every engine; an engine supplies its
    steps (``_start``, ``_step``, ``_flexion_speed``, ``_relative``, ``_on_table``, ``_hand_force``,
    ``_carry``, ``_touching_hand``, ``_lifted`` and the camera), as ``MuJoCoGraspValidator`` does.

    Args:
        simulator: the static simulator whose grasps are validated (object, hand, synergy); its
            own client only makes the static grasps, this validator has another.
        protocol: the ``LiftAndShake`` protocol (``None``: the defaults).
        cache_dir: folder of the cached V-HACD decompositions (``simulators.dynamic.body``).

    Attributes:
        mass: the object's mass (kg).
        parts: the OBJ file of its convex parts.
        frames: after a pictured :meth:`simulate`, ``(time s, phase, H x W x 3 uint8)`` pictures.

    Raises:
        ValueError: the object's mesh encloses no volume or cannot be decomposed, or a bad protocol.
    """

    engine = "pybullet"

    def __init__(self, simulator, protocol: Optional[LiftAndShake] = None,
                 cache_dir: Optional[os.PathLike] = None) -> None:
        self.protocol = LiftAndShake() if protocol is None else protocol
        if not isinstance(self.protocol, LiftAndShake):
            raise ValueError(f"protocol must be a LiftAndShake, got {type(self.protocol).__name__}")
        self.simulator = simulator
        mesh = simulator.mesh
        self.mass, com, moments, axes = mass_properties(mesh, self.protocol.density)
        self.parts = convex_decomposition(mesh, cache_dir)
        self.item = ObjectBody(self.parts, np.asarray(mesh.vertices, dtype=np.float64).tolist(),
                               np.asarray(mesh.faces, dtype=np.int64).ravel().tolist(), self.mass, com, moments,
                               Rotation.from_matrix(axes).as_quat().tolist(), lowest_point(self.parts))
        synergy = simulator.synergy
        self._lower, self._span = synergy.preset.numpy().copy(), synergy.span.numpy().copy()
        joints = synergy.finger_joints()
        # Per finger: its flexion joints and the widest-range one (a closure is its travel).
        self._fingers = [joints[f] for f in FINGERS]
        self._widest = [max(js, key=lambda j: self._span[j]) for js in self._fingers]
        self._flexion = sorted(j for js in self._fingers for j in js)
        self._all_joints = list(range(len(self._lower)))
        self._joint_lower = simulator.hand.lower.detach().double().numpy().copy()
        self._joint_upper = simulator.hand.upper.detach().double().numpy().copy()
        self.frames: List[Tuple[float, str, np.ndarray]] = []
        self.client = -1
        self._connect()

    def _connect(self) -> None:
        self.close()
        self.client = p.connect(p.DIRECT)
        if self.client < 0:
            raise p.error("could not connect to a PyBullet DIRECT server")

    def close(self) -> None:
        """Disconnect the validator's client (idempotent)."""
        if getattr(self, "client", -1) >= 0:
            with contextlib.suppress(p.error):  # already gone
                p.disconnect(physicsClientId=self.client)
            self.client = -1

    def __del__(self) -> None:
        self.close()

    def shifted(self, joint_angles: np.ndarray, radians: float) -> np.ndarray:
        """``(11,)`` joint angles with every finger's closure moved by ``radians`` along the synergy.

        ``c_f = (q_w − lower_w) / span_w`` on finger ``f``'s widest joint ``w``; its flexion joints
        become ``lower + clip(c_f + radians / span_w, 0, 1) · span``; the other joints (opposition,
        thumb rotation, adduction) keep their angle. ``−backoff`` gives the start.
        """
        joint_angles = np.asarray(joint_angles, dtype=np.float64)
        shifted = joint_angles.copy()
        for joints, w in zip(self._fingers, self._widest):
            closure = (joint_angles[w] - self._lower[w] + radians) / self._span[w]
            shifted[joints] = self._lower[joints] + min(max(closure, 0.0), 1.0) * self._span[joints]
        return shifted

    def motors(self, joint_angles: np.ndarray) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``(targets, speeds, torques)``, ``(11,)`` each: full closure at ``joint_speed`` (widest
        joint, the others in proportion to their range) with ``joint_torque`` on the flexion
        joints; the others hold their angle with ``preset_torque``."""
        protocol = self.protocol
        targets = np.asarray(joint_angles, dtype=np.float64).copy()
        speeds = np.full(targets.shape, protocol.joint_speed)
        torques = np.full(targets.shape, protocol.preset_torque)
        for joints, w in zip(self._fingers, self._widest):
            targets[joints] = self._lower[joints] + self._span[joints]
            speeds[joints] = protocol.joint_speed * self._span[joints] / self._span[w]
            torques[joints] = protocol.joint_torque
        return targets, speeds, torques

    def trial(self, params) -> DynamicOutcome:
        """The static grasp at normalised ``params``, then its lift-and-shake trial; never raises."""
        started = time.perf_counter()
        try:
            result = self.simulator.grasp(params)
        except Exception as error:  # noqa: BLE001 - a failed simulation is a failed trial
            with contextlib.suppress(Exception):
                self.simulator.connect()  # the next grasp gets a working static client
            return unsimulated(error=f"static grasp: {type(error).__name__}: {error}",
                               seconds=time.perf_counter() - started)
        return dataclasses.replace(self.simulate(result), seconds=time.perf_counter() - started)

    # ----------------------------------------------------------------------------------------
    # the trial, for every engine: a subclass supplies the engine's steps (the hooks below)
    def simulate(self, result, frames: int = 0, camera=None, size: int = 320) -> DynamicOutcome:
        """The lift-and-shake trial of a static ``GraspResult``; never raises.

        Args:
            result: the static grasp (its hand pose, joint angles and quality).
            frames: pictures to take at evenly spread times (0: none; then a trial stops early
                once the object has fallen out); they land in ``self.frames``.
            camera: ``(eye, target, up)`` world camera of the pictures.
            size: picture side in pixels.

        Raises:
            ValueError: pictures without a camera.
        """
        if frames and camera is None:
            raise ValueError("camera must be given with frames (see simulators.dynamic.render)")
        started, protocol, dt = time.perf_counter(), self.protocol, self.protocol.time_step
        self.frames = []
        if result.collided_at_approach:
            return unsimulated(result)
        shots = picture_steps(protocol, frames)
        picture = self._open_camera(camera, size) if frames else None

        def shoot(k: int, phase: str) -> None:
            if k in shots:
                self.frames.append((k * dt, phase, picture()))

        try:
            state = self._start(result)
            closed = self._close_fingers(state, shoot)
            shots = picture_steps(protocol, frames, closed)
            reference = self._relative(state)
            steps, rested = int(round(protocol.duration / dt)), int(round(protocol.rest_time / dt))
            check, window = protocol.steps(CHECK_INTERVAL), protocol.steps(LIFT_FORCE_WINDOW)
            settle, slip, angle, k = math.nan, 0.0, 0.0, 0
            forces: List[np.ndarray] = []
            on_table = True
            for k in range(steps + 1):
                if shots:
                    shoot(closed + k, protocol.phase_at(k * dt))
                if k == rested:
                    settle = moved(reference, self._relative(state))[0]
                if on_table:  # until the hand alone carries the object
                    on_table = self._on_table(state)
                if not on_table and len(forces) < window:
                    forces.append(self._hand_force(state) / (self.mass * GRAVITY))
                if k % check == 0 or k == steps:
                    slip, angle = moved(reference, self._relative(state))
                    if not frames and slip > ABORT_FACTOR * protocol.threshold:
                        break  # fallen out of the hand: the rest of the trial cannot bring it back
                if k == steps:
                    break
                self._carry(state, protocol.hand_offset((k + 1) * dt))
                self._step(state)
            touching, lifted = self._touching_hand(state), self._lifted(state)
        except Exception as error:  # noqa: BLE001 - a failed simulation is a failed trial
            with contextlib.suppress(Exception):
                self._close_camera()
                self._connect()  # the next trial gets a working engine
            return unsimulated(result, error=f"{self._failure} {type(error).__name__}: {error}",
                               seconds=time.perf_counter() - started)
        self._close_camera()
        if math.isnan(settle):
            settle = slip  # stopped while resting: it fell out before the lift
        lift_force = tuple(float(v) for v in np.mean(forces, axis=0)) if forces else None
        return DynamicOutcome(bool(touching and slip < protocol.threshold), float(slip), float(angle), float(settle),
                              touching, float(lifted), float(result.quality), bool(result.force_closure),
                              int(result.num_contacts), seconds=time.perf_counter() - started,
                              ended_at=(closed + k) * dt, closing_time=closed * dt, lift_force=lift_force)

    def _close_fingers(self, state, shoot) -> int:
        """Step until every flexion joint has stopped (at most ``close_time``); the steps taken."""
        protocol = self.protocol
        limit, every = int(round(protocol.close_time / protocol.time_step)), protocol.steps(STOP_INTERVAL)
        for k in range(limit):
            shoot(k, "close")
            self._step(state)
            if (k + 1) % every == 0 and self._flexion_speed(state) < protocol.stop_speed:
                return k + 1
        return limit

    # ----------------------------------------------------------------------------------------
    # PyBullet's steps of the trial (MuJoCoGraspValidator has its own)
    _failure = "dynamic simulation:"

    def _build(self, result) -> World:
        """A fresh world for ``result`` (``simulators.dynamic.world.build_world``)."""
        angles = np.asarray(result.joint_angles, dtype=np.float64)
        return build_world(self.client, self.simulator.hand.urdf_path, result.hand_pose,
                           self.shifted(angles, -self.protocol.backoff), *self.motors(angles), self.item, self.protocol)

    def _start(self, result) -> World:
        """The trial's world (it carries the carrier's start pose for :meth:`_carry`)."""
        return self._build(result)

    def _step(self, world: World) -> None:
        """One simulation step, the finger joints kept within their limits."""
        p.stepSimulation(physicsClientId=self.client)
        enforce_limits(self.client, world.hand, self._all_joints, self._joint_lower, self._joint_upper)

    def _flexion_speed(self, world: World) -> float:
        return float(np.abs(flexion_speeds(self.client, world.hand, self._flexion)).max())

    def _relative(self, world: World) -> np.ndarray:
        """The object's centre-of-mass pose in the hand base's frame, ``4 x 4``."""
        cid = self.client
        return np.linalg.inv(pose_matrix(*p.getBasePositionAndOrientation(world.hand, physicsClientId=cid))) @ \
            pose_matrix(*p.getBasePositionAndOrientation(world.body, physicsClientId=cid))

    def _on_table(self, world: World) -> bool:
        return bool(p.getContactPoints(world.table, world.body, physicsClientId=self.client))

    def _hand_force(self, world: World) -> np.ndarray:
        return contact_force(self.client, world.hand, world.body)

    def _carry(self, world: World, offset: np.ndarray) -> None:
        p.changeConstraint(world.carrier, (world.origin + offset).tolist(), jointChildFrameOrientation=world.orientation,
                           maxForce=self.protocol.hand_force, physicsClientId=self.client)

    def _touching_hand(self, world: World) -> bool:
        return bool(p.getContactPoints(world.hand, world.body, physicsClientId=self.client))

    def _lifted(self, world: World) -> float:
        return p.getBasePositionAndOrientation(world.hand, physicsClientId=self.client)[0][2] - world.origin[2]

    def _open_camera(self, camera, size: int):
        """A callable taking a picture of the world now (``size x size x 3`` uint8)."""
        return lambda: self._picture(camera, size)

    def _close_camera(self) -> None:
        """Release what :meth:`_open_camera` opened (nothing in PyBullet)."""

    def _picture(self, camera, size: int) -> np.ndarray:
        """A TinyRenderer picture of the world now, ``size x size x 3`` uint8."""
        eye, target, up = (np.asarray(v, dtype=np.float64) for v in camera)
        cid = self.client
        view = p.computeViewMatrix(eye.tolist(), target.tolist(), up.tolist(), physicsClientId=cid)
        projection = p.computeProjectionMatrixFOV(40.0, 1.0, 0.01, 3.0, physicsClientId=cid)
        _, _, rgba, _, _ = p.getCameraImage(size, size, view, projection, renderer=p.ER_TINY_RENDERER,
                                            lightDirection=(eye - target).tolist(), shadow=0, physicsClientId=cid)
        return np.ascontiguousarray(np.asarray(rgba, dtype=np.uint8).reshape(size, size, 4)[:, :, :3])

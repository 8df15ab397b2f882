"""Grasp simulation with PyBullet: place the iCub hand on an object, close it as Simox does, score it.

The closing follows Simox's power grasp (REFERENCE section 5): every finger closes by fine steps
of ``step`` radians (its widest-range joint; the others in proportion), a step that would make the
finger collide with the object is undone and that finger stops, and the contacts are the closest
point pairs within ``contact_distance`` at the final, non-colliding pose. Nothing is simulated
dynamically: poses and joints are set directly and only collision queries are made.

Speed: each finger is closed on its own (it can only touch the object), trying several fine
steps at once as long as no point of it moves more than ``_STRIDE_TRAVEL`` (a bound from the link
mesh radii, see ``_speed_bound``), then bisecting a colliding stride down to its first colliding
fine step. Collision checks are exact triangle-mesh queries with zero distance, which PyBullet
answers in microseconds when nothing touches.
"""

from __future__ import annotations

import math
import os
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import pybullet as p
import torch
import trimesh
from scipy.spatial.transform import Rotation

from kinematics import FINGERS, GraspPose, HandKinematics, PowerGrasp
from simulators.grasp.approach import approach_distance
from simulators.grasp.result import Contact, GraspResult
from simulators.objects.catalog import Placement, default_placement
from simulators.objects.resolve import resolve_object
from simulators.quality import METRICS, GraspQuality, evaluate_grasp_quality, object_wrench_space

__all__ = ["PyBulletGraspSimulator"]

# Largest motion (m) of any finger point between two collision checks: below the thickness of
# every phalanx (about 1 cm) and of the objects' walls plus a phalanx, so no collision is skipped.
_STRIDE_TRAVEL = 0.006
# Margin on the speed bound, for the collision margins PyBullet adds around convex shapes.
_SPEED_SAFETY = 1.1


class PyBulletGraspSimulator:
    """Simulated power grasps of the iCub left hand on one static object.

    One grasp runs parameters -> hand pose (``GraspPose``, torch, once) -> PyBullet placement
    (the only matrix-to-quaternion conversion, ``_set_hand``) -> closing (joint angles looked up
    in the synergy table computed once per simulator) -> contacts -> quality.

    Args:
        object: an object name (``simulators.objects.catalog.OBJECT_NAMES`` or ``MESH_OBJECTS``), a mesh file or a mesh.
        metric: ``"simox"``, ``"ferrari-canny"`` or ``"hold-margin"`` (``simulators.quality``).
        placement: where the hand goes (``None``: ``default_placement`` of the object's name).
        dims: number of pose parameters, 2..6 (``kinematics.GraspPose``).
        facet, thumb, reach, lateral, standoff, opposition, dz_range, angle_range, approach, inset: overrides
            of the placement's fields (``None``: keep), see ``simulators.objects.catalog.Placement``.
        step: fine closing step (rad) of each finger's widest-range joint (the authors' 0.01;
            Simox's default is 0.02).
        contact_distance: largest gap (m) counted as a contact at the final pose.
        hand: a ``HandKinematics`` to share between simulators (one is built otherwise).
        hold_settings: the ``simulators.quality.hold_margin.HoldSettings`` of ``"hold-margin"`` (None: defaults).

    Raises:
        ValueError: naming the argument (metric, step, contact_distance, object or a placement field).
    """

    def __init__(self, object: Union[str, os.PathLike, trimesh.Trimesh] = "bottle", metric: str = "simox",
                 placement: Optional[Placement] = None, dims: int = 2, facet: Optional[int] = None,
                 thumb: Optional[int] = None, *, reach: Optional[float] = None, lateral: Optional[float] = None,
                 standoff: Optional[float] = None, opposition: Optional[float] = None,
                 dz_range: Optional[float] = None, angle_range: Optional[float] = None,
                 approach: Optional[str] = None, inset: Optional[float] = None, step: float = 0.01,
                 contact_distance: float = 0.003, hand: Optional[HandKinematics] = None, hold_settings=None) -> None:
        if metric not in METRICS:
            raise ValueError(f"metric must be one of {', '.join(METRICS)}, got {metric!r}")
        if not step > 0:
            raise ValueError(f"step must be positive, got {step!r}")
        if not contact_distance >= 0:
            raise ValueError(f"contact_distance must be non-negative, got {contact_distance!r}")
        if placement is not None and not isinstance(placement, Placement):
            raise ValueError(f"placement must be a simulators.objects.catalog.Placement, got {type(placement).__name__}")
        self.object_name, self.mesh, self.obb = resolve_object(object)
        base = placement if placement is not None else default_placement(self.object_name)
        self.placement: Placement = base.override(facet=facet, thumb=thumb, reach=reach, lateral=lateral,
                                                  standoff=standoff, opposition=opposition, dz_range=dz_range,
                                                  angle_range=angle_range, approach=approach, inset=inset)
        self.metric, self.dims = metric, dims
        self.step, self.contact_distance = float(step), float(contact_distance)
        self.hand = hand if hand is not None else HandKinematics()
        self.synergy = PowerGrasp(self.hand, opposition=self.placement.opposition)
        where = self.placement
        self.pose = GraspPose.from_obb(self.obb, facet=where.facet, thumb=where.thumb, dims=dims,
                                       palm_offset=self.hand.palm_frame, standoff=where.standoff,
                                       dz_range=where.dz_range, angle_range=where.angle_range, reach=where.reach,
                                       lateral=where.lateral, inset=where.inset)
        # The wrench space normaliser is built once per mesh (cached by simulators.quality).
        self.wrench_space = object_wrench_space(self.mesh)
        self._open = self.synergy.preset.numpy().copy()
        self.client = -1
        self.connect()
        # A hand pose is the pose PyBullet takes for the base: its inertial (centre-of-mass) frame,
        # 27.8 mm along the fingers from the URDF base link for the iCub hand. The poses keep that
        # convention because moving the search box's poses by a rounding error already changes
        # every BO answer; link_pose is the one conversion to the FK's frames.
        position, orientation = p.getDynamicsInfo(self.hand_id, -1, physicsClientId=self.client)[3:5]
        inertial = np.eye(4)
        inertial[:3, :3] = Rotation.from_quat(orientation).as_matrix()
        inertial[:3, 3] = position
        self.link_in_base = np.linalg.inv(inertial)
        self._setup_closing()
        self._hold = None
        if metric == "hold-margin":
            from simulators.quality.hold_margin import HoldMarginScorer

            self._hold = HoldMarginScorer(self.hand, self.mesh, hold_settings)

    def link_pose(self, hand_pose) -> np.ndarray:
        """``... x 4 x 4``: the hand's URDF base link (the frame of its FK) at hand pose(s)
        ``hand_pose`` (``... x 4 x 4``, PyBullet's base frame): ``hand_pose · link_in_base``."""
        return np.asarray(hand_pose, dtype=np.float64) @ self.link_in_base

    @property
    def palm_in_base(self) -> torch.Tensor:
        """``4 x 4`` (float64): where the hand's palm frame really is relative to a pose given to
        ``grasp_at`` (``link_in_base · HandKinematics.palm_frame``, as :meth:`link_pose`)."""
        return torch.as_tensor(self.link_in_base) @ self.hand.palm_frame.to(torch.float64)

    @property
    def facet(self) -> int:
        """The OBB facet the palm faces (``placement.facet``)."""
        return self.placement.facet

    @property
    def thumb(self) -> int:
        """The thumb direction on that facet (``placement.thumb``)."""
        return self.placement.thumb

    # -- PyBullet world --------------------------------------------------------------------------
    def connect(self) -> None:
        """(Re)create this simulator's own DIRECT client with the hand and the object in it.

        Called again after a PyBullet error, it rebuilds the world in place: the simulator object
        (and every reference to it) stays valid.
        """
        if self.client >= 0:
            self.close()
        self.client = p.connect(p.DIRECT)
        if self.client < 0:
            raise p.error("could not connect to a PyBullet DIRECT server")
        cid = self.client
        self.hand_id = p.loadURDF(str(self.hand.urdf_path), useFixedBase=True, physicsClientId=cid)
        vertices = np.asarray(self.mesh.vertices, dtype=np.float64).tolist()
        indices = np.asarray(self.mesh.faces, dtype=np.int64).ravel().tolist()
        shape = p.createCollisionShape(p.GEOM_MESH, vertices=vertices, indices=indices,
                                       flags=p.GEOM_FORCE_CONCAVE_TRIMESH, physicsClientId=cid)
        visual = p.createVisualShape(p.GEOM_MESH, vertices=vertices, indices=indices,
                                     rgbaColor=[0.85, 0.65, 0.2, 1.0], physicsClientId=cid)
        self.object_id = p.createMultiBody(0.0, shape, visual, physicsClientId=cid)
        self._link_index = {p.getJointInfo(self.hand_id, j, physicsClientId=cid)[12].decode(): j
                            for j in range(p.getNumJoints(self.hand_id, physicsClientId=cid))}
        self._link_index[self.hand.palm_link] = -1
        self._link_name = {index: name for name, index in self._link_index.items()}

    def close(self) -> None:
        """Disconnect the client (idempotent; safe on a half-built simulator)."""
        if getattr(self, "client", -1) >= 0:
            try:
                p.disconnect(physicsClientId=self.client)
            except Exception:  # noqa: BLE001 - the server is already gone (or, at exit, the module)
                pass
            self.client = -1

    def __del__(self) -> None:
        self.close()

    def _set_hand(self, pose: np.ndarray, joints: np.ndarray) -> None:
        """The PyBullet boundary: base pose ``4 x 4`` -> position and ``[x, y, z, w]`` quaternion.

        PyBullet reads the pose as that of the base's inertial frame (``link_in_base``).
        """
        quaternion = Rotation.from_matrix(pose[:3, :3]).as_quat().tolist()
        p.resetBasePositionAndOrientation(self.hand_id, pose[:3, 3].tolist(), quaternion, physicsClientId=self.client)
        p.resetJointStatesMultiDof(self.hand_id, list(range(len(joints))), [[q] for q in np.asarray(joints).tolist()],
                                   physicsClientId=self.client)

    # -- closing ------------------------------------------------------------------------------------
    def _setup_closing(self) -> None:
        """Per finger: its moving links, closing table, step count and stride.

        Fine step ``k`` of finger ``f`` is closure ``c = min(k Δc_f, 1)`` of that finger alone;
        ``self._closures[f][k]`` is that closure, ``self._table[f][k]`` the synergy's joint angles
        there (``PowerGrasp``, computed once here for every step) and ``self._states[f][k]`` the
        finger's flexion joints as PyBullet takes them.
        """
        joints = self.synergy.finger_joints()
        frames = self.hand(self.synergy.preset.reshape(1, -1))
        delta = self.synergy.closure_step(self.step)
        span = self.synergy.span.tolist()
        # PyBullet numbers a joint's child link like the joint, in the same order as the chain.
        self._finger_joint_indices = [joints[f] for f in FINGERS]
        self._finger_links: List[List[str]] = [[self._link_name[j] for j in joints[f]] for f in FINGERS]
        self._moving_links = [[self._link_index[name] for name in links] for links in self._finger_links]
        self._steps, self._stride, self._closures, self._table, self._states = [], [], [], [], []
        for f, links in enumerate(self._finger_links):
            last = int(math.ceil(1.0 / float(delta[f]) - 1e-9))
            closure = torch.zeros(last + 1, len(FINGERS), dtype=delta.dtype)
            closure[:, f] = torch.clamp(torch.arange(last + 1, dtype=delta.dtype) * delta[f], max=1.0)
            table = self.synergy(closure).numpy()
            speed = _SPEED_SAFETY * self._speed_bound(links, [span[j] for j in joints[FINGERS[f]]], frames)
            self._steps.append(last)
            self._stride.append(max(1, int(_STRIDE_TRAVEL / (speed * float(delta[f])))))
            self._closures.append(closure[:, f].numpy())
            self._table.append(table)
            self._states.append([[[q] for q in row] for row in table[:, self._finger_joint_indices[f]].tolist()])

    def _speed_bound(self, links: Sequence[str], spans: Sequence[float], frames: Dict[str, torch.Tensor]) -> float:
        """``v_f = Σ_j span_j · R_j``: bound on |dp/dc| for points of the finger's moving links.

        ``R_j`` bounds the distance from joint ``j``'s axis to any point distal to it: the largest,
        over the distal links ``L``, of the chain of joint offsets from ``j`` to ``L`` plus ``L``'s
        mesh radius (triangle inequality, valid for every configuration).
        """
        origins = [frames[name][0, :3, 3] for name in links]
        offsets = [float(torch.linalg.norm(origins[i + 1] - origins[i])) for i in range(len(links) - 1)]
        total = 0.0
        for j in range(len(links)):
            reach = max(sum(offsets[j:k]) + self.hand.link_radii[links[k]] for k in range(j, len(links)))
            total += spans[j] * reach
        return total

    def _finger_collides(self, finger: int) -> bool:
        """Exact test: does a moving link of the finger penetrate the object's triangle mesh?"""
        for link in self._moving_links[finger]:
            for point in p.getClosestPoints(self.hand_id, self.object_id, 0.0, linkIndexA=link,
                                            physicsClientId=self.client):
                if point[8] < 0.0:
                    return True
        return False

    def _set_step(self, finger: int, k: int) -> None:
        """Put finger ``finger``'s flexion joints at its fine step ``k`` (``self._states``)."""
        p.resetJointStatesMultiDof(self.hand_id, self._finger_joint_indices[finger], self._states[finger][k],
                                   physicsClientId=self.client)

    def _close_finger(self, finger: int) -> int:
        """Close one finger from open until its first colliding fine step; return its last free step.

        Steps are tried ``stride`` at a time (at most ``_STRIDE_TRAVEL`` of motion, less than any
        link's thickness, so no collision is jumped over) and a colliding stride is bisected down
        to its first colliding fine step, which is undone: the result equals stepping one fine
        step at a time.
        """
        last, stride = self._steps[finger], self._stride[finger]
        free = 0
        while free < last:
            trial = min(free + stride, last)
            self._set_step(finger, trial)
            if not self._finger_collides(finger):
                free = trial
                continue
            colliding = trial
            while colliding - free > 1:
                middle = (free + colliding) // 2
                self._set_step(finger, middle)
                if self._finger_collides(finger):
                    colliding = middle
                else:
                    free = middle
            break
        self._set_step(finger, free)
        return free

    def close_hand(self) -> Tuple[np.ndarray, np.ndarray]:
        """Close every finger (independently: each is checked against the object only).

        Returns:
            ``(closure (4,), joint angles (11,))`` at the final, non-colliding pose.
        """
        closure, joints = np.zeros(len(FINGERS)), self._open.copy()
        for f, indices in enumerate(self._finger_joint_indices):
            steps = self._close_finger(f)
            row = self._table[f][steps]
            closure[f] = self._closures[f][steps]
            joints[indices] = row[indices]
        return closure, joints

    def contacts(self) -> List[Contact]:
        """Closest point pair of every hand link within ``contact_distance`` of the object.

        PyBullet's ``contactNormalOnB`` points from B (the object) to A (the hand), as Simox wants.
        """
        best: Dict[int, Any] = {}
        for point in p.getClosestPoints(self.hand_id, self.object_id, self.contact_distance,
                                        physicsClientId=self.client):
            if point[3] not in best or point[8] < best[point[3]][8]:
                best[point[3]] = point
        return [Contact(self._link_name[link], np.array(pt[6]), np.array(pt[7]), float(pt[8]))
                for link, pt in sorted(best.items())]

    def approach_collides(self) -> bool:
        """Whether the hand, as currently placed, intersects the object."""
        return any(pt[8] < 0.0 for pt in p.getClosestPoints(self.hand_id, self.object_id, 0.0,
                                                              physicsClientId=self.client))

    # -- public API -----------------------------------------------------------------------------------
    def hand_pose(self, params) -> np.ndarray:
        """Hand base pose ``4 x 4`` in the object frame for normalised ``params`` (``dims``,)."""
        return self.pose(torch.as_tensor(params, dtype=torch.float64))[0].numpy()

    def place(self, params) -> np.ndarray:
        """Put the open hand at the pose of ``params``; returns that pose."""
        pose = self.hand_pose(params)
        self._set_hand(pose, self._open)
        return pose

    def _result(self, params: np.ndarray, pose: np.ndarray, joints: np.ndarray, contacts: Tuple[Contact, ...] = (),
                score: Optional[GraspQuality] = None, collided: bool = False) -> GraspResult:
        """The ``GraspResult``; without a ``score`` (no grasp) quality, epsilon and volume are 0."""
        return GraspResult(
            quality=0.0 if score is None else float(score.quality),
            epsilon=0.0 if score is None else float(score.epsilon),
            volume=0.0 if score is None else float(score.volume),
            force_closure=False if score is None else bool(score.force_closure),
            num_contacts=len(contacts), contacts=contacts, joint_angles=joints, hand_pose=pose,
            collided_at_approach=collided, params=params, object_mesh=self.mesh, hold=getattr(score, "hold", None))

    def grasp(self, params) -> GraspResult:
        """Simulate one grasp at normalised pose ``params`` in ``[0, 1]^dims``.

        Returns:
            The ``GraspResult``; ``quality = 0`` on approach collision or < 2 contacts.
        """
        pose = self.place(params)
        params = torch.as_tensor(params, dtype=torch.float64).reshape(-1).numpy().copy()
        return self._grasp_placed(params, pose)

    def grasp_at(self, hand_pose, params=None) -> GraspResult:
        """Simulate one grasp with the open hand's base at ``hand_pose`` (``4 x 4``, object frame).

        For poses the parameters cannot express (a 6-DoF pose error around a 2-D grasp, see
        ``simulators.grasp.physical``); ``params`` (optional) is only recorded in the result.
        """
        pose = np.asarray(hand_pose, dtype=np.float64).reshape(4, 4)
        self._set_hand(pose, self._open)
        params = np.full(self.dims, np.nan) if params is None else np.asarray(params, dtype=np.float64).reshape(-1)
        return self._grasp_placed(params.copy(), pose)

    def approach_pose(self, pose: np.ndarray) -> Optional[np.ndarray]:
        """The guarded approach from ``pose`` (``simulators.grasp.approach``) along the real palm's
        normal: the pose where the open hand touches the object, or None (no touch within the
        travel, or no free pose behind the start). Leaves the open hand at its last check."""
        direction = -(np.asarray(pose)[:3, :3] @ self.palm_in_base.numpy()[:3, :3])[:, 2]

        def moved(s: float) -> np.ndarray:
            out = np.array(pose, dtype=np.float64)
            out[:3, 3] += s * direction
            return out

        def collides(s: float) -> bool:
            self._set_hand(moved(s), self._open)
            return self.approach_collides()

        advance = approach_distance(collides)
        return None if advance is None else moved(advance)

    def _grasp_placed(self, params: np.ndarray, pose: np.ndarray) -> GraspResult:
        """Approach, closing, contacts and quality of the hand already placed at ``pose``."""
        if self.placement.approach == "contact":
            approached = self.approach_pose(pose)
            if approached is None:  # a miss holds nothing; a start it cannot back out of collided
                self._set_hand(pose, self._open)
                return self._result(params, pose, self._open.copy(), collided=self.approach_collides())
            pose = approached
            self._set_hand(pose, self._open)
        if self.approach_collides():
            return self._result(params, pose, self._open.copy(), collided=True)
        _, joints = self.close_hand()
        contacts = tuple(self.contacts())
        if len(contacts) < 2:
            return self._result(params, pose, joints, contacts)
        points = np.array([c.point for c in contacts])
        normals = np.array([c.normal for c in contacts])
        if self._hold is not None:
            score = self._hold([c.link for c in contacts], points, normals, joints, self.link_pose(pose))
        else:
            score = evaluate_grasp_quality(points, normals, self.wrench_space, metric=self.metric)
        return self._result(params, pose, joints, contacts, score)

    def show(self, result: GraspResult) -> None:
        """Put the hand in the final configuration of ``result`` (for rendering or inspection)."""
        self._set_hand(np.asarray(result.hand_pose), np.asarray(result.joint_angles))

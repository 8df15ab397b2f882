"""What one simulated grasp gives: its contacts and its :class:`GraspResult`."""

from __future__ import annotations

from dataclasses import dataclass
from typing import Any, Optional, Tuple

import numpy as np
import trimesh

__all__ = ["Contact", "GraspResult"]


@dataclass(frozen=True)
class Contact:
    """One contact between a hand link and the object, in the object frame.

    Attributes:
        link: hand link name.
        point: ``(3,)`` closest point on the object's surface.
        normal: ``(3,)`` unit normal from the object towards the finger.
        distance: gap (m) between the link and the object (≤ ``contact_distance``).
    """

    link: str
    point: np.ndarray
    normal: np.ndarray
    distance: float


@dataclass(frozen=True)
class GraspResult:
    """Outcome of one simulated grasp.

    Attributes:
        quality: the metric's value, 0 on approach collision or with fewer than 2 contacts.
        epsilon: raw epsilon of the grasp wrench hull (0 when not evaluated).
        volume: raw 6-D hull volume (0 when not evaluated).
        force_closure: whether the contact wrenches reach force closure.
        num_contacts: ``len(contacts)``.
        contacts: the contacts at the final pose.
        joint_angles: ``(11,)`` final joint angles (``HandKinematics.joint_names`` order).
        hand_pose: ``4 x 4`` hand base pose in the object frame, as PyBullet takes it (the base's
            inertial frame; ``PyBulletGraspSimulator.link_pose`` gives the URDF base link's).
        collided_at_approach: the open hand already intersects the object.
        params: the normalised parameters the grasp was made from.
        object_mesh: the grasped object (shared, not copied), so the result alone can be rendered.
        hold: the ``simulators.quality.hold_margin.HoldMargin`` of a ``"hold-margin"`` grasp, else None.
    """

    quality: float
    epsilon: float
    volume: float
    force_closure: bool
    num_contacts: int
    contacts: Tuple[Contact, ...]
    joint_angles: np.ndarray
    hand_pose: np.ndarray
    collided_at_approach: bool
    params: np.ndarray
    object_mesh: Optional[trimesh.Trimesh] = None
    hold: Any = None

"""Offscreen pictures of a grasp: PyBullet's TinyRenderer (CPU, no display) plus contact markers.

Contacts are drawn after rendering, by projecting them with the camera's own view and projection
matrices and painting discs into the image, so no debug items (which need a GUI) are required.
"""

from __future__ import annotations

import os
from typing import Optional, Sequence, Tuple

import numpy as np
import pybullet as p

__all__ = ["camera_for", "render_grasp"]

_CONTACT_COLOUR = np.array([220, 20, 60], dtype=np.uint8)
_NORMAL_COLOUR = np.array([30, 90, 230], dtype=np.uint8)


_FOV_DEG = 40.0
# Elevation of the viewing direction above the plane perpendicular to the approach: enough to see
# the fingers wrap over the object's edge, little enough that the palm does not hide the contacts.
_ELEVATION_DEG = 30.0
# Rough half-thickness (m) of a finger link around its frame origin, for the framing radius.
_LINK_MARGIN = 0.015


def camera_for(result, simulator, distance: Optional[float] = None) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A viewpoint that frames hand and object and shows the contacts: ``(eye, target, up)``.

    The camera looks at the midpoint of the object's box centre and the palm, from the side:
    perpendicular to the approach direction (the facet normal ``n``), on the thumb's side so
    that thumb and fingers are both in view, raised by ``_ELEVATION_DEG`` towards the world's up
    (or towards ``n`` when the hand comes from above, where the side is the fingers' direction).
    Looking along the approach instead puts the palm between camera and contacts.

    Args:
        result: the ``GraspResult`` to show (its hand pose; the simulator must be showing it for
            the hand's link positions, as ``render_grasp`` ensures).
        simulator: the ``PyBulletGraspSimulator`` that produced ``result``.
        distance: camera distance (m); ``None`` fits the bounding sphere of the object and the
            hand's links around the target into the field of view.
    """
    pose = np.asarray(result.hand_pose)
    # The facet normal the hand came along: its palm faces the object, so n = -R a.
    normal = -(pose[:3, :3] @ simulator.hand.approach_direction.detach().numpy())
    palm = (pose @ simulator.palm_in_base.numpy())[:3, 3]
    target = 0.5 * (palm + np.asarray(simulator.obb.center))
    world_up = np.array([0.0, 0.0, 1.0])
    from_above = abs(world_up @ normal) >= 0.9
    if from_above:
        side, lift = pose[:3, 0], normal
    else:
        side = np.cross(world_up, normal)
        side = side if side @ pose[:3, 1] <= 0 else -side  # the thumb lies on hand -y
        lift = world_up
    side = side - (side @ normal) * normal
    side /= np.linalg.norm(side)
    elevation = np.radians(_ELEVATION_DEG)
    direction = np.cos(elevation) * side + np.sin(elevation) * lift
    direction /= np.linalg.norm(direction)
    if distance is None:
        cid = simulator.client
        links = [p.getLinkState(simulator.hand_id, j, physicsClientId=cid)[4]
                 for j in range(p.getNumJoints(simulator.hand_id, physicsClientId=cid))]
        hand_radius = np.linalg.norm(np.array(links + [palm]) - target, axis=1).max() + _LINK_MARGIN
        object_radius = np.linalg.norm(np.asarray(simulator.mesh.vertices) - target, axis=1).max()
        distance = max(hand_radius, object_radius) / np.sin(np.radians(_FOV_DEG / 2))
    eye = target + distance * direction
    up = lift - (lift @ direction) * direction
    return eye, target, up / np.linalg.norm(up)


def _disc(image: np.ndarray, centre: Sequence[float], radius: int, colour: np.ndarray) -> None:
    """Paint a filled disc in place (clipped to the image)."""
    height, width = image.shape[:2]
    u, v = int(round(centre[0])), int(round(centre[1]))
    ys, xs = np.ogrid[max(v - radius, 0):min(v + radius + 1, height), max(u - radius, 0):min(u + radius + 1, width)]
    mask = (xs - u) ** 2 + (ys - v) ** 2 <= radius ** 2
    region = image[max(v - radius, 0):min(v + radius + 1, height), max(u - radius, 0):min(u + radius + 1, width)]
    region[mask] = colour


def _project(points: np.ndarray, view: Sequence[float], projection: Sequence[float], width: int,
             height: int) -> np.ndarray:
    """Pixel coordinates ``k x 2`` of world points ``k x 3`` (OpenGL column-major matrices)."""
    view_m = np.asarray(view).reshape(4, 4).T
    proj_m = np.asarray(projection).reshape(4, 4).T
    homogeneous = np.c_[points, np.ones(len(points))] @ (proj_m @ view_m).T
    ndc = homogeneous[:, :3] / homogeneous[:, 3:4]
    return np.c_[(ndc[:, 0] + 1.0) * 0.5 * width, (1.0 - ndc[:, 1]) * 0.5 * height]


def render_grasp(result, path: os.PathLike, simulator=None, width: int = 480, height: int = 480,
                 distance: Optional[float] = None, camera: Optional[Tuple[np.ndarray, np.ndarray, np.ndarray]] = None) -> str:
    """Write a PNG of the hand in ``result``'s final configuration on its object.

    Contacts are red discs with a short blue tick along their normal (object -> finger).

    Args:
        result: a ``GraspResult``.
        path: output PNG file.
        simulator: the ``PyBulletGraspSimulator`` that produced ``result`` (reused); ``None``
            builds a throw-away one on ``result.object_mesh`` (the pose and joints are in the result).
        width, height: image size in pixels.
        distance: camera distance (m) from the grasp (``None``: fit hand and object, see ``camera_for``).
        camera: optional ``(eye, target, up)`` overriding ``camera_for``.

    Returns:
        The path written.
    """
    import matplotlib.image

    if simulator is None:
        if result.object_mesh is None:
            raise ValueError("result has no object_mesh: pass the simulator that produced it")
        from .pybullet_sim import PyBulletGraspSimulator

        # Ferrari-Canny needs no object wrench space, so the throw-away simulator builds quickly.
        owned = PyBulletGraspSimulator(result.object_mesh, metric="ferrari-canny")
        try:
            return render_grasp(result, path, owned, width, height, distance, camera)
        finally:
            owned.close()
    simulator.show(result)
    eye, target, up = camera if camera is not None else camera_for(result, simulator, distance)
    cid = simulator.client
    view = p.computeViewMatrix(eye.tolist(), target.tolist(), up.tolist(), physicsClientId=cid)
    projection = p.computeProjectionMatrixFOV(_FOV_DEG, width / height, 0.01, 2.0, physicsClientId=cid)
    _, _, rgba, _, _ = p.getCameraImage(width, height, view, projection, renderer=p.ER_TINY_RENDERER,
                                        lightDirection=(eye - target).tolist(), shadow=0, physicsClientId=cid)
    image = np.ascontiguousarray(np.asarray(rgba, dtype=np.uint8).reshape(height, width, 4)[:, :, :3])
    if result.contacts:
        points = np.array([c.point for c in result.contacts])
        normals = np.array([c.normal for c in result.contacts])
        ticks = np.linspace(0.0, 0.015, 8)
        for start, normal in zip(points, normals):
            for pixel in _project(start + ticks[:, None] * normal, view, projection, width, height):
                _disc(image, pixel, 1, _NORMAL_COLOUR)
        for pixel in _project(points, view, projection, width, height):
            _disc(image, pixel, 4, _CONTACT_COLOUR)
    path = os.fspath(path)
    matplotlib.image.imsave(path, image)
    return path

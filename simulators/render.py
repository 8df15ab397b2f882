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


def camera_for(result, simulator, distance: float = 0.32) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """A viewpoint that shows palm, fingers and object: ``(eye, target, up)``.

    Looks at the palm from the side the thumb is on, raised towards the facet normal and turned
    a little towards the fingers, so that neither the object nor the palm hides the contacts:
    ``eye = target + distance · unit(0.9 n − 0.8 y_hand + 0.5 x_hand)``.
    """
    pose = np.asarray(result.hand_pose)
    palm = pose @ simulator.hand.palm_frame.numpy()
    normal = simulator.pose.normal.numpy()
    target = palm[:3, 3] - 0.03 * normal
    direction = 0.9 * normal - 0.8 * pose[:3, 1] + 0.5 * pose[:3, 0]
    eye = target + distance * direction / np.linalg.norm(direction)
    up = pose[:3, 0] - (pose[:3, 0] @ direction) * direction / (direction @ direction)
    return eye, target, up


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


def render_grasp(simulator, result, path: os.PathLike, width: int = 480, height: int = 480,
                 distance: float = 0.32, camera: Optional[Tuple[np.ndarray, np.ndarray, np.ndarray]] = None) -> str:
    """Write a PNG of the hand in ``result``'s final configuration on ``simulator``'s object.

    Contacts are red discs with a short blue tick along their normal (object -> finger).

    Args:
        simulator: the ``PyBulletGraspSimulator`` that produced ``result``.
        result: a ``GraspResult``.
        path: output PNG file.
        width, height: image size in pixels.
        distance: camera distance (m) from the grasp.
        camera: optional ``(eye, target, up)`` overriding ``camera_for``.

    Returns:
        The path written.
    """
    import matplotlib

    matplotlib.use("Agg", force=False)
    import matplotlib.image

    simulator.show(result)
    eye, target, up = camera if camera is not None else camera_for(result, simulator, distance)
    cid = simulator.client
    view = p.computeViewMatrix(eye.tolist(), target.tolist(), up.tolist(), physicsClientId=cid)
    projection = p.computeProjectionMatrixFOV(40.0, width / height, 0.01, 2.0, physicsClientId=cid)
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

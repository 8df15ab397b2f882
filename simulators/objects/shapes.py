"""Graspable objects: procedural stand-ins for the paper's four and mesh loading (the PCA box: ``bounding_box``).

Each procedural object is ONE watertight, consistently wound triangle mesh, built without a
boolean engine (none ships with trimesh's dependencies here): bodies of revolution from a
closed profile, the mug's handle swept from one wall patch to another and stitched into the
holes left by removing those patches, the drill an extruded side silhouette.  Sizes follow the
YCB meshes (REFERENCE section 7), in metres, z up, base on z = 0 for the revolved objects.
"""

from __future__ import annotations

import os
from typing import Dict, List, Sequence, Tuple

import numpy as np
import trimesh

from simulators.objects.catalog import OBJECT_NAMES

__all__ = ["OBJECT_NAMES", "make_object", "load_mesh"]

# Angular resolution of revolved objects: fine enough that the facetted wall is within
# 0.2 % of the circle, coarse enough to keep PyBullet's triangle-mesh queries fast.
_SECTIONS = 48


def _revolve(profile: Sequence[Tuple[float, float]], sections: int = _SECTIONS):
    """Revolves an (r, z) profile whose first and last points lie on the axis (r = 0).

    Returns:
        vertices (V x 3), a dict {(profile index, section): cell's two triangles as rows of
        ``faces``}, faces (F x 3), and ``index(i, j)`` -> vertex id of profile point i at
        section j (sections wrap around).
    """
    profile = np.asarray(profile, dtype=np.float64)
    if profile[0, 0] != 0 or profile[-1, 0] != 0 or np.any(profile[1:-1, 0] <= 0):
        raise ValueError("profile must start and end on the axis and stay off it in between")
    theta = 2.0 * np.pi * np.arange(sections) / sections
    rings = profile[1:-1]
    ring_vertices = np.stack(
        [rings[:, :1] * np.cos(theta), rings[:, :1] * np.sin(theta), np.repeat(rings[:, 1:], sections, 1)], axis=2
    ).reshape(-1, 3)
    bottom, top = len(ring_vertices), len(ring_vertices) + 1
    vertices = np.vstack([ring_vertices, [[0, 0, profile[0, 1]], [0, 0, profile[-1, 1]]]])

    def index(i: int, j: int) -> int:
        return (i - 1) * sections + j % sections

    faces: List[List[int]] = []
    cells: Dict[Tuple[int, int], Tuple[int, int]] = {}
    last = len(profile) - 2
    for j in range(sections):
        faces.append([bottom, index(1, j + 1), index(1, j)])
        faces.append([top, index(last, j), index(last, j + 1)])
    for i in range(1, last):
        for j in range(sections):
            a, b, c, d = index(i, j), index(i, j + 1), index(i + 1, j + 1), index(i + 1, j)
            cells[(i, j % sections)] = (len(faces), len(faces) + 1)
            faces += [[a, b, c], [a, c, d]]
    return vertices, cells, np.asarray(faces), index


def _finish(vertices: np.ndarray, faces: np.ndarray) -> trimesh.Trimesh:
    """Makes the mesh's winding consistent and outward, then checks it is a proper solid."""
    return _solidify(trimesh.Trimesh(vertices, faces, process=True), "procedural mesh")


def _bottle() -> trimesh.Trimesh:
    """Mustard-bottle-like: elliptic body 0.090 x 0.066, shoulder, round neck and cap, 0.191 tall."""
    profile = [
        (0.0, 0.0), (0.028, 0.0), (0.033, 0.005), (0.033, 0.125), (0.031, 0.138), (0.025, 0.149),
        (0.017, 0.156), (0.013, 0.160), (0.013, 0.168), (0.015, 0.168), (0.015, 0.186), (0.010, 0.191),
        (0.0, 0.191),
    ]
    vertices, _, faces, _ = _revolve(profile)
    # Widen x only on the body and fade to round at the neck, so the cap stays circular.
    stretch = 1.0 + (0.090 / 0.066 - 1.0) * np.interp(vertices[:, 2], [0.125, 0.158], [1.0, 0.0])
    vertices[:, 0] *= stretch
    return _finish(vertices, faces)


def _glass() -> trimesh.Trimesh:
    """Tumbler: hollow truncated cone, radius 0.031 at the base to 0.040 at the rim, 0.12 tall."""
    height, wall, base = 0.12, 0.003, 0.01

    def outer(z: float) -> float:
        return 0.031 + (0.040 - 0.031) * z / height

    profile = [
        (0.0, 0.0), (0.029, 0.0), (outer(0.002), 0.002), (outer(height), height),
        (outer(height) - wall, height), (outer(base) - wall, base), (0.0, base),
    ]
    vertices, _, faces, _ = _revolve(profile)
    return _finish(vertices, faces)


def _mug() -> trimesh.Trimesh:
    """Mug: cylindrical cup, outer radius 0.0465, 0.081 tall, C-shaped handle on +x.

    The outer wall is a regular (z, theta) grid; two 2 x 2 cell patches around theta = 0 are
    removed and a square-section tube swept along a half-ellipse joins their boundary loops,
    so the result is a single closed surface.
    """
    radius, height, wall, base, n_cells = 0.0465, 0.081, 0.004, 0.006, 11
    wall_z = np.linspace(0.004, height, n_cells + 1)
    profile = [(0.0, 0.0), (radius - 0.004, 0.0)] + [(radius, z) for z in wall_z]
    profile += [(radius - wall, height), (radius - wall, base), (0.0, base)]
    vertices, cells, faces, index = _revolve(profile)
    upper, lower = 2 + 9, 2 + 3  # profile indices of the patch centre rings (wall rows 9 and 3)
    removed = [f for i in (upper - 1, upper, lower - 1, lower) for j in (-1, 0) for f in cells[(i, j % _SECTIONS)]]
    # The patch boundary, walked once: (ring offset from the centre ring, section).
    loop = [(-1, -1), (-1, 0), (-1, 1), (0, 1), (1, 1), (1, 0), (1, -1), (0, -1)]
    a = np.array([radius * np.sin(2 * np.pi * j / _SECTIONS) for _, j in loop])  # across the handle (y)
    b = np.array([wall_z[9 + di] - wall_z[9] for di, _ in loop])  # along the path normal
    z_mid, half_z = 0.5 * (wall_z[9] + wall_z[3]), 0.5 * (wall_z[9] - wall_z[3])
    reach = 0.024 - b.max()  # the handle's outer side ends 0.024 beyond the wall, as YCB's
    num_rings = 16
    rings = [[index(upper + di, j) for di, j in loop]]
    new_vertices = []
    for k in range(1, num_rings):
        phi = 0.5 * np.pi - np.pi * k / num_rings
        normal = np.array([half_z * np.cos(phi), reach * np.sin(phi)])
        normal /= np.linalg.norm(normal)
        x = radius + reach * np.cos(phi) + b * normal[0]
        z = z_mid + half_z * np.sin(phi) + b * normal[1]
        start = len(vertices) + sum(len(r) for r in new_vertices)
        new_vertices.append(np.stack([x, a, z], axis=1))
        rings.append(list(range(start, start + len(loop))))
    # At the lower end the path normal points down, so offset b lands on ring lower - b.
    rings.append([index(lower - di, j) for di, j in loop])
    tube = []
    for r0, r1 in zip(rings[:-1], rings[1:]):
        for m in range(len(loop)):
            n = (m + 1) % len(loop)
            tube += [[r0[m], r0[n], r1[n]], [r0[m], r1[n], r1[m]]]
    faces = np.vstack([np.delete(faces, removed, axis=0), tube])
    return _finish(np.vstack([vertices] + new_vertices), faces)


def _cross2(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """z component of the cross product of 2-D vectors (..., 2)."""
    return a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]


def _ear_clip(polygon: np.ndarray) -> np.ndarray:
    """Triangulates a simple counter-clockwise polygon (n x 2) by ear clipping -> (n - 2) x 3."""
    remaining = list(range(len(polygon)))
    triangles = []
    # Corners of (nearly) collinear subdivision points must not count as ears: rounding makes
    # their cross product a tiny positive number and the "ear" a zero-area sliver.
    flat = 1e-9 * np.ptp(polygon, axis=0).max() ** 2
    while len(remaining) > 3:
        for k in range(len(remaining)):
            i, j, l = remaining[k - 1], remaining[k], remaining[(k + 1) % len(remaining)]
            p, q, r = polygon[i], polygon[j], polygon[l]
            if _cross2(q - p, r - q) <= flat:  # reflex or flat corner: not an ear
                continue
            others = polygon[[m for m in remaining if m not in (i, j, l)]]
            inside = (_cross2(q - p, others - p) >= 0) & (_cross2(r - q, others - q) >= 0) & (_cross2(p - r, others - r) >= 0)
            if not inside.any():
                triangles.append([i, j, l])
                remaining.pop(k)
                break
        else:
            raise ValueError("polygon is not simple and counter-clockwise")
    triangles.append(remaining)
    return np.asarray(triangles)


def _subdivide(polygon: np.ndarray, step: float) -> np.ndarray:
    """Splits a closed polygon's edges into pieces <= ``step`` long.

    Evenly spread vertices make the PCA of the vertices follow the silhouette instead of its
    few corners (a bare 18-corner outline tilts the drill's box by 37 degrees).
    """
    pieces = []
    for p, q in zip(polygon, np.roll(polygon, -1, axis=0)):
        count = max(1, int(np.ceil(np.linalg.norm(q - p) / step)))
        pieces.append(p + (q - p) * (np.arange(count) / count)[:, None])
    return np.vstack(pieces)


def _drill() -> trimesh.Trimesh:
    """Power-drill-like slab: barrel with chuck on top, handle, battery block; 0.057 thick.

    The side silhouette (x forward, y up) is extruded along z, which gives one watertight
    solid without booleans; the real drill's rounded sections matter little to a power grasp.
    """
    outline = np.array([
        (0.010, 0.000), (0.120, 0.000), (0.120, 0.045), (0.085, 0.045), (0.095, 0.128), (0.150, 0.128),
        (0.150, 0.143), (0.184, 0.143), (0.184, 0.173), (0.150, 0.173), (0.150, 0.188), (0.010, 0.188),
        (0.000, 0.178), (0.000, 0.138), (0.010, 0.128), (0.050, 0.128), (0.040, 0.045), (0.010, 0.045),
    ])
    outline = _subdivide(outline, 0.005)
    cap = _ear_clip(outline)
    n, half = len(outline), 0.0285
    vertices = np.vstack([np.c_[outline, np.full(n, -half)], np.c_[outline, np.full(n, half)]])
    side = [[i, (i + 1) % n, (i + 1) % n + n] for i in range(n)] + [[i, (i + 1) % n + n, i + n] for i in range(n)]
    faces = np.vstack([cap[:, ::-1], cap + n, side])
    return _finish(vertices, faces)


_BUILDERS = {"bottle": _bottle, "mug": _mug, "glass": _glass, "drill": _drill}


def make_object(name: str) -> trimesh.Trimesh:
    """Builds one of the procedural objects.

    Args:
        name: One of :data:`OBJECT_NAMES`.

    Returns:
        A new watertight ``trimesh.Trimesh`` (metres, outward normals).

    Raises:
        ValueError: Unknown name.
    """
    if name not in _BUILDERS:
        raise ValueError(f"unknown object {name!r}; expected one of {OBJECT_NAMES}")
    return _BUILDERS[name]()


def _solidify(mesh: trimesh.Trimesh, what: str) -> trimesh.Trimesh:
    """Checks the mesh is a non-degenerate closed surface, orients it outward, checks volume.

    Raises:
        ValueError: Empty, fewer than 4 vertices, flat, not watertight, or zero volume.
    """
    if len(mesh.faces) == 0:
        raise ValueError(f"{what} is empty (no faces)")
    if len(mesh.vertices) < 4:
        raise ValueError(f"{what} is degenerate: {len(mesh.vertices)} vertices, a solid needs at least 4")
    centred = mesh.vertices - mesh.vertices.mean(axis=0)
    singular = np.linalg.svd(centred, compute_uv=False)
    if singular[-1] <= 1e-9 * singular[0]:
        raise ValueError(f"{what} is flat (its vertices span fewer than 3 dimensions)")
    if not mesh.is_watertight:
        raise ValueError(f"{what} is not watertight (open boundary or non-manifold edges)")
    mesh.fix_normals()  # files often carry inverted or mixed windings; a closed surface can be repaired
    if not mesh.is_winding_consistent or not mesh.volume > 0:
        raise ValueError(f"{what} has zero volume or a winding that cannot be made consistent")
    return mesh


def load_mesh(path: str, scale: float = 1.0) -> trimesh.Trimesh:
    """Loads a user's OBJ/STL/PLY (any format trimesh reads) as one watertight solid.

    Args:
        path: File path.
        scale: Factor > 0 applied to the coordinates (e.g. 0.001 for millimetres).

    Returns:
        The mesh, duplicate vertices merged and normals made outward.

    Raises:
        FileNotFoundError: The file does not exist.
        ValueError: scale <= 0, an unreadable file, or an empty, degenerate, flat or
            non-watertight mesh.
    """
    if not (np.isfinite(scale) and scale > 0):
        raise ValueError(f"scale must be a positive finite number, got {scale}")
    path = os.fspath(path)
    if not os.path.isfile(path):
        raise FileNotFoundError(f"mesh file not found: {path}")
    try:
        mesh = trimesh.load(path, force="mesh", process=True)
    except Exception as error:  # trimesh raises many types for unreadable files
        raise ValueError(f"could not read a mesh from {path}: {error}") from error
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise ValueError(f"mesh {path} is empty (no faces)")
    mesh.apply_scale(scale)
    return _solidify(mesh, f"mesh {path}")

"""The grasped object as a dynamic body: its convex parts (V-HACD, cached on disk) and its mass.

PyBullet collides a moving body only through convex shapes, so a concave mesh (the glass, the
mug) is split into convex parts by PyBullet's built-in V-HACD once per mesh; the OBJ file it
writes (one ``o`` group per part) is loaded as a compound of convex hulls. The mass and the
inertia come from the closed mesh itself (trimesh), not from the parts, which overlap.
"""

from __future__ import annotations

import contextlib
import hashlib
import os
import sys
import tempfile
from pathlib import Path
from typing import Optional, Tuple

import numpy as np
import pybullet as p
import trimesh

__all__ = ["VHACD_CACHE_ENV", "VHACD_RESOLUTION", "convex_decomposition", "mass_properties", "vhacd_cache_dir"]

#: Environment variable naming the folder of the cached decompositions.
VHACD_CACHE_ENV = "UBOTORCH_VHACD_CACHE"
#: V-HACD's voxel resolution: the parts stand at most about 2.5 mm proud of the procedural
#: meshes (the glass; 1.7 mm for the bottle) and the glass takes 0.7 s; 10^6 voxels would
#: halve that margin at 20 times the time.
VHACD_RESOLUTION = 100000


def vhacd_cache_dir(cache_dir: Optional[os.PathLike] = None) -> Path:
    """``cache_dir``, else ``$UBOTORCH_VHACD_CACHE``, else ``$XDG_CACHE_HOME`` (``~/.cache``)``/ubotorch/vhacd``."""
    if cache_dir is not None:
        return Path(cache_dir)
    if os.environ.get(VHACD_CACHE_ENV):
        return Path(os.environ[VHACD_CACHE_ENV])
    return Path(os.environ.get("XDG_CACHE_HOME") or Path.home() / ".cache") / "ubotorch" / "vhacd"


@contextlib.contextmanager
def _quiet_stdout():
    """Silence the C library's stdout for a while (V-HACD prints its progress bars there)."""
    try:
        sys.stdout.flush()
        saved = os.dup(1)
    except (OSError, ValueError, AttributeError):  # no file descriptor 1 to silence
        yield
        return
    try:
        with open(os.devnull, "w") as null:
            os.dup2(null.fileno(), 1)
            yield
    finally:
        os.dup2(saved, 1)
        os.close(saved)


def convex_decomposition(mesh: trimesh.Trimesh, cache_dir: Optional[os.PathLike] = None) -> Path:
    """The V-HACD decomposition of ``mesh``: an OBJ file of convex parts, computed once per mesh.

    The file is ``<cache>/<sha1 of the vertices, faces and resolution>.obj`` in
    :func:`vhacd_cache_dir`, written atomically (a concurrent or killed writer never leaves half a
    file there).

    Raises:
        ValueError: the decomposition failed or gave no part (a broken mesh).
    """
    vertices = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    faces = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    key = hashlib.sha1(vertices.tobytes() + faces.tobytes() + str(VHACD_RESOLUTION).encode()).hexdigest()[:16]
    folder = vhacd_cache_dir(cache_dir)
    target = folder / f"{key}.obj"
    if target.exists():
        return target
    folder.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=folder) as scratch:
        source, out = Path(scratch) / "mesh.obj", Path(scratch) / "parts.obj"
        trimesh.Trimesh(vertices, faces, process=False).export(source)
        try:
            with _quiet_stdout():
                p.vhacd(str(source), str(out), str(Path(scratch) / "vhacd.log"), resolution=VHACD_RESOLUTION)
        except p.error as error:
            raise ValueError(f"object mesh: the V-HACD convex decomposition failed: {error}") from None
        text = out.read_text() if out.exists() else ""
        if not any(line.startswith("v ") for line in text.splitlines()):
            raise ValueError("object mesh: the V-HACD convex decomposition gave no convex part (a broken mesh?)")
        os.replace(out, target)
    return target


def mass_properties(mesh: trimesh.Trimesh, density: float) -> Tuple[float, np.ndarray, np.ndarray, np.ndarray]:
    """``(mass kg, centre of mass (3,) m, principal moments (3,) kg m², principal axes 3 x 3)``.

    ``m = ρ V``; the inertia tensor about the centre of mass is ``R diag(moments) Rᵀ`` with the
    axes ``R`` (columns, a rotation) in the mesh frame.

    Raises:
        ValueError: the mesh does not enclose a volume (not watertight, or inward normals).
    """
    if not mesh.is_watertight or not mesh.volume > 0:
        raise ValueError(f"object mesh must enclose a volume for its mass (watertight: {mesh.is_watertight}, "
                         f"volume: {float(mesh.volume):.3g} m^3)")
    props = trimesh.triangles.mass_properties(mesh.triangles, density=float(density))
    moments, axes = np.linalg.eigh(np.asarray(props["inertia"], dtype=np.float64))
    if np.linalg.det(axes) < 0:
        axes[:, 0] = -axes[:, 0]  # a rotation, not a reflection
    return float(props["mass"]), np.asarray(props["center_mass"], dtype=np.float64), moments, axes

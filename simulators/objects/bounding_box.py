"""The PCA-oriented bounding box of an object's mesh and its six facets (the grasp parameters' frame).

``OrientedBoundingBox.from_mesh`` takes the box's axes from the principal components of the
mesh's surface; a ``Facet`` is one face of it, the frame a grasp pose is given in
(``kinematics.pose``, ``simulators.objects.catalog.Placement.facet``).
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Sequence, Tuple

import numpy as np
import trimesh

__all__ = ["Facet", "OrientedBoundingBox"]


def _freeze(instance: object, names: Sequence[str]) -> None:
    """Stores read-only float64 copies of array fields, so a shared box cannot be edited."""
    for name in names:
        array = np.array(getattr(instance, name), dtype=np.float64)
        array.setflags(write=False)
        object.__setattr__(instance, name, array)


@dataclass(frozen=True, eq=False)  # array fields: identity, not elementwise, equality
class Facet:
    """One face of an oriented bounding box.

    Attributes:
        center: 3, centre of the face.
        normal: 3, outward unit normal.
        u_axis: 3, unit in-plane axis (the larger remaining box axis).
        v_axis: 3, unit in-plane axis with ``u x v = normal``.
        half_u: Half extent along ``u_axis``.
        half_v: Half extent along ``v_axis``.
    """

    center: np.ndarray
    normal: np.ndarray
    u_axis: np.ndarray
    v_axis: np.ndarray
    half_u: float
    half_v: float

    def __post_init__(self) -> None:
        _freeze(self, ("center", "normal", "u_axis", "v_axis"))


@dataclass(frozen=True, eq=False)  # array fields: identity, not elementwise, equality
class OrientedBoundingBox:
    """Oriented bounding box from PCA of the mesh vertices (as Simox places the hand).

    Axes are the covariance eigenvectors, reordered by box extent (axis 0 the longest);
    where eigenvalues tie (a body of revolution), the tied eigenspace is spanned by the
    projections of the world axes so the box does not spin with rounding noise.  Signs: axes 0
    and 1 have their largest-magnitude component positive, axis 2 = axis 0 x axis 1.

    Attributes:
        center: 3, box centre (midpoint of the extreme projections, not the vertex mean).
        axes: 3 x 3, columns are the unit box axes, right-handed.
        half_extents: 3, half sizes along the axes, descending.

    Simox's torque reference and length (vertex mean, largest axis-aligned extent) belong to the
    quality metric: ``simulators.quality.wrench_space.ObjectWrenchSpace``.
    """

    center: np.ndarray
    axes: np.ndarray
    half_extents: np.ndarray

    def __post_init__(self) -> None:
        _freeze(self, ("center", "axes", "half_extents"))

    @classmethod
    def from_mesh(cls, mesh: trimesh.Trimesh) -> "OrientedBoundingBox":
        """Builds the PCA box of ``mesh.vertices`` (N x 3)."""
        return cls.from_points(np.asarray(mesh.vertices, dtype=np.float64))

    @classmethod
    def from_points(cls, points: np.ndarray) -> "OrientedBoundingBox":
        """Builds the PCA box of an N x 3 point set (N >= 4, spanning 3-D)."""
        points = np.asarray(points, dtype=np.float64)
        if points.ndim != 2 or points.shape[1] != 3 or len(points) < 4:
            raise ValueError(f"points must have shape N x 3 with N >= 4, got {points.shape}")
        mean = points.mean(axis=0)
        values, vectors = np.linalg.eigh(np.cov((points - mean).T))
        vectors = _untie(values, vectors)
        half = 0.5 * np.ptp((points - mean) @ vectors, axis=0)
        vectors = vectors[:, np.argsort(-half, kind="stable")]
        for k in (0, 1):
            if vectors[np.argmax(np.abs(vectors[:, k])), k] < 0:
                vectors[:, k] = -vectors[:, k]
        vectors[:, 2] = np.cross(vectors[:, 0], vectors[:, 1])
        local = (points - mean) @ vectors
        low, high = local.min(axis=0), local.max(axis=0)
        center = mean + vectors @ (0.5 * (low + high))
        return cls(center, vectors, 0.5 * (high - low))

    def facet(self, i: int) -> Facet:
        """Facet ``i`` in the order +axis0, -axis0, +axis1, -axis1, +axis2, -axis2.

        ``u`` is the remaining axis of lower index (positive sign), ``v`` the other, signed so
        ``(u, v, normal)`` is right-handed; ``center = c + sign * h_k * axis_k``.
        """
        if isinstance(i, bool) or int(i) != i or not 0 <= i < 6:
            raise ValueError(f"facet index must be an integer in 0..5, got {i}")
        k, sign = divmod(int(i), 2)
        sign = 1.0 - 2.0 * sign
        normal = sign * self.axes[:, k]
        iu, iv = [m for m in range(3) if m != k]
        u = self.axes[:, iu]
        v = self.axes[:, iv]
        if np.dot(np.cross(u, v), normal) < 0:
            v = -v
        center = self.center + sign * self.half_extents[k] * self.axes[:, k]
        return Facet(center, normal, u, v, float(self.half_extents[iu]), float(self.half_extents[iv]))

    @property
    def facets(self) -> Tuple[Facet, ...]:
        """All six facets, in :meth:`facet` order."""
        return tuple(self.facet(i) for i in range(6))

    def contains(self, points: np.ndarray, tol: float = 1e-9) -> np.ndarray:
        """N boolean mask of points within the box (``|R^T (p - c)| <= h + tol``)."""
        local = (np.asarray(points, dtype=np.float64) - self.center) @ self.axes
        return np.all(np.abs(local) <= self.half_extents + tol, axis=1)


def _untie(values: np.ndarray, vectors: np.ndarray, rel_tol: float = 1e-6) -> np.ndarray:
    """Replaces bases of (nearly) equal-eigenvalue eigenspaces by projected world axes."""
    vectors = vectors.copy()
    scale = max(values.max(), 1e-300)
    start = 0
    while start < 3:
        stop = start + 1
        while stop < 3 and values[stop] - values[start] <= rel_tol * scale:
            stop += 1
        if stop - start > 1:
            block = vectors[:, start:stop]
            projected = block @ block.T  # projections of the world axes onto the eigenspace
            order = np.argsort(-np.linalg.norm(projected, axis=0), kind="stable")[: stop - start]
            basis, _ = np.linalg.qr(projected[:, np.sort(order)])
            vectors[:, start:stop] = basis
        start = stop
    return vectors

"""Wrench-space grasp quality: Ferrari-Canny epsilon, hull volume and Simox's normalised variant.

Conventions (as Simox): contact normals point from the object TOWARDS the finger, so each
finger pushes along the inward normal ``-n``.  A contact's friction cone is approximated by
``num_edges`` unit forces ``f_e = (-n + mu (cos a_e t1 + sin a_e t2)) / sqrt(1 + mu^2)``, and
each edge gives the 6-D wrench ``w = (f, torque_scale * (p - center) x f)``.  All hulls are
computed with qhull through :class:`scipy.spatial.ConvexHull`.

Two metrics are provided (REFERENCE section 5):

* ``"ferrari-canny"``: the standard epsilon metric (GraspIt!, Dex-Net), the smallest distance
  from the ORIGIN to a facet of the hull, 0 without force closure; torque scaled by
  ``1 / max |v - com|``.
* ``"simox"``: what Simox computes and the paper reports: a 45 degree cone whatever ``mu``,
  contact points relative to the vertex mean, torque scaled by ``2 / L`` (``L`` the largest
  axis-aligned extent), option ``QJ``, epsilon measured from the hull's vertex centroid (and 0
  unless the origin is inside), normalised by the same quantity of the object wrench space
  (OWS) built from 300 random faces.
"""

from __future__ import annotations

import hashlib
from importlib import import_module
from dataclasses import dataclass
from typing import Any, Dict, Optional, Tuple

import numpy as np
from scipy.spatial import ConvexHull, QhullError

__all__ = ["GraspQuality", "ObjectWrenchSpace", "contact_wrenches", "ferrari_canny", "grasp_volume",
           "simox_quality", "object_wrench_space", "evaluate_grasp_quality", "METRICS"]

METRICS = ("simox", "ferrari-canny", "hold-margin")

# Simox's cone has its rim radius equal to its height: a 45 degree half-angle, i.e. mu = 1.
_SIMOX_CONE_MU = 1.0
# Relative singular-value threshold below which a wrench set is treated as lower-dimensional:
# qhull would either fail or joggle such a set into a sliver of meaningless volume.
_RANK_TOL = 1e-9
# Relative tolerance on facet offsets for "origin strictly inside the hull".
_INSIDE_TOL = 1e-10


@dataclass(frozen=True)
class GraspQuality:
    """Result of :func:`evaluate_grasp_quality`.

    Attributes:
        quality: The metric's headline value: normalised epsilon ``eps / eps_OWS`` for
            ``"simox"``, the epsilon itself for ``"ferrari-canny"``; 0 without force closure.
        epsilon: Raw (unnormalised) epsilon of the grasp wrench hull.
        volume: Raw 6-D volume of the grasp wrench hull (0 if degenerate).
        force_closure: Whether the origin lies strictly inside the grasp wrench hull.
        volume_ratio: ``volume / volume_OWS`` for ``"simox"``; NaN for the others.
        hold: ``"hold-margin"``: its ``HoldMargin`` (then quality = epsilon = α, force_closure = α > 0).
    """

    quality: float
    epsilon: float
    volume: float
    force_closure: bool
    volume_ratio: float = float("nan")
    hold: Any = None


def _as_array(value: Any, name: str, shape: Tuple[Optional[int], ...]) -> np.ndarray:
    """Converts NumPy/torch/sequence input to a finite float64 array of the given shape."""
    if hasattr(value, "detach"):  # torch tensor, possibly on GPU or requiring grad
        value = value.detach().cpu().numpy()
    try:
        array = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as error:
        raise ValueError(f"{name} must be numeric, got {type(value).__name__}") from error
    if array.ndim != len(shape) or any(s is not None and s != a for s, a in zip(shape, array.shape)):
        expected = " x ".join("k" if s is None else str(s) for s in shape)
        raise ValueError(f"{name} must have shape {expected}, got {tuple(array.shape)}")
    if not np.all(np.isfinite(array)):
        raise ValueError(f"{name} contains NaN or infinite values")
    return array


def _check_scalars(torque_scale: float, mu: float, num_edges: int) -> None:
    """Raises ValueError for a non-positive torque scale, negative mu or too few cone edges."""
    if not (np.isfinite(torque_scale) and torque_scale > 0):
        raise ValueError(f"torque_scale must be a positive finite number, got {torque_scale}")
    if not (np.isfinite(mu) and mu >= 0):
        raise ValueError(f"mu must be a finite number >= 0, got {mu}")
    if isinstance(num_edges, bool) or int(num_edges) != num_edges or num_edges < 3:
        raise ValueError(f"num_edges must be an integer >= 3, got {num_edges}")


def _unit_normals(normals: np.ndarray) -> np.ndarray:
    """Normalises k x 3 normals, rejecting zero-length ones (no direction to push along)."""
    lengths = np.linalg.norm(normals, axis=1)
    if np.any(lengths < 1e-12):
        raise ValueError("normals must be non-zero vectors")
    return normals / lengths[:, None]


def _default_tangents(inward: np.ndarray) -> np.ndarray:
    """Unprojected first tangent per contact: world x, or world y when ``d`` is nearly along x.

    Deterministic so equal inputs give equal cones; it is not rotation-equivariant (no smooth
    tangent field on the sphere is), hence the optional ``tangents`` argument elsewhere.
    """
    helper = np.zeros_like(inward)
    use_y = np.abs(inward[:, 0]) >= 0.9
    helper[~use_y, 0] = 1.0
    helper[use_y, 1] = 1.0
    return helper


def contact_wrenches(points: Any, normals: Any, center: Any, torque_scale: float, mu: float = 0.35,
                     num_edges: int = 8, *, tangents: Any = None) -> np.ndarray:
    """Friction-cone edge wrenches of point contacts with friction.

    ``w = (f, s (p - c) x f)`` with ``f = (-n + mu (cos a t1 + sin a t2)) / sqrt(1 + mu^2)``,
    ``a = 2 pi e / num_edges``, ``t1`` from ``tangents`` (projected orthogonal to ``n``) or a
    fixed world axis, ``t2 = -n x t1``.

    Args:
        points: k x 3 contact points.
        normals: k x 3 contact normals pointing from the object towards the finger (need not be
            unit length).
        center: 3 torque reference point (object centre).
        torque_scale: s > 0, converts torques to force units (1 / length).
        mu: Coulomb friction coefficient >= 0; the cone's half-angle is atan(mu).
        num_edges: Number of cone edges >= 3.
        tangents: Optional k x 3 first-edge directions (e.g. rotated with the object so that
            rigid motions map cones exactly onto cones).

    Returns:
        (k * num_edges) x 6 wrenches, contact-major (edges of contact 0 first).

    Raises:
        ValueError: Wrong shapes, NaN/inf, zero normals, non-positive torque_scale, mu < 0,
            num_edges < 3.
    """
    points = _as_array(points, "points", (None, 3))
    normals = _as_array(normals, "normals", (None, 3))
    center = _as_array(center, "center", (3,))
    if len(points) != len(normals):
        raise ValueError(f"points and normals must have the same length, got {len(points)} and {len(normals)}")
    _check_scalars(torque_scale, mu, num_edges)
    num_edges = int(num_edges)
    if len(points) == 0:
        return np.zeros((0, 6))
    inward = -_unit_normals(normals)
    helper = _default_tangents(inward) if tangents is None else _as_array(tangents, "tangents", (len(points), 3))
    t1 = helper - np.sum(helper * inward, axis=1, keepdims=True) * inward
    t1_norm = np.linalg.norm(t1, axis=1)
    if np.any(t1_norm < 1e-9):
        raise ValueError("tangents must not be parallel to the normals")
    t1 /= t1_norm[:, None]
    t2 = np.cross(inward, t1)
    angles = 2.0 * np.pi * np.arange(num_edges) / num_edges
    radial = np.cos(angles)[None, :, None] * t1[:, None, :] + np.sin(angles)[None, :, None] * t2[:, None, :]
    forces = (inward[:, None, :] + mu * radial) / np.sqrt(1.0 + mu * mu)  # k x E x 3, unit
    torques = torque_scale * np.cross((points - center)[:, None, :], forces)
    return np.concatenate([forces, torques], axis=2).reshape(-1, 6)


def _hull(wrenches: np.ndarray, options: Optional[str]) -> Optional[ConvexHull]:
    """6-D hull of the wrenches, or None for a set that does not span 6 dimensions."""
    if len(wrenches) < 7:  # a 6-simplex needs 7 vertices
        return None
    centred = wrenches - wrenches.mean(axis=0)
    singular = np.linalg.svd(centred, compute_uv=False)
    if singular[0] <= 0 or singular[-1] < _RANK_TOL * singular[0]:
        return None
    try:
        return ConvexHull(wrenches, qhull_options=options)
    except (QhullError, ValueError):  # precision trouble on nearly flat sets: no volume anyway
        return None


def _origin_metrics(hull: Optional[ConvexHull]) -> Tuple[float, float, bool]:
    """(epsilon from the origin, volume, force closure) of a hull; qhull's equations satisfy
    ``n . x + b <= 0`` inside with unit ``n``, so ``-b`` is the origin's distance to a facet."""
    if hull is None:
        return 0.0, 0.0, False
    offsets = hull.equations[:, -1]
    scale = np.abs(hull.points).max()
    distance = float(-offsets.max())
    closure = distance > _INSIDE_TOL * scale
    return (distance if closure else 0.0), float(hull.volume), bool(closure)


def ferrari_canny(points: Any, normals: Any, center: Any, torque_scale: float, mu: float = 0.35,
                  num_edges: int = 8, *, tangents: Any = None) -> float:
    """Ferrari-Canny epsilon: radius of the largest origin-centred ball inside the wrench hull.

    ``eps = min_facets (-b_j)`` over the hull facets ``n_j . w + b_j = 0`` of
    :func:`contact_wrenches`, and 0 when the origin is not strictly inside (no force closure)
    or the wrenches do not span 6-D (fewer than 2 contacts, planar or antipodal sets).

    Args:
        points: k x 3 contact points (NumPy array, torch tensor or sequence).
        normals: k x 3 normals from the object towards the finger.
        center: 3 torque reference (centre of mass for the standard metric).
        torque_scale: s > 0, e.g. 1 / max distance from the centre of mass to the surface.
        mu: Friction coefficient >= 0.
        num_edges: Friction cone edges >= 3.
        tangents: Optional k x 3 first-edge directions, see :func:`contact_wrenches`.

    Returns:
        epsilon >= 0 as a Python float.

    Raises:
        ValueError: Invalid shapes or values (never for geometric degeneracy).
    """
    wrenches = contact_wrenches(points, normals, center, torque_scale, mu, num_edges, tangents=tangents)
    return _origin_metrics(_hull(wrenches, None))[0]


def grasp_volume(points: Any, normals: Any, center: Any, torque_scale: float, mu: float = 0.35,
                 num_edges: int = 8, *, tangents: Any = None) -> float:
    """6-D volume (a float >= 0) of the hull of :func:`contact_wrenches`, 0 if it does not span 6-D.

    Args and Raises are as for :func:`ferrari_canny`.
    """
    wrenches = contact_wrenches(points, normals, center, torque_scale, mu, num_edges, tangents=tangents)
    return _origin_metrics(_hull(wrenches, None))[1]


def _simox_metrics(wrenches: np.ndarray) -> Tuple[float, float, bool]:
    """Simox's (epsilon from the hull's vertex centroid, volume, origin inside) with ``QJ``."""
    hull = _hull(wrenches, "QJ")
    if hull is None:
        return 0.0, 0.0, False
    centroid = hull.points[hull.vertices].mean(axis=0)
    offsets = hull.equations[:, -1]
    scale = np.abs(hull.points).max()
    closure = bool(-offsets.max() > _INSIDE_TOL * scale)
    epsilon = float(-(hull.equations[:, :-1] @ centroid + offsets).max())
    return max(epsilon, 0.0), float(hull.volume), closure


@dataclass(frozen=True, eq=False)  # array fields: identity, not elementwise, equality
class ObjectWrenchSpace:
    """Per-object constants of both metrics, plus the Simox object wrench space (OWS).

    Attributes:
        center: 3, mean of the mesh vertices (Simox's torque reference).
        torque_scale: ``2 / L``, ``L`` the largest extent of the axis-aligned bounding box.
        epsilon: Simox epsilon (from the vertex centroid) of the OWS hull.
        volume: 6-D volume of the OWS hull.
        center_of_mass: 3, the solid's centre of mass (Ferrari-Canny torque reference).
        fc_torque_scale: ``1 / max_v |v - com|`` (the farthest surface point is a vertex).
    """

    center: np.ndarray
    torque_scale: float
    epsilon: float
    volume: float
    center_of_mass: np.ndarray
    fc_torque_scale: float

    def __post_init__(self) -> None:
        # Instances are shared through the cache: freeze the arrays so no caller edits them.
        for name in ("center", "center_of_mass"):
            array = np.array(getattr(self, name), dtype=np.float64)
            array.setflags(write=False)
            object.__setattr__(self, name, array)

    @classmethod
    def from_mesh(cls, mesh: Any, num_faces: int = 300, seed: int = 0, num_edges: int = 8) -> "ObjectWrenchSpace":
        """Builds the OWS from ``num_faces`` faces drawn uniformly (as Simox, not by area).

        Args:
            mesh: A watertight ``trimesh.Trimesh`` with outward face normals.
            num_faces: Number of sampled faces (without replacement when the mesh has enough).
            seed: Seed of the face sampling, so the normaliser is reproducible.
            num_edges: Cone edges of the OWS contacts.

        Returns:
            The object's wrench-space constants.

        Raises:
            ValueError: ``num_faces`` < 2 or a mesh without faces.
        """
        if int(num_faces) != num_faces or num_faces < 2:
            raise ValueError(f"num_faces must be an integer >= 2, got {num_faces}")
        vertices = np.asarray(mesh.vertices, dtype=np.float64)
        normals = np.asarray(mesh.face_normals, dtype=np.float64)
        # Zero-area faces have no normal (trimesh reports 0): they cannot host a contact.
        usable = np.flatnonzero(np.linalg.norm(normals, axis=1) > 0.5)
        faces = np.asarray(mesh.faces)[usable]
        if len(faces) == 0:
            raise ValueError("mesh has no faces with a non-zero area")
        center = vertices.mean(axis=0)
        extent = float((vertices.max(axis=0) - vertices.min(axis=0)).max())
        torque_scale = 2.0 / extent
        rng = np.random.default_rng(seed)
        chosen = rng.choice(len(faces), size=int(num_faces), replace=len(faces) < num_faces)
        points = vertices[faces[chosen]].mean(axis=1)
        wrenches = contact_wrenches(points, normals[usable[chosen]], center, torque_scale, _SIMOX_CONE_MU, num_edges)
        epsilon, volume, _ = _simox_metrics(wrenches)
        com, fc_torque_scale = _ferrari_canny_constants(mesh)
        return cls(center, torque_scale, epsilon, volume, com, fc_torque_scale)


_OWS_CACHE: Dict[Tuple[str, int, int, int], ObjectWrenchSpace] = {}
_FC_CACHE: Dict[str, Tuple[np.ndarray, float]] = {}


def _mesh_key(mesh: Any) -> str:
    """Content hash of a mesh (not ``id``): an identical rebuild hits the cache, an in-place
    edit misses it; hashing is far cheaper than the 6-D OWS hull it saves."""
    digest = hashlib.sha1()
    digest.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    digest.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    return digest.hexdigest()


def object_wrench_space(mesh: Any, num_faces: int = 300, seed: int = 0, num_edges: int = 8) -> ObjectWrenchSpace:
    """Cached :meth:`ObjectWrenchSpace.from_mesh`, keyed by the mesh's content and arguments.

    The first call per mesh costs seconds (a 6-D hull of 2400 points, all of them vertices for
    a smooth object); later calls only hash the mesh.
    """
    key = (_mesh_key(mesh), int(num_faces), int(seed), int(num_edges))
    if key not in _OWS_CACHE:
        _OWS_CACHE[key] = ObjectWrenchSpace.from_mesh(mesh, num_faces, seed, num_edges)
    return _OWS_CACHE[key]


def _ferrari_canny_constants(mesh_or_ows: Any) -> Tuple[np.ndarray, float]:
    """(centre of mass, 1 / max |v - com|) without building the OWS the metric does not need."""
    if isinstance(mesh_or_ows, ObjectWrenchSpace):
        return mesh_or_ows.center_of_mass, mesh_or_ows.fc_torque_scale
    key = _mesh_key(mesh_or_ows)
    if key not in _FC_CACHE:
        com = np.asarray(mesh_or_ows.center_mass, dtype=np.float64)
        reach = float(np.linalg.norm(np.asarray(mesh_or_ows.vertices) - com, axis=1).max())
        _FC_CACHE[key] = (com, 1.0 / reach)
    return _FC_CACHE[key]


def simox_quality(points: Any, normals: Any, object_wrench_space: ObjectWrenchSpace, num_edges: int = 8) -> GraspQuality:
    """Simox's wrench-space quality, normalised by the object wrench space.

    ``quality = eps(G) / eps(OWS)`` if the origin is inside hull(G) else 0, where ``eps`` is the
    smallest distance from the hull's vertex centroid to a facet and G the 45-degree-cone
    wrenches about ``ows.center`` scaled by ``ows.torque_scale``; ``volume_ratio = vol(G) /
    vol(OWS)``.

    Args:
        points: k x 3 contact points in the object's frame.
        normals: k x 3 normals from the object towards the finger.
        object_wrench_space: The object's :class:`ObjectWrenchSpace`.
        num_edges: Cone edges >= 3 (Simox uses 8).

    Returns:
        A :class:`GraspQuality`; ``epsilon`` is the raw grasp epsilon (kept even without force
        closure, as Simox reports it), ``quality`` is 0 without force closure.

    Raises:
        ValueError: Invalid shapes or values.
    """
    ows = object_wrench_space
    wrenches = contact_wrenches(points, normals, ows.center, ows.torque_scale, _SIMOX_CONE_MU, num_edges)
    epsilon, volume, closure = _simox_metrics(wrenches)
    quality = epsilon / ows.epsilon if closure and ows.epsilon > 0 else 0.0
    ratio = volume / ows.volume if ows.volume > 0 else float("nan")
    return GraspQuality(float(quality), epsilon, volume, closure, float(ratio))


def evaluate_grasp_quality(points: Any, normals: Any, mesh_or_ows: Any, metric: str = "simox", mu: float = 0.35,
                           num_edges: int = 8, **hold: Any) -> GraspQuality:
    """Single entry point for the simulator: the :class:`GraspQuality` of contacts on a mesh, any metric.

    Args:
        points: k x 3 contact points in the object's (mesh) frame.
        normals: k x 3 normals from the object towards the finger.
        mesh_or_ows: A ``trimesh.Trimesh`` (its constants, and for ``"simox"`` its OWS, are
            computed once and cached) or a precomputed :class:`ObjectWrenchSpace`.
        metric: ``"simox"`` (45-degree cone; ``mu`` is ignored, as in Simox) or
            ``"ferrari-canny"`` (origin-centred epsilon about the centre of mass, torque scale
            ``1 / max |v - com|``, cone half-angle ``atan(mu)``) or ``"hold-margin"`` (a mesh only).
        mu: Friction coefficient of the Ferrari-Canny cone.
        num_edges: Cone edges >= 3.
        **hold: ``"hold-margin"``'s ``jacobians``, ``settings``, ``joint_names`` (``hold_quality``).

    Raises:
        ValueError: Unknown metric or invalid inputs.
    """
    if metric not in METRICS:
        raise ValueError(f"metric must be one of {METRICS}, got {metric!r}")
    if metric == "hold-margin":  # the linear programme's module loads only when it is used
        return import_module("simulators.quality.hold_margin").hold_quality(points, normals, mesh_or_ows, **hold)
    if metric == "simox":
        ows = mesh_or_ows if isinstance(mesh_or_ows, ObjectWrenchSpace) else object_wrench_space(mesh_or_ows)
        return simox_quality(points, normals, ows, num_edges)
    center, torque_scale = _ferrari_canny_constants(mesh_or_ows)
    wrenches = contact_wrenches(points, normals, center, torque_scale, mu, num_edges)
    epsilon, volume, closure = _origin_metrics(_hull(wrenches, None))
    return GraspQuality(epsilon, epsilon, volume, closure)

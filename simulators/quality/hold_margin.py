"""Hold margin: how many times the lift-and-shake loads a grasp resists within its joint torques.

For contacts ``p_i`` with normals ``n_i`` (object towards finger, so finger ``i`` pushes along
``d_i = -n_i``), the hold margin is the value of the linear programme

    maximise α  over  α ∈ [0, α_cap], λ_k ≥ 0 (one force vector per load k)
    s.t.  G λ_k + α w_k = 0            (the contacts cancel α times load k, about the centre of mass)
          |T λ_k| ≤ τ_max              (every joint's torque within its bound)

where the columns of ``G`` are the generators of each contact's linearised soft-finger cone as
wrenches about the centre of mass ``c``: ``num_edges`` friction edges ``f_e = d + μ (cos a_e t1 +
sin a_e t2)`` (a polygon inscribed in the Coulomb cone) and two torsional ones ``f = d`` with the
moment ``±γ d`` (``γ`` the torsional friction coefficient, a length), each ``(f, (p − c) × f + m)``;
``T = J_iᵀ (f, m)`` maps a generator to joint torques through the contact's geometric Jacobian
``J_i`` (``6 x joints``, zero columns for joints that do not move the contact; all zero for the
palm, whose support the arm carries). The loads ``w_k`` (:func:`lift_and_shake_loads`) are the
object's weight plus its inertia at the peak accelerations of the lift and of the shake, in both
signs of every shaken axis. α ≥ 1: the grasp holds every load, with margin α; α = 0: friction
cannot resist at least one of them at all. Friction cones and the loads are homogeneous, so α
scales as ``τ_max`` and as ``1 / mass`` (only ``α_cap`` breaks that, for grasps the palm carries).

The binding load and joint come from the programme's duals: stationarity in α gives
``Σ_k −y_kᵀ w_k = 1`` over the equality duals ``y_k``, so the load with the largest share binds,
and within it the joint whose torque bound has the largest shadow price (None when none has one,
α = 0: friction, not torque, is what fails).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from typing import Any, Optional, Sequence, Tuple

import numpy as np
from simulators.quality import hold_lp
from simulators.quality.wrench_space import GraspQuality, _as_array, _default_tangents, _mesh_key, _unit_normals

__all__ = ["HoldMargin", "HoldSettings", "contact_generators", "evaluate_hold_margin", "hold_margin", "hold_quality",
           "HoldMarginScorer", "lift_and_shake_loads", "object_mass"]

# Shadow prices below this (relative to their scale α / τ_max) count as zero: degenerate vertices
# give tiny non-zero duals that name no real constraint.
_DUAL_TOL = 1e-9


@dataclass(frozen=True)
class HoldSettings:
    """The hand, contact and protocol constants of the hold margin (units: kg, m, s, N, rad).

    The protocol defaults are those of the lift-and-shake check (``simulators.dynamic.validator``): 850
    kg/m³, a 10 cm lift in 1 s (peak 0.49 m/s²), a 2 cm shake at 2 Hz (peak 3.16 m/s²) along x
    and z; friction 1 (Simox's 45° cone) and 0.2 N·m per joint.

    Attributes:
        friction: Coulomb coefficient μ ≥ 0 of the contacts.
        torsional_friction: γ ≥ 0 (m), largest moment about the normal per newton of normal force
            (a soft finger's patch radius times μ; 5 mm for a fingertip pad).
        joint_torque: τ_max > 0 (N·m), the bound on every joint's torque.
        num_edges: friction-cone edges ≥ 3.
        density: object density (kg/m³), for its mass from the mesh's volume.
        gravity: g (m/s²), along −z of the object's frame.
        lift_acceleration: peak upward acceleration of the lift (m/s²), ≥ 0.
        shake_acceleration: peak acceleration of the shake (m/s²), ≥ 0.
        shake_axes: axes of the object's frame shaken, from "x", "y", "z".
        alpha_cap: the largest margin reported (a grasp resting on the palm resists any weight).
    """

    friction: float = 1.0
    torsional_friction: float = 0.005
    joint_torque: float = 0.2
    num_edges: int = 8
    density: float = 850.0
    gravity: float = 9.81
    lift_acceleration: float = 0.5 * 0.10 * math.pi ** 2
    shake_acceleration: float = 0.02 * (2.0 * math.pi * 2.0) ** 2
    shake_axes: Tuple[str, ...] = ("x", "z")
    alpha_cap: float = 100.0

    def __post_init__(self) -> None:
        for name in ("friction", "torsional_friction", "lift_acceleration", "shake_acceleration"):
            _check_number(name, getattr(self, name), positive=False)
        for name in ("joint_torque", "density", "gravity", "alpha_cap"):
            _check_number(name, getattr(self, name), positive=True)
        if isinstance(self.num_edges, bool) or int(self.num_edges) != self.num_edges or self.num_edges < 3:
            raise ValueError(f"num_edges must be an integer >= 3, got {self.num_edges!r}")
        axes = self.shake_axes
        if isinstance(axes, str) or any(axis not in _AXES for axis in axes):
            raise ValueError(f"shake_axes must be a tuple of 'x', 'y', 'z', got {axes!r}")
        object.__setattr__(self, "shake_axes", tuple(axes))


_AXES = {"x": 0, "y": 1, "z": 2}


def _check_number(name: str, value: Any, positive: bool) -> None:
    ok = not isinstance(value, bool) and isinstance(value, (int, float)) and math.isfinite(value)
    if not ok or value < 0 or (positive and value == 0):
        raise ValueError(f"{name} must be a {'positive' if positive else 'non-negative'} finite number, got {value!r}")


@dataclass(frozen=True, eq=False)  # an array field: identity, not elementwise, equality
class HoldMargin:
    """What :func:`hold_margin` found.

    Attributes:
        alpha: the margin α ∈ [0, α_cap]: α ≥ 1 holds every load.
        binding_load: name of the load that limits α (None when ``capped``).
        binding_joint: name of the joint whose torque bound limits α in that load (None when
            friction alone fails, α = 0, or when ``capped``).
        capped: α reached ``alpha_cap`` (no torque bound limits it: the palm carries the loads).
        joint_torques: ``(joints,)`` torques (N·m) of the solution in the binding load.
        status: "optimal", or the solver's message when it failed (then α = 0).
    """

    alpha: float
    binding_load: Optional[str]
    binding_joint: Optional[str]
    capped: bool = False
    joint_torques: np.ndarray = field(default_factory=lambda: np.zeros(0))
    status: str = "optimal"

    def to_dict(self) -> dict:
        """JSON form: alpha, binding_load, binding_joint, capped, status."""
        return {"alpha": float(self.alpha), "binding_load": self.binding_load, "binding_joint": self.binding_joint,
                "capped": bool(self.capped), "status": self.status}


def lift_and_shake_loads(mass: float, settings: HoldSettings = HoldSettings()) -> Tuple[Tuple[str, ...], np.ndarray]:
    """The disturbance wrenches the grasp must resist, about the object's centre of mass.

    In the hand's (accelerating) frame the object feels ``m (g_vec − a)``: the weight alone, the
    lift's peak ``a = +a_lift z``, and ``a = ±a_shake e`` per shaken axis ``e``. They act at the
    centre of mass, so their moments are zero.

    Args:
        mass: the object's mass (kg), > 0.
        settings: the protocol's accelerations.

    Returns:
        ``(names, K x 6 wrenches (force N, moment N·m))``; names "weight", "lift", "shake +x", ...
        (the sign is the hand's acceleration).
    """
    _check_number("mass", mass, positive=True)
    gravity = np.array([0.0, 0.0, -settings.gravity])
    names, accelerations = ["weight", "lift"], [np.zeros(3), np.array([0.0, 0.0, settings.lift_acceleration])]
    for axis in settings.shake_axes:
        for sign in (1.0, -1.0):
            acceleration = np.zeros(3)
            acceleration[_AXES[axis]] = sign * settings.shake_acceleration
            names.append(f"shake {'+' if sign > 0 else '-'}{axis}")
            accelerations.append(acceleration)
    forces = mass * (gravity[None, :] - np.array(accelerations))
    return tuple(names), np.concatenate([forces, np.zeros_like(forces)], axis=1)


def _tangents(inward: np.ndarray) -> Tuple[np.ndarray, np.ndarray]:
    """Orthonormal tangents ``t1, t2`` per contact, the first edges as ``quality.contact_wrenches``'."""
    helper = _default_tangents(inward)
    t1 = helper - np.sum(helper * inward, axis=1, keepdims=True) * inward
    t1 /= np.linalg.norm(t1, axis=1, keepdims=True)
    return t1, np.cross(inward, t1)


def contact_generators(normals: np.ndarray, friction: float, torsional_friction: float,
                       num_edges: int) -> Tuple[np.ndarray, np.ndarray]:
    """Generators of each contact's linearised soft-finger cone, as force and moment at the contact.

    Args:
        normals: ``k x 3`` unit normals from the object towards the finger.
        friction: μ; torsional_friction: γ (m); num_edges: friction edges E.

    Returns:
        ``(forces k x (E + 2) x 3, moments k x (E + 2) x 3)``: E edges with zero moment, then the
        two torsional generators ``(d, +γ d)`` and ``(d, −γ d)``; every normal component is 1.
    """
    inward = -normals
    t1, t2 = _tangents(inward)
    angles = 2.0 * np.pi * np.arange(num_edges) / num_edges
    radial = np.cos(angles)[None, :, None] * t1[:, None, :] + np.sin(angles)[None, :, None] * t2[:, None, :]
    edges = inward[:, None, :] + friction * radial
    forces = np.concatenate([edges, inward[:, None, :], inward[:, None, :]], axis=1)
    moments = np.zeros_like(forces)
    moments[:, num_edges] = torsional_friction * inward
    moments[:, num_edges + 1] = -torsional_friction * inward
    return forces, moments


def hold_margin(points: Any, normals: Any, jacobians: Any, center_of_mass: Any, loads: Any,
                settings: HoldSettings = HoldSettings(), *, load_names: Optional[Sequence[str]] = None,
                joint_names: Optional[Sequence[str]] = None) -> HoldMargin:
    """The hold margin of contacts (module docstring): one HiGHS linear programme.

    Args:
        points: ``k x 3`` contact points.
        normals: ``k x 3`` normals from the object towards the finger (need not be unit).
        jacobians: ``k x 6 x J`` geometric Jacobian of each contact point on its link (rows:
            linear velocity, angular velocity; columns: joints), in the frame of ``points``.
        center_of_mass: ``(3,)`` the loads' reference point.
        loads: ``K x 6`` disturbance wrenches (force, moment about ``center_of_mass``).
        settings: friction, torsional friction, torque bound, cone edges and the cap.
        load_names, joint_names: names reported as binding (default: indices as strings).

    Returns:
        The :class:`HoldMargin`.

    Raises:
        ValueError: mismatched shapes, NaN or infinite values, zero normals.
    """
    points = _as_array(points, "points", (None, 3))
    k = len(points)
    normals = _as_array(normals, "normals", (k, 3))
    jacobians = _as_array(jacobians, "jacobians", (k, 6, None))
    loads, center = _as_array(loads, "loads", (None, 6)), _as_array(center_of_mass, "center_of_mass", (3,))
    if not len(loads):
        raise ValueError("loads must hold at least one wrench")
    names = tuple(load_names) if load_names is not None else tuple(str(i) for i in range(len(loads)))
    joints = tuple(joint_names) if joint_names is not None else tuple(str(j) for j in range(jacobians.shape[2]))
    if k == 0:
        return HoldMargin(0.0, names[0], None, joint_torques=np.zeros(len(joints)))
    forces, moments = contact_generators(_unit_normals(normals), settings.friction, settings.torsional_friction,
                                         int(settings.num_edges))
    wrenches = np.concatenate([forces, np.cross((points - center)[:, None, :], forces) + moments], axis=2)
    grasp_matrix = wrenches.reshape(-1, 6).T  # 6 x N
    local = np.concatenate([forces, moments], axis=2)  # k x G x 6
    torque_map = np.einsum("kgr,krj->jkg", local, jacobians).reshape(jacobians.shape[2], -1)  # J x N
    return _solve(grasp_matrix, _torque_rows(torque_map), torque_map, loads, settings, names, joints)


def _torque_rows(torque_map: np.ndarray) -> np.ndarray:
    """Indices of the joints the contacts load at all (all-zero rows constrain nothing)."""
    return np.flatnonzero(np.abs(torque_map).max(axis=1) > 0.0)


def distinct_loads(loads: np.ndarray) -> np.ndarray:
    """Indices of the loads that can bind: of loads along the same direction only the largest.

    α is homogeneous of degree −1 in a load (``α(c w) = α(w) / c``), so a load that is a smaller
    positive multiple of another (the weight alone, the lift, the downward shake: all along −z)
    never gives the smallest margin; dropping it halves the programme.
    """
    norms = np.linalg.norm(loads, axis=1)
    units = loads / np.where(norms > 0, norms, 1.0)[:, None]
    parallel = units @ units.T > 1.0 - 1e-12
    # Load i is dropped when a parallel load is larger (or equal and listed first).
    larger = (norms[None, :] > norms[:, None]) | ((norms[None, :] == norms[:, None])
                                                   & (np.arange(len(loads))[None, :] < np.arange(len(loads))[:, None]))
    return np.flatnonzero((norms > 0) & ~np.any(parallel & larger, axis=1))


def _solve(grasp_matrix: np.ndarray, rows: np.ndarray, torque_map: np.ndarray, loads: np.ndarray,
           settings: HoldSettings, load_names: Tuple[str, ...], joint_names: Tuple[str, ...]) -> HoldMargin:
    """The block programme over the loads that can bind, its margin and, from its duals, what binds."""
    kept = distinct_loads(loads)
    if not len(kept):  # no load at all: any grasp "holds" it
        return HoldMargin(settings.alpha_cap, None, None, True, np.zeros(len(joint_names)))
    loads, names = loads[kept], [load_names[i] for i in kept]
    num_loads, size, num_rows = len(loads), grasp_matrix.shape[1], len(rows)
    start, index, value, total_rows, num_cols = hold_lp.block_matrix(grasp_matrix, torque_map[rows], loads)
    row_bound = np.tile(np.concatenate([np.zeros(6), np.full(num_rows, settings.joint_torque)]), num_loads)
    ok, message, x, duals = hold_lp.solve(start, index, value, total_rows, num_cols, row_bound, settings.alpha_cap)
    if not ok:
        return HoldMargin(0.0, None, None, joint_torques=np.zeros(len(joint_names)), status=message)
    alpha = float(x[0]) if x[0] > 0.0 else 0.0  # HiGHS may return -0.0
    capped = alpha >= settings.alpha_cap * (1.0 - 1e-9)
    duals = duals.reshape(num_loads, 6 + num_rows)
    share = -np.einsum("kr,kr->k", duals[:, :6], loads)
    load = int(np.argmax(share))
    torques = torque_map @ x[1:].reshape(num_loads, size)[load]
    joint = None
    if num_rows and not capped and alpha > 0.0:
        # By duality α = τ_max Σ |z| over every torque dual z: prices are on the scale α / τ_max.
        prices = np.abs(duals[load, 6:])
        if prices.max() > _DUAL_TOL * alpha / settings.joint_torque:
            joint = joint_names[int(rows[int(np.argmax(prices))])]
    return HoldMargin(alpha, None if capped else names[load], joint, capped, torques)


_MASS_CACHE: dict = {}


def object_mass(mesh: Any, density: float) -> Tuple[float, np.ndarray]:
    """``(mass kg, centre of mass (3,))`` of a watertight mesh of uniform ``density`` (cached).

    Raises:
        ValueError: a mesh that encloses no volume.
    """
    key = (_mesh_key(mesh), float(density))
    if key not in _MASS_CACHE:
        volume = float(mesh.volume)
        if not (mesh.is_watertight and volume > 0):
            raise ValueError(f"the object's mesh must enclose a volume for its mass (watertight: "
                             f"{mesh.is_watertight}, volume {volume:.3g} m^3)")
        _MASS_CACHE[key] = (density * volume, np.asarray(mesh.center_mass, dtype=np.float64))
    return _MASS_CACHE[key]


def evaluate_hold_margin(points: Any, normals: Any, jacobians: Any, mesh: Any, settings: Optional[HoldSettings] = None,
                         joint_names: Optional[Sequence[str]] = None) -> HoldMargin:
    """:func:`hold_margin` of contacts on a mesh under the lift-and-shake loads of its mass.

    Args:
        points, normals, jacobians: as :func:`hold_margin`, in the mesh's frame (gravity −z).
        mesh: the object (``trimesh.Trimesh``, watertight): its mass ``density × volume`` and
            centre of mass.
        settings: the constants (None: ``HoldSettings()``).
        joint_names: the Jacobians' column names (the hand's joints).
    """
    if jacobians is None:
        raise ValueError("jacobians (k x 6 x joints) are required by the hold-margin metric")
    if not hasattr(mesh, "center_mass"):
        raise ValueError(f"the hold-margin metric needs the object's mesh (for its mass), got {type(mesh).__name__}")
    settings = HoldSettings() if settings is None else settings
    mass, center = object_mass(mesh, settings.density)
    names, loads = lift_and_shake_loads(mass, settings)
    return hold_margin(points, normals, jacobians, center, loads, settings, load_names=names, joint_names=joint_names)


def hold_quality(points: Any, normals: Any, mesh: Any, jacobians: Any = None, settings: Optional[HoldSettings] = None,
                 joint_names: Optional[Sequence[str]] = None) -> GraspQuality:
    """:func:`evaluate_hold_margin` as ``simulators.quality.wrench_space``'s ``"hold-margin"`` metric: a ``GraspQuality``
    with ``quality = epsilon = α``, volume 0, ``force_closure = α > 0`` and ``hold`` the margin."""
    margin = evaluate_hold_margin(points, normals, jacobians, mesh, settings, joint_names)
    return GraspQuality(margin.alpha, margin.alpha, 0.0, margin.alpha > 0.0, hold=margin)


class HoldMarginScorer:
    """The ``"hold-margin"`` quality of a simulated hand's contacts, whichever closing made them.

    Needs only what any closing gives: each contact's link, point and normal in the object's
    frame, the joint angles and the pose of the hand's URDF base link there; the Jacobians come from the hand's
    chain (``kinematics.jacobian.HandJacobian``, one forward-kinematics call per grasp).

    Args:
        hand: the ``kinematics.HandKinematics`` of the simulated hand.
        mesh: the object's watertight mesh (its frame is the world's, gravity along −z).
        settings: the ``HoldSettings`` (None: defaults).
    """

    def __init__(self, hand: Any, mesh: Any, settings: Optional[HoldSettings] = None) -> None:
        from kinematics.jacobian import HandJacobian

        self.jacobian = HandJacobian(hand)
        self.mesh, self.settings = mesh, HoldSettings() if settings is None else settings
        # Once per object (a mesh without a volume fails here, not per grasp).
        self.mass, self.center_of_mass = object_mass(mesh, self.settings.density)
        self.load_names, self.loads = lift_and_shake_loads(self.mass, self.settings)

    def __call__(self, links: Sequence[str], points: Any, normals: Any, joint_angles: Any,
                 link_pose: Any) -> GraspQuality:
        """The ``GraspQuality`` (``hold`` set) of contacts on ``links`` at ``points`` (``k x 3``),
        the base link at ``link_pose`` (``4 x 4``, ``PyBulletGraspSimulator.link_pose``)."""
        points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        base = np.asarray(link_pose, dtype=np.float64)
        jacobians = self.jacobian(np.asarray(joint_angles, dtype=np.float64), list(links), points, base)
        margin = hold_margin(points, normals, jacobians, self.center_of_mass, self.loads, self.settings,
                             load_names=self.load_names, joint_names=self.jacobian.joint_names)
        return GraspQuality(margin.alpha, margin.alpha, 0.0, margin.alpha > 0.0, hold=margin)

    def score(self, result: Any, link_pose: Any) -> GraspQuality:
        """:meth:`__call__` on a ``GraspResult``'s contacts and joint angles, the base link at ``link_pose``."""
        contacts = result.contacts
        return self([c.link for c in contacts], [c.point for c in contacts], [c.normal for c in contacts],
                    result.joint_angles, link_pose)

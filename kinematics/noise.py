"""Pose noise in physical units: from encoder (or palm) noise to the covariance of the grasp parameters.

The chain of maps, all in float64 torch:

1. **Palm noise**, a twist ``ξ = (v, ω)`` in the palm frame, ``T_palm' = T_palm · exp(ξ^)``
   (rotations on SO(3), never added to Euler angles), ``ξ ~ N(0, Σ_palm)``:
   from joint noise ``δq ~ N(0, Σ_q)`` (``JointNoise``) linearised through the arm's body
   Jacobian, ``Σ_palm = J_b(q) Σ_q J_b(q)ᵀ``, or sampled exactly through the FK for checking;
   or given directly (``PalmNoise``, mm and degrees).
2. **At the grasp centre** (the palm-skin point ``c = (reach, lateral, 0)`` of the palm frame that
   ``GraspPose`` puts at ``(dx, dy)``): ``Σ_grasp = Ad Σ_palm Adᵀ``, ``Ad = Ad(Trans(−c))``, so
   a rotation of the palm moves the grasp point by ``ω × c``.
3. **In parameter units**: with ``J_x = ∂ξ_grasp / ∂x`` (``6 x d``, autograd through
   ``GraspPose``), ``δx = J_x⁺ ξ_grasp`` and ``Σ_x = J_x⁺ Σ_grasp J_x⁺ᵀ``, where
   ``J_x⁺ = (J_xᵀ W J_x)⁻¹ J_xᵀ W`` and ``W = diag(1, 1, 1, ℓ², ℓ², ℓ²)`` weighs a radian as ``ℓ``
   metres (default 0.1 m, the hand's size). For d = 6 it is the exact inverse; for (dx, dy) it is
   the in-plane part of the grasp point's displacement, the rest (depth, tilt) being noise the
   search space cannot express; the 6-DoF robustness check (``simulators.grasp.physical``) applies it.

The arm's configuration for a grasp (``PhysicalInputNoise``): the object is placed so that the
grasp at the facet centre puts the palm exactly at the nominal posture
(``kinematics.arm.NOMINAL_POSTURE_DEG``; the simulator has no robot, so some placement must be
assumed and this one keeps the arm well inside its limits), and any other grasp gets its joints
from a batched damped-least-squares IK started there. The covariance at the facet centre is the
fixed baseline; ``per_point=True`` makes it a function of the grasp (heteroscedastic).
"""
from __future__ import annotations

import math
from typing import Optional, Sequence, Tuple, Union

import torch
from torch import nn

from .arm import ArmKinematics
from .noise_spec import NUM_ARM_JOINTS, NoiseSpec
from .pose import GraspPose
from .se3 import adjoint, se3_exp, se3_log

__all__ = ["JointNoise", "PalmNoise", "PhysicalInputNoise", "grasp_frame_covariance", "make_noise",
           "parameter_covariance", "pose_jacobian"]

_MM_DEG = torch.tensor([1e-3] * 3 + [math.pi / 180] * 3, dtype=torch.float64)


def _check_covariance(matrix: torch.Tensor, size: int, name: str) -> torch.Tensor:
    matrix = torch.as_tensor(matrix, dtype=torch.float64)
    if matrix.shape != (size, size):
        raise ValueError(f"{name} must have shape ({size}, {size}), got {tuple(matrix.shape)}")
    if not torch.isfinite(matrix).all() or not torch.allclose(matrix, matrix.T, rtol=1e-9, atol=1e-15):
        raise ValueError(f"{name} must be finite and symmetric")
    if torch.linalg.cholesky_ex(matrix)[1].item() != 0:
        raise ValueError(f"{name} must be positive definite (its Cholesky factorisation failed)")
    return matrix


class JointNoise(nn.Module):
    """Independent encoder noise ``δq ~ N(0, diag(σ²))`` on the 10 arm joints.

    Args:
        arm: the arm's kinematics.
        std_deg: one standard deviation (degrees) for every joint, or 10 (``ARM_JOINTS`` order).

    Attributes:
        std: ``(10,)`` standard deviations (rad), buffer.

    Raises:
        ValueError: a negative, zero or non-finite value, or neither 1 nor 10 of them.
    """

    def __init__(self, arm: ArmKinematics, std_deg: Union[float, Sequence[float]]) -> None:
        super().__init__()
        std = torch.as_tensor(std_deg, dtype=torch.float64).reshape(-1)
        if std.numel() not in (1, NUM_ARM_JOINTS):
            raise ValueError(f"std_deg must be a scalar or {NUM_ARM_JOINTS} values, got {std.numel()}")
        if not torch.isfinite(std).all() or (std <= 0).any():
            raise ValueError(f"std_deg must be positive and finite, got {std.tolist()}")
        self.arm = arm
        self.register_buffer("std", torch.deg2rad(std.expand(NUM_ARM_JOINTS).clone()))

    def palm_covariance(self, joints: torch.Tensor) -> torch.Tensor:
        """``Σ_palm(q) = J_b(q) diag(σ²) J_b(q)ᵀ``: ``B x 10 -> B x 6 x 6`` (m², rad²)."""
        jac = self.arm.jacobian(joints, frame="palm")
        return (jac * self.std ** 2) @ jac.transpose(-1, -2)

    def sample(self, joints: torch.Tensor, num_samples: int,
               generator: Optional[torch.Generator] = None) -> torch.Tensor:
        """Exact palm perturbations ``δT = T(q)⁻¹ T(q + δq)``, ``num_samples x 4 x 4``, for one ``q`` (10,)."""
        joints = torch.as_tensor(joints, dtype=torch.float64).reshape(1, -1)
        noise = torch.randn(int(num_samples), NUM_ARM_JOINTS, generator=generator, dtype=torch.float64) * self.std
        return torch.linalg.inv(self.arm(joints)) @ self.arm(joints + noise)

    def sampled_palm_covariance(self, joints: torch.Tensor, num_samples: int = 20000, seed: int = 0) -> torch.Tensor:
        """Monte Carlo ``cov(log(δT)^∨)`` through the FK (6 x 6), to check the linearisation."""
        twists = se3_log(self.sample(joints, num_samples, torch.Generator().manual_seed(seed)))
        return torch.cov(twists.T)


class PalmNoise(nn.Module):
    """Palm-frame noise given directly: ``ξ ~ N(0, Σ_palm)``, the same for every configuration.

    Args:
        covariance_mm_deg: ``6 x 6`` covariance of ``(x, y, z, rx, ry, rz)`` in mm² and degree²
            (symmetric positive definite).

    Attributes:
        covariance: ``6 x 6`` in m² and rad², buffer.

    Raises:
        ValueError: wrong shape, asymmetric, not positive definite.
    """

    def __init__(self, covariance_mm_deg: torch.Tensor) -> None:
        super().__init__()
        cov = _check_covariance(covariance_mm_deg, 6, "covariance_mm_deg")
        self.register_buffer("covariance", _MM_DEG[:, None] * cov * _MM_DEG[None, :])

    @classmethod
    def isotropic(cls, mm: float, deg: float) -> "PalmNoise":
        """``diag(mm², mm², mm², deg², deg², deg²)`` (both must be positive)."""
        if not (math.isfinite(mm) and math.isfinite(deg)) or mm <= 0 or deg <= 0:
            raise ValueError(f"mm and deg must be positive and finite, got {mm!r}, {deg!r}")
        return cls(torch.diag(torch.tensor([mm ** 2] * 3 + [deg ** 2] * 3, dtype=torch.float64)))

    def palm_covariance(self, joints: Optional[torch.Tensor] = None) -> torch.Tensor:
        """``B x 6 x 6`` (``B`` rows of ``joints``, 1 without)."""
        batch = 1 if joints is None else torch.as_tensor(joints).reshape(-1, NUM_ARM_JOINTS).shape[0]
        return self.covariance.expand(batch, 6, 6)

    def sample(self, joints=None, num_samples: int = 1, generator: Optional[torch.Generator] = None) -> torch.Tensor:
        """``exp((L z)^)``, ``z ~ N(0, I)``, ``L Lᵀ = Σ_palm``: ``num_samples x 4 x 4``."""
        z = torch.randn(int(num_samples), 6, generator=generator, dtype=torch.float64)
        return se3_exp(z @ torch.linalg.cholesky(self.covariance).T)


NoiseModel = Union[JointNoise, PalmNoise]


def make_noise(spec: NoiseSpec, arm: Optional[ArmKinematics] = None) -> NoiseModel:
    """The noise model of a parsed ``--noise`` (``kinematics.noise_spec.parse_noise``)."""
    if spec.kind == "joints":
        return JointNoise(arm if arm is not None else ArmKinematics(), spec.joint_std_deg)
    return PalmNoise.isotropic(spec.palm_mm, spec.palm_deg)


def _translation(c: torch.Tensor) -> torch.Tensor:
    out = torch.eye(4, dtype=torch.float64)
    out[:3, 3] = c
    return out


def _grasp_offset(pose: GraspPose) -> torch.Tensor:
    """``c``: the grasp centre in the palm frame, ``(reach, lateral, 0)``."""
    return torch.tensor([pose.reach, pose.lateral, 0.0], dtype=torch.float64)


def grasp_frame_covariance(palm_covariance: torch.Tensor, offset: torch.Tensor) -> torch.Tensor:
    """``Σ_grasp = Ad Σ_palm Adᵀ`` with ``Ad = Ad(Trans(−c))``: ``... x 6 x 6``, ``c = offset (3,)``."""
    ad = adjoint(_translation(-torch.as_tensor(offset, dtype=torch.float64)))
    return ad @ palm_covariance @ ad.T


def pose_jacobian(pose: GraspPose, x: torch.Tensor) -> torch.Tensor:
    """``J_x = ∂ξ/∂x`` at ``x`` (``B x d -> B x 6 x d``), ξ the body twist of the grasp-centre frame.

    ``ξ(x') = (R₀ᵀ (p(x') − p₀), vee((R₀ᵀR(x') − R(x')ᵀR₀)/2))``, whose derivative at ``x' = x``
    is that of ``log(T(x)⁻¹ T(x'))^∨``; computed by autograd through ``GraspPose.palm_poses``.
    """
    x = torch.as_tensor(x, dtype=torch.float64).reshape(-1, pose.dims).detach().requires_grad_(True)
    with torch.enable_grad():
        frames = pose.palm_poses(x)
        r0, p0 = frames[:, :3, :3].detach(), frames[:, :3, 3].detach()
        rel = r0.transpose(-1, -2) @ frames[:, :3, :3]
        twist = torch.cat([(r0.transpose(-1, -2) @ (frames[:, :3, 3] - p0).unsqueeze(-1)).squeeze(-1),
                           0.5 * torch.stack([rel[:, 2, 1] - rel[:, 1, 2], rel[:, 0, 2] - rel[:, 2, 0],
                                              rel[:, 1, 0] - rel[:, 0, 1]], -1)], dim=-1)
        rows = [torch.autograd.grad(twist[:, r].sum(), x, retain_graph=r < 5)[0] for r in range(6)]
    return torch.stack(rows, dim=1)


def parameter_covariance(pose: GraspPose, x: torch.Tensor, palm_covariance: torch.Tensor,
                         length: float = 0.1, palm_in_grasp: Optional[torch.Tensor] = None) -> torch.Tensor:
    """``Σ_x = J_x⁺ Σ_grasp J_x⁺ᵀ`` (module docstring): ``B x d x d`` in parameter units².

    Args:
        pose: the grasp parametrisation.
        x: ``B x d`` (or ``d``) parameters in [0, 1].
        palm_covariance: ``6 x 6`` or ``B x 6 x 6``, palm frame (m², rad²).
        length: ``ℓ`` (m) of the metric ``W`` that weighs rotation against translation.
        palm_in_grasp: ``4 x 4`` palm frame in the grasp-centre frame (default ``Trans(−c)``);
            ``Σ_grasp = Ad(palm_in_grasp) Σ_palm Ad(palm_in_grasp)ᵀ``.
    """
    jac = pose_jacobian(pose, x)
    weight = torch.tensor([1.0] * 3 + [length ** 2] * 3, dtype=torch.float64)
    normal = jac.transpose(-1, -2) @ (weight[:, None] * jac)
    pinv = torch.linalg.solve(normal, jac.transpose(-1, -2) * weight)
    if palm_in_grasp is None:
        grasp = grasp_frame_covariance(palm_covariance, _grasp_offset(pose))
    else:
        ad = adjoint(torch.as_tensor(palm_in_grasp, dtype=torch.float64))
        grasp = ad @ palm_covariance @ ad.T
    cov = pinv @ grasp @ pinv.transpose(-1, -2)
    return 0.5 * (cov + cov.transpose(-1, -2))


class PhysicalInputNoise(nn.Module):
    """``x -> Σ_x(x)``: the physical pose noise of the grasp at ``x`` in parameter units (``... x d x d``).

    Callable as ``covariance_fn`` of ``ubotorch.unscented`` rules (``BayesianOptimizer``'s
    ``input_covariance``). The result carries no gradient (the IK is not differentiated): the
    acquisition's gradient treats the covariance as locally constant.

    Args:
        pose: the simulator's ``GraspPose``.
        noise: ``JointNoise`` or ``PalmNoise``.
        per_point: the covariance at each ``x`` (IK per grasp) or the one at the facet centre.
        length: ``ℓ`` of ``parameter_covariance``.
        ik_iterations: DLS steps per evaluation.
        palm_correction: ``4 x 4`` where the hand's palm really is in the frame the pose map
            puts it (identity by default; a PyBullet simulator's is
            ``palm_frame⁻¹ · palm_in_base``, ``simulators.grasp.physical.physical_noise``): the noise,
            the arm's configuration and the Jacobians all refer to the real palm.

    Attributes:
        centre: ``(d,)`` the facet centre (0.5, ...), buffer.
        root_object: ``4 x 4`` the object in the robot's root frame (placement above), buffer.
        centre_covariance: ``d x d`` ``Σ_x`` at the centre, buffer.
    """

    def __init__(self, pose: GraspPose, noise: NoiseModel, per_point: bool = False, length: float = 0.1,
                 ik_iterations: int = 30, palm_correction: Optional[torch.Tensor] = None) -> None:
        super().__init__()
        self.pose, self.noise, self.per_point = pose, noise, bool(per_point)
        self.length, self.ik_iterations = float(length), int(ik_iterations)
        self.arm = noise.arm if isinstance(noise, JointNoise) else None
        correction = torch.eye(4, dtype=torch.float64) if palm_correction is None else palm_correction
        correction = torch.as_tensor(correction, dtype=torch.float64)
        if correction.shape != (4, 4) or not torch.isfinite(correction).all():
            raise ValueError(f"palm_correction must be a finite 4 x 4 matrix, got shape {tuple(correction.shape)}")
        self.register_buffer("palm_from_grasp", _translation(-_grasp_offset(pose)) @ correction)
        self.register_buffer("centre", torch.full((pose.dims,), 0.5, dtype=torch.float64))
        if self.arm is not None:
            nominal = self.arm(self.arm.nominal)[0]
            self.register_buffer("root_object", nominal @ torch.linalg.inv(self.object_palm(self.centre)[0]))
        else:
            self.register_buffer("root_object", torch.eye(4, dtype=torch.float64))
        with torch.no_grad():
            self.register_buffer("centre_covariance", self.covariance_at(self.centre.reshape(1, -1))[0])

    def object_palm(self, x: torch.Tensor) -> torch.Tensor:
        """Palm frames in the object frame, ``B x 4 x 4``: ``T_obj_grasp(x) · Trans(−c) · palm_correction``."""
        return self.pose.palm_poses(x) @ self.palm_from_grasp

    def configuration(self, x: torch.Tensor) -> Tuple[Optional[torch.Tensor], Optional[torch.Tensor]]:
        """Arm joints ``B x 10`` and IK residual ``B`` for grasps ``x`` (``None, None`` for palm noise)."""
        if self.arm is None:
            return None, None
        target = self.root_object @ self.object_palm(x)
        return self.arm.inverse_kinematics(target, iterations=self.ik_iterations)

    def palm_covariance(self, x: torch.Tensor) -> torch.Tensor:
        """``Σ_palm`` at the configuration of each grasp, ``B x 6 x 6``."""
        joints, _ = self.configuration(x)
        return self.noise.palm_covariance(joints)

    def covariance_at(self, x: torch.Tensor) -> torch.Tensor:
        """``Σ_x`` at each grasp's own configuration (``B x d -> B x d x d``), whatever ``per_point``."""
        return parameter_covariance(self.pose, x, self.palm_covariance(x), self.length, self.palm_from_grasp)

    def forward(self, X: torch.Tensor) -> torch.Tensor:
        """``... x d -> ... x d x d`` (the centre's for every ``x`` unless ``per_point``)."""
        shape = X.shape[:-1]
        if not self.per_point:
            return self.centre_covariance.to(X).expand(*shape, self.pose.dims, self.pose.dims)
        with torch.no_grad():
            flat = X.detach().reshape(-1, self.pose.dims).double().clamp(0.0, 1.0)
            cov = self.covariance_at(flat)
        return cov.reshape(*shape, self.pose.dims, self.pose.dims).to(X)

    def perturbations(self, x: torch.Tensor, num_samples: int, seed: int = 0) -> torch.Tensor:
        """Palm perturbations ``δT`` (``num_samples x 4 x 4``) at the configuration of grasp ``x`` (d,)."""
        generator = torch.Generator().manual_seed(int(seed))
        joints, _ = self.configuration(torch.as_tensor(x, dtype=torch.float64).reshape(1, -1))
        return self.noise.sample(None if joints is None else joints[0], num_samples, generator)

    def sigma_perturbations(self, x: torch.Tensor, kappa: Optional[float] = None) -> torch.Tensor:
        """The 2·6 + 1 unscented palm perturbations ``exp((±√(6+κ) L e_i)^)`` at grasp ``x``: ``13 x 4 x 4``."""
        kappa = -3.0 if kappa is None else float(kappa)
        factor = torch.linalg.cholesky(self.palm_covariance(torch.as_tensor(x, dtype=torch.float64).reshape(1, -1))[0])
        spread = math.sqrt(6 + kappa) * factor.T
        return se3_exp(torch.cat([torch.zeros(1, 6, dtype=torch.float64), spread, -spread]))

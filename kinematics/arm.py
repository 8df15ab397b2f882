"""Forward kinematics, Jacobians and a damped-least-squares IK of an iCub's left arm (torso + arm).

The chain runs from ``root_link`` (the waist) through the torso (pitch, roll, yaw) and the left
arm (shoulder pitch, roll, yaw, elbow, wrist prosupination, pitch, yaw) to ``l_hand_dh_frame``,
the iCub's own end-effector frame at the centre of the palm. That frame is identified with the
hand model's palm frame (``HandKinematics.palm_frame``): both sit at the centre of the palm's
skin, with x towards the fingers and the palm looking along −z (checked on the collision box of
the full model's ``l_hand``: x spans the palm's length 0..69 mm, the palm skin is its −z face and
``l_hand_dh_frame`` lies 4 mm in front of it).

Precision: pytorch-kinematics rounds the URDF's joint origins to float32 when it parses them, so
positions agree with PyBullet to ~1e-7 m and the Jacobian with finite differences to ~3e-7
(tests/kinematics/test_arm.py); that is far below any pose noise modelled here.

The URDF of ``icub-models`` is copied once into the user cache with its ``<texture>`` tags
removed (pytorch-kinematics rejects them) and its ``package://`` paths made absolute, so PyBullet
and pytorch-kinematics read the very same file (``resolve_robot_urdf``).
"""
from __future__ import annotations

import math
import os
import pathlib
import re
import warnings
from typing import List, Optional, Tuple

import pytorch_kinematics as pk
import torch
from torch import nn

from .hand import write_cached_urdf

__all__ = ["ARM_JOINTS", "ArmKinematics", "DEFAULT_ROBOT", "NOMINAL_POSTURE_DEG", "resolve_robot_urdf"]

#: The robot of the paper's lab (ISR Lisbon).
DEFAULT_ROBOT = "iCubLisboa01"
#: Tried in this order when the default does not load.
_FALLBACKS = ("iCubGenova04", "iCubGenova01", "iCubGazeboV2_5")
_ROOT, _PALM = "root_link", "l_hand_dh_frame"

#: The 10 joints of the chain, in tensor order.
ARM_JOINTS: Tuple[str, ...] = ("torso_pitch", "torso_roll", "torso_yaw", "l_shoulder_pitch", "l_shoulder_roll",
                               "l_shoulder_yaw", "l_elbow", "l_wrist_prosup", "l_wrist_pitch", "l_wrist_yaw")

#: A reaching posture (degrees, ``ARM_JOINTS`` order): torso upright, upper arm forward and
#: out, elbow bent to 60 degrees, wrist neutral. Every joint is at least 10 degrees inside its
#: limits and the 6 x 10 Jacobian is well conditioned there (no stretched elbow, no wrist at a
#: stop), which is where the iCub grasps objects on a table in front of it.
NOMINAL_POSTURE_DEG: Tuple[float, ...] = (0.0, 0.0, 0.0, -40.0, 30.0, 20.0, 60.0, 0.0, -20.0, 0.0)


def resolve_robot_urdf(model: str = DEFAULT_ROBOT, cache_dir: Optional[os.PathLike] = None) -> pathlib.Path:
    """Copy an ``icub-models`` robot URDF to the cache, textures (and sensors) removed, mesh paths absolute.

    Args:
        model: robot name known to ``icub_models`` (e.g. ``"iCubLisboa01"``).
        cache_dir: where to write; defaults to ``$UBOTORCH_CACHE`` or ``~/.cache/ubotorch``.

    Returns:
        Path of the resolved URDF (name carries a hash of its content; written atomically).

    Raises:
        ValueError: ``model`` is not an installed robot (the message lists the installed ones).
    """
    import icub_models

    installed = sorted(p.name for p in pathlib.Path(icub_models.get_models_path()).iterdir() if p.is_dir())
    if model not in installed:
        raise ValueError(f"unknown iCub model {model!r}; installed: {', '.join(installed)}")
    source = pathlib.Path(icub_models.get_model_file(model))
    share = icub_models.get_models_path().parent.parent
    # pytorch-kinematics rejects <texture>; its URDF reader warns about every Gazebo <sensor>.
    text = re.sub(r"<(texture|sensor)\b[^>]*/>|<(texture|sensor)\b[^>]*>.*?</\2>", "", source.read_text(), flags=re.S)
    text = text.replace("package://", str(share) + os.sep)
    return write_cached_urdf(text, model, cache_dir)


def _skew_vee(matrix: torch.Tensor) -> torch.Tensor:
    """vee((M − Mᵀ)/2): ``... x 3 x 3 -> ... x 3`` (the rotation vector to first order)."""
    return 0.5 * torch.stack([matrix[..., 2, 1] - matrix[..., 1, 2], matrix[..., 0, 2] - matrix[..., 2, 0],
                              matrix[..., 1, 0] - matrix[..., 0, 1]], dim=-1)


def _build_chain(urdf: bytes) -> pk.SerialChain:
    """The serial chain ``root_link -> l_hand_dh_frame`` (pytorch-kinematics).

    pytorch-kinematics reads every URDF origin through float32 (``urdf._convert_transform``);
    the chain computes in float64 afterwards, but its constants carry that rounding: the FK
    agrees with PyBullet to ~1e-7 m and its Jacobian with finite differences to ~3e-7.
    """
    return pk.build_serial_chain_from_urdf(urdf, _PALM, _ROOT)


class ArmKinematics(nn.Module):
    """Batched FK ``q (B x 10) -> T_root_palm (B x 4 x 4)``, Jacobians and a DLS IK, in torch.

    Args:
        model: an ``icub-models`` robot name; ``None`` takes ``DEFAULT_ROBOT`` and, if it does
            not load, the first of a few others that does (with a warning naming both).
        cache_dir: where the resolved URDF goes.
        dtype: float64 by default.

    Attributes:
        model: the robot actually loaded.
        urdf_path: the resolved URDF (loadable by PyBullet as it is).
        joint_names: ``ARM_JOINTS``.
        lower, upper: ``(10,)`` joint limits (rad), buffers.
        nominal: ``(10,)`` the nominal posture (rad), buffer.

    Raises:
        ValueError: an explicit ``model`` that is not installed or has no such chain.
    """

    def __init__(self, model: Optional[str] = None, cache_dir: Optional[os.PathLike] = None,
                 dtype: torch.dtype = torch.float64) -> None:
        super().__init__()
        if model is None:
            model, chain, path = self._load_default(cache_dir)
        else:
            chain, path = self._load(model, cache_dir)
        self.model, self.urdf_path, self._chain = model, path, chain.to(dtype=dtype)
        self.joint_names: List[str] = list(self._chain.get_joint_parameter_names())
        if tuple(self.joint_names) != ARM_JOINTS:
            raise ValueError(f"{model}: expected the joints {ARM_JOINTS}, got {tuple(self.joint_names)}")
        lower, upper = self._chain.get_joint_limits()
        self.register_buffer("lower", torch.tensor(lower, dtype=dtype))
        self.register_buffer("upper", torch.tensor(upper, dtype=dtype))
        self.register_buffer("nominal", torch.tensor([math.radians(v) for v in NOMINAL_POSTURE_DEG], dtype=dtype))

    @staticmethod
    def _load(model: str, cache_dir) -> Tuple[pk.SerialChain, pathlib.Path]:
        path = resolve_robot_urdf(model, cache_dir)
        try:
            chain = _build_chain(path.read_bytes())
        except (KeyError, ValueError, AttributeError) as error:
            raise ValueError(f"{model}: no chain {_ROOT} -> {_PALM} in its URDF ({error})") from None
        return chain, path

    def _load_default(self, cache_dir) -> Tuple[str, pk.SerialChain, pathlib.Path]:
        problems = []
        for model in (DEFAULT_ROBOT, *_FALLBACKS):
            try:
                chain, path = self._load(model, cache_dir)
            except (ValueError, OSError) as error:
                problems.append(f"{model}: {error}")
                continue
            if problems:
                warnings.warn(f"the default robot {DEFAULT_ROBOT} did not load ({problems[0]}); using {model}")
            return model, chain, path
        raise ValueError("no iCub arm model loads: " + "; ".join(problems))

    def _apply(self, fn, *args, **kwargs):
        result = super()._apply(fn, *args, **kwargs)
        self._chain = self._chain.to(dtype=self.lower.dtype, device=self.lower.device)
        return result

    @property
    def num_joints(self) -> int:
        """10."""
        return len(self.joint_names)

    def _joints(self, joints: torch.Tensor) -> torch.Tensor:
        joints = torch.as_tensor(joints, dtype=self.lower.dtype, device=self.lower.device)
        if joints.dim() == 0 or joints.shape[-1] != self.num_joints:
            raise ValueError(f"joints must have {self.num_joints} columns, got shape {tuple(joints.shape)}")
        return joints.reshape(-1, self.num_joints)

    def forward(self, joints: torch.Tensor) -> torch.Tensor:
        """Palm frames in the root frame: ``T_root_palm(q) = Π_j T_origin_j · Rot(axis_j, q_j)``.

        Args:
            joints: ``B x 10`` (or ``10``) angles in radians, ``joint_names`` order.

        Returns:
            ``B x 4 x 4``.
        """
        return self._chain.forward_kinematics(self._joints(joints)).get_matrix()

    def jacobian(self, joints: torch.Tensor, frame: str = "palm") -> torch.Tensor:
        """Geometric Jacobian of the palm frame, ``B x 6 x 10``, rows ``(v, ω)``.

        ``frame="root"``: ``ṗ = J_v q̇`` and ``ω = J_ω q̇`` in the root frame (pytorch-kinematics).
        ``frame="palm"`` (body Jacobian): the same twist in the palm's own axes,
        ``J_b = diag(Rᵀ, Rᵀ) J``, so that ``T(q + δq) ≈ T(q) · exp((J_b δq)^)``.

        Raises:
            ValueError: an unknown ``frame``.
        """
        if frame not in ("palm", "root"):
            raise ValueError(f"frame must be 'palm' or 'root', got {frame!r}")
        joints = self._joints(joints)
        jac, pose = self._chain.jacobian(joints, ret_eef_pose=True)
        if frame == "root":
            return jac
        rotation_t = pose[:, :3, :3].transpose(-1, -2)
        return torch.cat([rotation_t @ jac[:, :3], rotation_t @ jac[:, 3:]], dim=1)

    def inverse_kinematics(self, target: torch.Tensor, initial: Optional[torch.Tensor] = None, iterations: int = 50,
                           damping: float = 0.05, tolerance: float = 1e-9) -> Tuple[torch.Tensor, torch.Tensor]:
        """Damped least squares, batched: joints that put the palm at ``target``.

        ``e = (p* − p, vee(R* Rᵀ − R R*ᵀ)/2)`` in the root frame,
        ``δq = Jᵀ (J Jᵀ + λ² I)⁻¹ e``, ``q ← clamp(q + δq, lower, upper)``; the rotation error
        is the exact angle for small errors, bounded for large ones (a safe DLS step).

        Args:
            target: ``B x 4 x 4`` (or ``4 x 4``) palm frames in the root frame.
            initial: ``B x 10`` or ``10`` start (default: the nominal posture).
            iterations: most DLS steps.
            damping: λ (m; the rotation part is in rad, so λ weighs 1 rad as 1 m).
            tolerance: stop once every ``|e|²`` is below it.

        Returns:
            ``(q: B x 10, residual: B)``, ``residual = |e|`` at ``q`` (m / rad mixed, as ``e``).
        """
        target = torch.as_tensor(target, dtype=self.lower.dtype, device=self.lower.device).reshape(-1, 4, 4)
        start = self.nominal if initial is None else initial
        q = self._joints(start).expand(target.shape[0], -1).clone()
        eye = torch.eye(6, dtype=q.dtype, device=q.device)

        def error(pose: torch.Tensor) -> torch.Tensor:
            rotation = target[:, :3, :3] @ pose[:, :3, :3].transpose(-1, -2)
            return torch.cat([target[:, :3, 3] - pose[:, :3, 3], _skew_vee(rotation)], dim=-1)

        for _ in range(int(iterations)):
            jac, pose = self._chain.jacobian(q, ret_eef_pose=True)
            e = error(pose)
            if bool(((e * e).sum(-1) < tolerance).all()):
                break
            step = jac.transpose(-1, -2) @ torch.linalg.solve(jac @ jac.transpose(-1, -2) + damping ** 2 * eye,
                                                              e.unsqueeze(-1))
            q = torch.maximum(torch.minimum(q + step.squeeze(-1), self.upper), self.lower)
        return q, error(self.forward(q)).norm(dim=-1)

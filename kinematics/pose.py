"""Hand placement from normalised grasp parameters, relative to a facet of an object's OBB.

As in the paper (and Simox's grasp planner), the palm is parallel to one facet of the object's
oriented bounding box at a fixed stand-off, the thumb points along one of the four in-plane
directions of that facet (towards a neighbouring facet), and the optimiser moves the hand by
normalised offsets: ``(dx, dy)`` across the facet, optionally ``dz`` along its normal and the
angles ``(rx, ry, rz)`` about the palm frame's axes, each in ``[0, 1]`` with 0.5 the neutral pose.
The map is affine in the parameters and continues beyond ``[0, 1]``: a pose the input noise
pushes past the parameter box still exists and is simulated (the "extend" boundary model).
"""

from __future__ import annotations

import math
from typing import Any, Optional

import numpy as np
import torch
from pytorch_kinematics.transforms import euler_angles_to_matrix
from torch import nn

__all__ = ["GraspPose", "PARAM_NAMES", "facet_geometry"]

#: Parameter order; ``dims`` takes the first ``dims`` of them.
PARAM_NAMES = ("dx", "dy", "dz", "rx", "ry", "rz")


def facet_geometry(obb: Any, facet: int) -> dict:
    """Read facet ``facet`` of an OBB-like object into plain floats/lists.

    Accepts anything with ``facet(i)`` returning an object or mapping with ``center``, ``normal``,
    ``u_axis``, ``v_axis``, ``half_u`` and ``half_v`` (as ``simulators.objects.bounding_box.OrientedBoundingBox``).

    Raises:
        ValueError: if ``facet`` is not in 0..5.
    """
    if isinstance(facet, bool) or not isinstance(facet, int) or not 0 <= facet <= 5:
        raise ValueError(f"facet must be an integer in 0..5, got {facet!r}")
    data = obb.facet(facet)
    get = data.__getitem__ if isinstance(data, dict) else lambda key: getattr(data, key)
    keys = ("center", "normal", "u_axis", "v_axis", "half_u", "half_v")
    return {key: torch.tensor(np.array(get(key), dtype=np.float64)) for key in keys}


class GraspPose(nn.Module):
    """Normalised parameters ``B x dims`` -> hand base poses ``B x 4 x 4`` in the object frame.

    With ``(dx, dy, dz, rx, ry, rz)`` (missing trailing ones at their neutral 0.5):

    ``p = c + (2dx−1)·r_u·u + (2dy−1)·r_v·v + (standoff + (2dz−1)·dz_range)·n``, with ``r`` the
    facet's half extents ``h`` except along the thumb's axis, ``max(h − inset, h / 4)``,
    ``R = R₀ · Rx(θx) Ry(θy) Rz(θz)`` with ``θ = (2r−1)·angle_range`` and
    ``R₀ = [(−t)×n, −t, n]`` (hand x, y, z axes: the palm, facing hand −z, looks into the facet and
    the thumb, on hand −y, points along ``t``), and ``T_base = [R, p; 0, 1] · T_base_grasp⁻¹``,
    where the grasp centre ``T_base_grasp`` is the palm frame moved by ``(reach, lateral, 0)``
    along hand x and y: the palm-skin point placed at ``(dx, dy)`` on the facet.

    Args:
        center, normal, u_axis, v_axis: facet centre and outward normal, in-plane axes (3,).
        half_u, half_v: the facet's half extents along ``u_axis`` and ``v_axis`` (m).
        palm_offset: ``4 x 4`` palm frame in the hand base frame (``HandKinematics.palm_frame``).
        thumb: 0..3, the thumb direction ``t`` among ``(u, v, −u, −v)``.
        dims: number of parameters, 2..6.
        standoff: distance (m) from the facet plane to the palm's skin at ``dz = 0.5``.
        dz_range: half range (m) of the stand-off change ``dz`` gives.
        angle_range: half range (rad) of the angles, π/4 as in the authors' code.
        reach: grasp centre offset (m) from the palm centre along hand x (the fingers).
        lateral: grasp centre offset (m) from the palm centre along hand y.
        inset: how far (m) the grasp centre's range keeps inside the facet's edges along the
            thumb's axis, the one the fingers spread along (0: the whole facet, the paper's). The
            range never shrinks below the facet's middle quarter, so that a facet narrower than
            the fingers still leaves a parameter to search and to map the pose noise to.
    """

    def __init__(self, center, normal, u_axis, v_axis, half_u: float, half_v: float,
                 palm_offset: torch.Tensor, thumb: int = 0, dims: int = 2, standoff: float = 0.02,
                 dz_range: float = 0.02, angle_range: float = math.pi / 4, reach: float = 0.0,
                 lateral: float = 0.0, inset: float = 0.0) -> None:
        super().__init__()
        if isinstance(dims, bool) or not isinstance(dims, int) or not 2 <= dims <= 6:
            raise ValueError(f"dims must be an integer in 2..6, got {dims!r}")
        if isinstance(thumb, bool) or not isinstance(thumb, int) or not 0 <= thumb <= 3:
            raise ValueError(f"thumb must be an integer in 0..3, got {thumb!r}")
        if not standoff >= 0 or not dz_range >= 0 or not angle_range >= 0 or not inset >= 0:
            raise ValueError("standoff, dz_range, angle_range and inset must be non-negative")
        as64 = lambda value: torch.as_tensor(value, dtype=torch.float64).clone()  # noqa: E731
        normal, u_axis, v_axis = as64(normal), as64(u_axis), as64(v_axis)
        thumb_dir = (u_axis, v_axis, -u_axis, -v_axis)[thumb]
        y_axis = -thumb_dir
        rotation = torch.stack([torch.linalg.cross(y_axis, normal), y_axis, normal], dim=1)
        self.dims, self.thumb = dims, thumb
        self.standoff, self.dz_range, self.angle_range = float(standoff), float(dz_range), float(angle_range)
        self.register_buffer("center", as64(center))
        self.register_buffer("normal", normal)
        self.register_buffer("u_axis", u_axis)
        self.register_buffer("v_axis", v_axis)
        self.inset = float(inset)
        half = [float(half_u), float(half_v)]
        half[thumb % 2] = max(half[thumb % 2] - self.inset, 0.25 * half[thumb % 2])  # inset 0: h exactly
        self.register_buffer("half_ranges", as64(half))
        self.register_buffer("rotation0", rotation)
        grasp_frame = as64(palm_offset)
        grasp_frame[0, 3] += reach
        grasp_frame[1, 3] += lateral
        self.reach, self.lateral = float(reach), float(lateral)
        self.register_buffer("grasp_inverse", torch.linalg.inv(grasp_frame))

    @classmethod
    def from_obb(cls, obb: Any, facet: int = 0, thumb: int = 0, dims: int = 2,
                 palm_offset: Optional[torch.Tensor] = None, **kwargs) -> "GraspPose":
        """Build from ``obb.facet(facet)`` (see ``facet_geometry``); other kwargs as ``__init__``."""
        if palm_offset is None:
            from .hand import HandKinematics  # only here: building the hand reads its meshes
            palm_offset = HandKinematics().palm_frame
        return cls(**facet_geometry(obb, facet), palm_offset=palm_offset, thumb=thumb, dims=dims, **kwargs)

    @property
    def thumb_direction(self) -> torch.Tensor:
        """The thumb direction ``t`` in the object frame, ``(3,)``."""
        return -self.rotation0[:, 1]

    def full_params(self, params: torch.Tensor) -> torch.Tensor:
        """Validate ``B x dims`` (or ``dims``) params and pad them to ``B x 6`` with 0.5.

        Raises:
            ValueError: naming ``params`` if its width is not ``dims`` or it is not finite (values
                beyond [0, 1] are poses beyond the parameter box, continued affinely).
        """
        params = torch.as_tensor(params, dtype=self.center.dtype, device=self.center.device)
        if params.dim() == 0 or params.shape[-1] != self.dims or params.dim() > 2:
            raise ValueError(f"params must have shape (B, {self.dims}) or ({self.dims},), got {tuple(params.shape)}")
        params = params.reshape(-1, self.dims)
        if not torch.isfinite(params).all():
            raise ValueError("params must be finite (it contains NaN or inf)")
        pad = params.new_full((params.shape[0], 6 - self.dims), 0.5)
        return torch.cat([params, pad], dim=1)

    def palm_poses(self, params: torch.Tensor) -> torch.Tensor:
        """Grasp-centre frames ``B x 4 x 4`` in the object frame for params ``B x dims``: ``[R, p; 0, 1]``
        above (the palm frame itself when ``reach = lateral = 0``)."""
        full = 2.0 * self.full_params(params) - 1.0
        offset = (full[:, :1] * self.half_ranges[0] * self.u_axis + full[:, 1:2] * self.half_ranges[1] * self.v_axis
                  + (self.standoff + full[:, 2:3] * self.dz_range) * self.normal)
        poses = torch.zeros(full.shape[0], 4, 4, dtype=full.dtype, device=full.device)
        poses[:, :3, :3] = self.rotation0 @ euler_angles_to_matrix(full[:, 3:] * self.angle_range, "XYZ")
        poses[:, :3, 3] = self.center + offset
        poses[:, 3, 3] = 1.0
        return poses

    def forward(self, params: torch.Tensor) -> torch.Tensor:
        """Hand base poses ``B x 4 x 4`` in the object frame: ``T_base = T_grasp · T_base_grasp⁻¹``."""
        return self.palm_poses(params) @ self.grasp_inverse

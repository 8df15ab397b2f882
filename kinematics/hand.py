"""Forward kinematics of the iCub left hand (``left_hand_mk3`` from ``icub-models``).

The URDF shipped by ``icub-models`` names its meshes ``package://iCub/...``. We write a copy
with those paths made absolute (resolved against the installed package's ``share`` folder) to a
user cache folder, so that PyBullet and pytorch-kinematics read the very same file and nothing
depends on the source tree.

Base-frame conventions (checked against the meshes in ``tests/kinematics/test_hand.py``): the
fingers point along +x, spread along y with the thumb on the −y side, and flex towards −z, so the
palm faces −z and the approach direction is ``(0, 0, -1)``.
"""

from __future__ import annotations

import hashlib
import os
import pathlib
import tempfile
import xml.etree.ElementTree as ET
from typing import Dict, List, Optional, Tuple

import numpy as np
import pytorch_kinematics as pk
import torch
import trimesh
from torch import nn

__all__ = [
    "FINGERS",
    "HandKinematics",
    "link_meshes",
    "resolve_hand_urdf",
]

#: Fingers of the mk3 hand (no ring finger), in the order used by the synergies.
FINGERS: Tuple[str, ...] = ("thumb", "index", "medium", "pinky")

_PALM_LINK = "l_hand_palm_link"
_FINGERTIP_LINKS = {f: f"l_hand_{f}_fingertip_link" for f in FINGERS}


def _cache_dir() -> pathlib.Path:
    """The folder the resolved URDF goes to: ``$UBOTORCH_CACHE``, else the user cache, else tmp."""
    env = os.environ.get("UBOTORCH_CACHE")
    if env:
        return pathlib.Path(env)
    base = os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache")
    path = pathlib.Path(base) / "ubotorch"
    try:
        path.mkdir(parents=True, exist_ok=True)
        return path
    except OSError:
        return pathlib.Path(tempfile.gettempdir()) / "ubotorch"


def resolve_hand_urdf(model: str = "left_hand_mk3", cache_dir: Optional[os.PathLike] = None) -> pathlib.Path:
    """Write a copy of an ``icub-models`` URDF with absolute mesh paths and return its path.

    ``package://X`` becomes ``<share>/X`` where ``<share>`` is the folder holding ``iCub/``.
    The file name carries a hash of the content, so concurrent processes never read a half
    written file (each writes to a temporary name and renames atomically).

    Args:
        model: robot name known to ``icub_models.get_model_file``.
        cache_dir: where to write; defaults to ``$UBOTORCH_CACHE`` or ``~/.cache/ubotorch``.

    Returns:
        Path of the resolved URDF.

    Raises:
        FileNotFoundError: if the model or one of its meshes is not installed.
    """
    import icub_models  # imported here: only this function needs the package layout

    source = pathlib.Path(icub_models.get_model_file(model))
    share = icub_models.get_models_path().parent.parent
    text = source.read_text()
    text = text.replace("package://", str(share) + os.sep)
    for mesh in ET.fromstring(text).iter("mesh"):
        if not pathlib.Path(mesh.get("filename")).is_file():
            raise FileNotFoundError(f"mesh {mesh.get('filename')} of {model} is missing")
    return write_cached_urdf(text, model, cache_dir)


def write_cached_urdf(text: str, model: str, cache_dir: Optional[os.PathLike] = None) -> pathlib.Path:
    """Write a resolved URDF once per content: ``<cache>/<model>_<hash>.urdf``, atomically.

    The name carries a hash of the text, so concurrent processes never read a half-written file
    (each writes a temporary file and renames it).
    """
    folder = pathlib.Path(cache_dir) if cache_dir is not None else _cache_dir()
    folder.mkdir(parents=True, exist_ok=True)
    target = folder / f"{model}_{hashlib.sha1(text.encode()).hexdigest()[:12]}.urdf"
    if not target.is_file():
        fd, tmp = tempfile.mkstemp(dir=folder, suffix=".urdf")
        with os.fdopen(fd, "w") as handle:
            handle.write(text)
        os.replace(tmp, target)
    return target


def link_meshes(urdf_text: str) -> Dict[str, trimesh.Trimesh]:
    """Collision mesh of every link, expressed in the link's URDF frame."""
    meshes = {}
    for link in ET.fromstring(urdf_text).iter("link"):
        collision = link.find("collision")
        if collision is None or collision.find("geometry/mesh") is None:
            continue
        node = collision.find("geometry/mesh")
        mesh = trimesh.load(node.get("filename"), force="mesh")
        mesh.apply_scale([float(s) for s in node.get("scale", "1 1 1").split()])
        origin = collision.find("origin")
        if origin is not None:
            xyz = [float(v) for v in origin.get("xyz", "0 0 0").split()]
            rpy = [float(v) for v in origin.get("rpy", "0 0 0").split()]
            mesh.apply_transform(trimesh.transformations.compose_matrix(angles=rpy, translate=xyz))
        meshes[link.get("name")] = mesh
    return meshes


class HandKinematics(nn.Module):
    """Batched forward kinematics of the iCub left hand.

    ``T_base_link = forward(q)[link]``: the URDF frame of every link in the hand base frame
    (the palm link's frame), for a batch of joint vectors.

    Attributes:
        urdf_path: the resolved URDF (absolute mesh paths), loadable by PyBullet as it is.
        joint_names: the 11 revolute joints in tensor order.
        link_names: every link, the palm (base) first.
        lower, upper: joint limits, buffers of shape ``(11,)``.
        palm_offset: ``4 x 4`` buffer, the palm frame in the base frame (origin at the centre of
            the palm's skin, axes as the base).
        approach: ``(3,)`` buffer, the palm normal in the base frame, ``(0, 0, -1)``.
        tip_offsets: ``4 x 3`` buffer, the tip point of each finger (``FINGERS`` order) in its
            fingertip link frame.
        link_radii: ``{link: r}``, the largest distance from the link's origin to its mesh.
    """

    def __init__(self, model: str = "left_hand_mk3", cache_dir: Optional[os.PathLike] = None,
                 dtype: torch.dtype = torch.float64) -> None:
        super().__init__()
        self.urdf_path = resolve_hand_urdf(model, cache_dir)
        text = self.urdf_path.read_text()
        self._chain = pk.build_chain_from_urdf(text.encode()).to(dtype=dtype)
        self.joint_names: List[str] = list(self._chain.get_joint_parameter_names())
        self.link_names: List[str] = list(self._chain.get_link_names())
        lower, upper = self._chain.get_joint_limits()
        self.register_buffer("lower", torch.tensor(lower, dtype=dtype))
        self.register_buffer("upper", torch.tensor(upper, dtype=dtype))

        meshes = link_meshes(text)
        palm = meshes[_PALM_LINK]
        # The palm's skin is the set of faces looking along the approach direction; its area
        # weighted centroid (x, y) at the lowest z is where an object meets the palm.
        down = palm.face_normals[:, 2] < -0.9
        weights = palm.area_faces[down]
        centre = (palm.triangles_center[down] * weights[:, None]).sum(0) / weights.sum()
        offset = np.eye(4)
        offset[:3, 3] = [centre[0], centre[1], palm.vertices[:, 2].min()]
        self.register_buffer("palm_offset", torch.tensor(offset, dtype=dtype))
        self.register_buffer("approach", torch.tensor([0.0, 0.0, -1.0], dtype=dtype))
        # Every finger chain extends along its links' +x; the tip is the mesh's farthest point.
        tips = []
        for finger in FINGERS:
            vertices = meshes[_FINGERTIP_LINKS[finger]].vertices
            tips.append(vertices[np.argmax(vertices[:, 0])])
        self.register_buffer("tip_offsets", torch.tensor(np.array(tips), dtype=dtype))
        #: Largest distance (m) from each link's frame origin to its collision mesh (a bound on
        #: how far a point of that link moves per radian of its joint; used by the simulator).
        self.link_radii: Dict[str, float] = {
            name: float(np.linalg.norm(mesh.vertices, axis=1).max()) for name, mesh in meshes.items()}

    @property
    def joint_limits(self) -> Tuple[torch.Tensor, torch.Tensor]:
        """``(lower, upper)`` joint limits, each of shape ``(11,)``."""
        return self.lower, self.upper

    @property
    def num_joints(self) -> int:
        """Number of actuated joints (11)."""
        return len(self.joint_names)

    @property
    def palm_link(self) -> str:
        """Name of the base (palm) link."""
        return _PALM_LINK

    @property
    def fingertip_links(self) -> Dict[str, str]:
        """Fingertip link name of each finger."""
        return dict(_FINGERTIP_LINKS)

    @property
    def palm_frame(self) -> torch.Tensor:
        """``4 x 4`` palm frame in the base frame: ``T_base_palm`` (constant: the palm is rigid)."""
        return self.palm_offset

    @property
    def approach_direction(self) -> torch.Tensor:
        """Unit palm normal in the base frame, ``(3,)``: the direction the hand approaches along."""
        return self.approach

    def _apply(self, fn, *args, **kwargs):
        # Keep the pytorch-kinematics chain (not an nn.Module) on the buffers' dtype and device.
        result = super()._apply(fn, *args, **kwargs)
        self._chain = self._chain.to(dtype=self.lower.dtype, device=self.lower.device)
        return result

    def forward(self, joints: torch.Tensor) -> Dict[str, torch.Tensor]:
        """Every link's URDF frame in the base frame.

        ``T_base_link(q) = Π_j T_origin_j · Rot(axis_j, q_j)`` along the chain to the link.

        Args:
            joints: ``B x 11`` (or ``11``) joint angles in radians, ``joint_names`` order.

        Returns:
            ``{link name: B x 4 x 4}`` homogeneous transforms.
        """
        joints = torch.as_tensor(joints, dtype=self.lower.dtype, device=self.lower.device)
        if joints.shape[-1] != self.num_joints:
            raise ValueError(f"joints must have {self.num_joints} columns, got shape {tuple(joints.shape)}")
        batch = joints.reshape(-1, self.num_joints)
        frames = self._chain.forward_kinematics(batch)
        return {name: frames[name].get_matrix() for name in self.link_names}

    def fingertip_frames(self, joints: torch.Tensor) -> Dict[str, torch.Tensor]:
        """Frame at each fingertip's tip point, oriented as its fingertip link.

        ``T_base_tip = T_base_fingertip_link · Trans(tip_offset)``.

        Args:
            joints: ``B x 11`` joint angles.

        Returns:
            ``{finger: B x 4 x 4}`` for the fingers in ``FINGERS``.
        """
        frames = self.forward(joints)
        result = {}
        for i, finger in enumerate(FINGERS):
            link = frames[_FINGERTIP_LINKS[finger]]
            tip = link.clone()
            tip[:, :3, 3] = link[:, :3, 3] + link[:, :3, :3] @ self.tip_offsets[i]
            result[finger] = tip
        return result

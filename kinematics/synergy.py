"""Power-grasp synergy: one closure value per finger drives all of that finger's flexion joints.

This is how the paper closes the hand (Simox's power grasp): each finger's flexion joints move
together, each in proportion to its range, while the thumb's opposition is preset before the
approach and the index adduction stays fixed.
"""

from __future__ import annotations

from typing import Dict, List, Sequence

import torch
from torch import nn

from .hand import FINGERS, HandKinematics

__all__ = ["PowerGrasp"]

_FLEXION = {
    "thumb": ("l_hand_thumb_proximal_joint", "l_hand_thumb_distal_joint"),
    "index": ("l_hand_index_proximal_joint", "l_hand_index_distal_joint"),
    "medium": ("l_hand_medium_proximal_joint", "l_hand_medium_distal_joint"),
    "pinky": ("l_hand_pinky_proximal_joint", "l_hand_pinky_distal_joint"),
}


class PowerGrasp(nn.Module):
    """Map per-finger closures ``c ∈ [0, 1]^4`` (``FINGERS`` order) to the 11 joint angles.

    ``q_j = lower_j + c_f(j) · (upper_j − lower_j)`` for flexion joints ``j`` of finger ``f``;
    the other joints keep their preset value (thumb opposition and rotation, index adduction).

    Args:
        hand: the kinematics whose joint names and limits are used.
        opposition: ``l_hand_metacarpus_joint`` angle (rad), swinging the thumb under the palm.
        thumb_rotation: ``l_hand_thumb_rotation_joint`` angle (rad).
        adduction: ``l_hand_index_adduction_joint`` angle (rad).

    Attributes:
        preset: ``(11,)`` buffer, the joint vector at zero closure.
        span: ``(11,)`` buffer, ``upper − lower`` on flexion joints, 0 elsewhere.
        assignment: ``4 x 11`` buffer, 1 where joint ``j`` belongs to finger ``f``'s flexion.
    """

    def __init__(self, hand: HandKinematics, opposition: float = 1.2, thumb_rotation: float = 0.0,
                 adduction: float = 0.0) -> None:
        super().__init__()
        names = hand.joint_names
        lower, upper = hand.joint_limits
        preset = lower.clone()
        for name, value in (("l_hand_metacarpus_joint", opposition),
                            ("l_hand_thumb_rotation_joint", thumb_rotation),
                            ("l_hand_index_adduction_joint", adduction)):
            index = names.index(name)
            if not float(lower[index]) <= value <= float(upper[index]):
                raise ValueError(f"{name.split('_joint')[0].split('l_hand_')[1]}={value} outside the "
                                 f"joint limits [{float(lower[index]):.4f}, {float(upper[index]):.4f}]")
            preset[index] = value
        assignment = torch.zeros(len(FINGERS), len(names), dtype=lower.dtype)
        for f, finger in enumerate(FINGERS):
            for name in _FLEXION[finger]:
                assignment[f, names.index(name)] = 1.0
        self.register_buffer("preset", preset)
        self.register_buffer("span", (upper - lower) * assignment.sum(0))
        self.register_buffer("assignment", assignment)
        self.joint_names: List[str] = list(names)

    @property
    def fingers(self) -> Sequence[str]:
        """Finger names in closure order."""
        return FINGERS

    def finger_joints(self) -> Dict[str, List[int]]:
        """Indices (into the 11-vector) of each finger's flexion joints."""
        return {f: [j for j in range(len(self.joint_names)) if self.assignment[i, j] > 0]
                for i, f in enumerate(FINGERS)}

    def closure_step(self, step: float) -> torch.Tensor:
        """Closure increment per finger that moves its widest-range joint by ``step`` radians.

        ``Δc_f = step / max_{j ∈ f} (upper_j − lower_j)``.

        Returns:
            ``(4,)`` tensor of closure increments.
        """
        widest = (self.assignment * self.span).amax(dim=1)
        return step / widest

    def forward(self, closure: torch.Tensor) -> torch.Tensor:
        """Joint angles for per-finger closures.

        ``q = preset + (closure @ assignment) ⊙ span``.

        Args:
            closure: ``B x 4`` (or ``4``; or ``B x 1`` for one value shared by all fingers) in [0, 1].

        Returns:
            ``B x 11`` joint angles.

        Raises:
            ValueError: if ``closure`` has the wrong width or leaves [0, 1] or is NaN.
        """
        closure = torch.as_tensor(closure, dtype=self.preset.dtype, device=self.preset.device)
        closure = closure.reshape(-1, closure.shape[-1]) if closure.dim() else closure.reshape(1, 1)
        if closure.shape[-1] not in (1, len(FINGERS)):
            raise ValueError(f"closure must have 1 or {len(FINGERS)} columns, got {tuple(closure.shape)}")
        if torch.isnan(closure).any() or (closure < 0).any() or (closure > 1).any():
            raise ValueError("closure must lie in [0, 1] (no NaN)")
        closure = closure.expand(-1, len(FINGERS))
        return self.preset + (closure @ self.assignment) * self.span

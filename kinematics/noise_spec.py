"""The text form of a physical pose-noise model (``--noise``), parsed without importing torch.

Grammar (units required, case-insensitive):

- ``joints:0.5deg``: independent encoder noise of 0.5 degrees (standard deviation) on each of
  the 10 arm joints (torso 3, arm 7); ``joints:0.3,0.3,0.3,0.5,0.5,0.5,0.5,1,1,1deg`` gives one
  value per joint (``kinematics.arm.ARM_JOINTS`` order); ``rad`` instead of ``deg`` is accepted.
- ``palm:2mm,1deg``: noise of the palm pose itself, in the palm frame: 2 mm along each axis and
  1 degree about each axis, independent (a full 6 x 6 matrix is given in code,
  ``kinematics.noise.PalmNoise``).
"""
from __future__ import annotations

import dataclasses
import math
import re
from typing import Any, Dict, Tuple

__all__ = ["NUM_ARM_JOINTS", "NoiseSpec", "parse_noise"]

NUM_ARM_JOINTS = 10
_NUMBER = r"[0-9]*\.?[0-9]+(?:e[-+]?[0-9]+)?"


@dataclasses.dataclass(frozen=True)
class NoiseSpec:
    """A parsed ``--noise``.

    Attributes:
        kind: ``"joints"`` or ``"palm"``.
        joint_std_deg: 1 or 10 joint standard deviations (degrees), for ``"joints"``.
        palm_mm: translation standard deviation (mm) per palm axis, for ``"palm"``.
        palm_deg: rotation standard deviation (degrees) per palm axis, for ``"palm"``.
        text: the string it was parsed from.
    """

    kind: str
    joint_std_deg: Tuple[float, ...] = ()
    palm_mm: float = 0.0
    palm_deg: float = 0.0
    text: str = ""

    def to_dict(self) -> Dict[str, Any]:
        """JSON form (``result.json``)."""
        if self.kind == "joints":
            return {"model": "joints", "spec": self.text, "joint_std_deg": list(self.joint_std_deg)}
        return {"model": "palm", "spec": self.text, "palm_std_mm": self.palm_mm, "palm_std_deg": self.palm_deg}


def _positive(values, what: str):
    for value in values:
        if not math.isfinite(value) or value <= 0:
            raise ValueError(f"{what} must be positive and finite, got {value:g}")


def parse_noise(text: str) -> NoiseSpec:
    """Parse ``joints:<s>deg``, ``joints:<s1>,...,<s10>deg`` (or ``rad``) or ``palm:<t>mm,<r>deg``.

    Raises:
        ValueError: a one-line message saying what is wrong (the caller names the option).
    """
    if not isinstance(text, str):
        raise ValueError(f"must be a string, got {type(text).__name__}")
    spec = text.strip().lower().replace(" ", "")
    kind, _, body = spec.partition(":")
    if kind == "joints":
        match = re.fullmatch(rf"(-?{_NUMBER}(?:,-?{_NUMBER})*)(deg|rad)", body)
        if not match:
            raise ValueError("must read joints:<std>deg or joints:<s1>,...,<s10>deg (or rad)")
        values = [float(v) for v in match.group(1).split(",")]
        if len(values) not in (1, NUM_ARM_JOINTS):
            raise ValueError(f"joints needs 1 or {NUM_ARM_JOINTS} standard deviations, got {len(values)}")
        if match.group(2) == "rad":
            values = [math.degrees(v) for v in values]
        _positive(values, "a joint standard deviation")
        return NoiseSpec("joints", joint_std_deg=tuple(values), text=text)
    if kind == "palm":
        match = re.fullmatch(rf"(-?{_NUMBER})mm,(-?{_NUMBER})deg", body)
        if not match:
            raise ValueError("must read palm:<t>mm,<r>deg (e.g. palm:2mm,1deg)")
        mm, deg = float(match.group(1)), float(match.group(2))
        _positive([mm, deg], "a palm standard deviation")
        return NoiseSpec("palm", palm_mm=mm, palm_deg=deg, text=text)
    raise ValueError("must start with joints: or palm: (e.g. joints:0.5deg, palm:2mm,1deg)")

"""The record of one lift-and-shake trial, the same for every physics engine."""

from __future__ import annotations

import dataclasses
import math
from typing import Any, Dict, Optional, Sequence, Set, Tuple

import numpy as np
from scipy.spatial.transform import Rotation

__all__ = ["DynamicOutcome", "moved", "picture_steps", "pose_matrix", "unsimulated"]


@dataclasses.dataclass(frozen=True)
class DynamicOutcome:
    """One lift-and-shake trial.

    Attributes:
        held: the object touches the hand at the end and its centre of mass moved less than the
            threshold in the palm frame from the end of closing.
        displacement: the slip: that movement (m) at the end, or at the early stop once the object
            fell out (then at least five thresholds); NaN if not simulated.
        rotation: the object's rotation (deg) in the palm frame over the same time (NaN: not measured).
        settle: the part of the slip made while the grip rests on the table before the lift (m).
        in_contact: the object touched the hand at the end.
        lifted: how far (m) the hand's base rose from its grasp pose by the end; NaN if not simulated.
        quality, force_closure, num_contacts: the static grasp's (what the BO loop saw).
        collided_at_approach: the open hand intersected the object: not simulated, not held.
        error: why the trial could not be simulated (``None``: it was).
        seconds: wall time of the trial (s).
        ended_at: simulated time (s) at which the trial stopped, closing included.
        closing_time: how long (s) the fingers took to stop.
        lift_force: ``(3,)`` the hand's net contact force on the object in the world frame, in
            weights ``m g``, averaged over the first 0.1 s after closing in which the object
            no longer touches the table (``None``: it never left it); about ``(0, 0, 1 + a/g)``
            at lift-off when no squeeze is stored.
    """

    held: bool
    displacement: float
    rotation: float
    settle: float
    in_contact: bool
    lifted: float
    quality: float
    force_closure: bool
    num_contacts: int
    collided_at_approach: bool = False
    error: Optional[str] = None
    seconds: float = 0.0
    ended_at: float = 0.0
    closing_time: float = math.nan
    lift_force: Optional[Tuple[float, float, float]] = None

    def to_dict(self) -> Dict[str, Any]:
        """JSON form (NaN and infinity become ``None``)."""
        out = {k: (None if isinstance(v, float) and not math.isfinite(v) else v)
               for k, v in dataclasses.asdict(self).items()}
        if out["lift_force"] is not None:
            out["lift_force"] = [float(v) for v in out["lift_force"]]
        return out


def unsimulated(result=None, *, error: Optional[str] = None, seconds: float = 0.0) -> DynamicOutcome:
    """The outcome of a trial that could not be simulated (an error, or an approach collision).

    Args:
        result: the static ``GraspResult`` (``None``: the static grasp itself failed).
        error: why (``None``: the open hand intersected the object).
        seconds: wall time spent.
    """
    static = (dict(quality=0.0, force_closure=False, num_contacts=0) if result is None else
              dict(quality=float(result.quality), force_closure=bool(result.force_closure),
                   num_contacts=int(result.num_contacts)))
    return DynamicOutcome(False, math.nan, math.nan, math.nan, False, math.nan,
                          collided_at_approach=error is None and result is not None, error=error, seconds=seconds,
                          **static)


def pose_matrix(position: Sequence[float], quaternion: Sequence[float]) -> np.ndarray:
    """``4 x 4`` pose of a position and an ``[x, y, z, w]`` quaternion."""
    pose = np.eye(4)
    pose[:3, :3] = Rotation.from_quat(quaternion).as_matrix()
    pose[:3, 3] = position
    return pose


def moved(reference: np.ndarray, now: np.ndarray) -> Tuple[float, float]:
    """Translation (m) and rotation (deg) from pose ``reference`` to pose ``now`` (``4 x 4``)."""
    rotation = Rotation.from_matrix(reference[:3, :3].T @ now[:3, :3]).magnitude()
    return float(np.linalg.norm(now[:3, 3] - reference[:3, 3])), float(np.degrees(rotation))


def picture_steps(protocol, frames: int, closed: Optional[int] = None) -> Set[int]:
    """The steps at which a pictured trial takes its ``frames`` pictures (either engine's validator).

    Evenly spread over the longest trial (all of ``close_time``, then ``duration``); once the
    fingers have stopped after ``closed`` steps, the steps after the closing move back by the
    closing time left unused, so the pictures still reach the end of the trial.
    """
    if not frames:
        return set()
    dt = protocol.time_step
    total = int(round((protocol.close_time + protocol.duration) / dt))
    steps = set(np.linspace(0, total, frames).round().astype(int).tolist())
    return steps if closed is None else {k - (int(round(protocol.close_time / dt)) - closed) for k in steps}

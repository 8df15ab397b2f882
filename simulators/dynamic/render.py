"""A picture strip of one lift-and-shake trial (``simulators.dynamic.validator``): a person sees it hold or slip.

The camera is the static grasp picture's (``simulators.grasp.render.camera_for``: from the side, on the
thumb's side, raised 30°), aimed half a lift higher and moved back so that the lift and the
shake stay in view; the pictures are PyBullet's TinyRenderer (CPU, no display).
"""

from __future__ import annotations

import os
from typing import Optional, Sequence, Tuple

import numpy as np

__all__ = ["lift_and_shake_camera", "render_lift_and_shake", "save_strip", "verdict"]


def lift_and_shake_camera(result, simulator, protocol) -> Tuple[np.ndarray, np.ndarray, np.ndarray]:
    """``(eye, target, up)`` that frames the grasp of ``result`` through the whole trial.

    The static camera's target rises by half the lift height and its distance grows by the
    lift height plus the shake's peak-to-peak ``2A`` (the hand's largest excursions).
    """
    from simulators.grasp.render import camera_for

    simulator.show(result)
    eye, target, up = camera_for(result, simulator)
    lift = np.array([0.0, 0.0, 0.5 * protocol.lift_height])
    direction = (eye - target) / np.linalg.norm(eye - target)
    distance = np.linalg.norm(eye - target) + protocol.lift_height + 2.0 * protocol.shake_amplitude
    return target + lift + distance * direction, target + lift, up


def save_strip(frames: Sequence[Tuple[float, str, np.ndarray]], path: os.PathLike, title: str) -> str:
    """Write the pictures in rows of four, each labelled with its time and phase, as one PNG.

    Args:
        frames: ``(time s, phase, H x W x 3 uint8)`` in time order.
        path: the PNG file.
        title: the strip's title (the outcome).

    Returns:
        The path written.
    """
    from matplotlib.figure import Figure

    if not frames:
        raise ValueError("frames must hold at least one picture")
    columns = min(4, len(frames))
    rows = -(-len(frames) // columns)
    figure = Figure(figsize=(2.6 * columns, 2.6 * rows + 0.5), layout="constrained")
    axes = figure.subplots(rows, columns, squeeze=False).ravel()
    for ax in axes:
        ax.set_axis_off()
    for ax, (t, phase, image) in zip(axes, frames):
        ax.imshow(image)
        ax.set_title(f"t = {t:.2f} s, {phase}", fontsize=8)
    figure.suptitle(title, fontsize=9)
    path = os.fspath(path)
    figure.savefig(path, dpi=100)
    return path


def verdict(outcome, threshold: float) -> str:
    """One line on a ``DynamicOutcome``: held or not, and how far the object moved."""
    if outcome.error is not None:
        return f"not simulated: {outcome.error}"
    if outcome.collided_at_approach:
        return "not simulated: the open hand intersects the object"
    if not outcome.in_contact:
        return "NOT HELD: the object fell out of the hand"
    return (f"{'HELD' if outcome.held else 'NOT HELD'}: the object slipped {1000 * outcome.displacement:.0f} mm and turned "
            f"{outcome.rotation:.0f}° in the palm frame after closing (threshold {1000 * threshold:.0f} mm)")


def render_lift_and_shake(validator, result, path: Optional[os.PathLike] = None, frames: int = 8, size: int = 320,
                          title: Optional[str] = None):
    """Simulate the trial of ``result`` with ``frames`` pictures and (with ``path``) save the strip.

    Args:
        validator: a ``DynamicGraspValidator``.
        result: the static ``GraspResult`` (of ``validator.simulator``).
        path: the PNG file (``None``: keep the pictures in ``validator.frames`` only).
        frames: pictures, evenly spread from the start of the closing to the end, at least 2.
        size: picture side in pixels.
        title: the strip's first title line (the outcome follows it).

    Returns:
        The trial's ``DynamicOutcome`` (a pictured trial runs to the end: no early stop).
    """
    if isinstance(frames, bool) or not isinstance(frames, int) or frames < 2:
        raise ValueError(f"frames must be an integer >= 2, got {frames!r}")
    camera = lift_and_shake_camera(result, validator.simulator, validator.protocol)
    outcome = validator.simulate(result, frames=frames, camera=camera, size=size)
    if path is not None:
        line = verdict(outcome, validator.protocol.threshold)
        save_strip(validator.frames or [(0.0, "static grasp", np.full((size, size, 3), 255, dtype=np.uint8))], path,
                   line if title is None else f"{title}\n{line}")
    return outcome

"""The guarded approach: the open hand moves along its palm normal until it touches the object.

The paper's placement puts the palm at a fixed stand-off from a facet of the bounding box, so on a
round or irregular object the palm often stops short of the surface (the fingers then close on
the object's side without the palm behind it) or starts inside it (an approach collision). A
robot that cannot trust a stand-off moves the open hand towards the object until it touches, then
closes: a guarded move, the approach of GraspIt!'s and Simox's planners. ``approach_distance``
finds that stop along the approach line for any object, from collision checks alone: strides of
``STRIDE`` forward from the start (backward first while the start intersects the object) up to
``TRAVEL``, then bisection of the last stride down to ``RESOLUTION``. A stride is shorter than a
phalanx and than the objects' walls, so no surface is stepped through.
"""

from __future__ import annotations

from typing import Callable, Optional

__all__ = ["RESOLUTION", "STRIDE", "TRAVEL", "approach_distance"]

#: The longest step (m) between two collision checks of the approach.
STRIDE = 0.005
#: The stop is within this distance (m) of the first touching advance.
RESOLUTION = 0.00025
#: The farthest the hand moves (m), forward or back, before the approach gives up.
TRAVEL = 0.15


def approach_distance(collides: Callable[[float], bool], travel: float = TRAVEL, stride: float = STRIDE,
                      resolution: float = RESOLUTION) -> Optional[float]:
    """The advance ``s`` (m; negative: a retreat) where the open hand stops, touching but not inside.

    ``collides(s)`` says whether the open hand, moved ``s`` along its approach direction,
    intersects the object. The result ``s`` is free (``collides(s)`` is False) and
    ``s + resolution`` or less collides.

    Args:
        collides: the collision check along the approach line.
        travel: the farthest advance or retreat tried (m).
        stride: the step between checks before the bisection (m).
        resolution: the bisection's final bracket (m).

    Returns:
        The stop ``s``, or None: nothing touched within ``travel`` (the line misses the object),
        or the hand still intersects the object ``travel`` back.

    Raises:
        ValueError: a non-positive ``travel``, ``stride`` or ``resolution``.
    """
    if not (travel > 0 and stride > 0 and resolution > 0):
        raise ValueError(f"travel, stride and resolution must be > 0, got {travel!r}, {stride!r}, {resolution!r}")
    direction = -1.0 if collides(0.0) else 1.0
    previous, s = 0.0, 0.0
    while True:
        s = previous + direction * stride
        if abs(s) > travel:
            return None
        if collides(s) != (direction < 0):  # forward: the first touch; back: the first free pose
            break
        previous = s
    free, hit = (previous, s) if direction > 0 else (s, previous)
    while abs(hit - free) > resolution:
        middle = 0.5 * (free + hit)
        if collides(middle):
            hit = middle
        else:
            free = middle
    return free

"""Placements read off an object's bounding box by one rule for every object (no per-object tuning).

The per-object defaults of ``simulators.objects.catalog`` came from sweeps on each object; a study
that compares methods on placements chosen per object can be chosen to favour one. The rule here
sees only the oriented bounding box and the world's vertical, the object standing on a table:

*side wrap*: the palm on a side facet, the thumb pointing down, so that the fingers close
horizontally around the object's vertical axis (a power grasp that holds against gravity with
the fingers and the thumb below). The side facets are the four whose normals are the most
horizontal (two box axes); of them the rule takes the one the fingers must span the least (its
horizontal extent, along the fingers), the lower facet index on a tie. Along the thumb's axis,
the one the four fingers spread along, the grasp centre keeps half their spread
(``FINGER_HALF_SPREAD``) inside the facet's edges (``Placement.inset``), so that every finger
lands on the object; on a facet narrower than the fingers the centre keeps to its middle
quarter. Reach, stand-off, opposition and the other ranges are those of the base placement
(``Placement()``'s generic values unless given).
"""

from __future__ import annotations

from dataclasses import replace
from typing import Any, Optional, Sequence

import numpy as np

from simulators.objects.catalog import Placement

__all__ = ["FINGER_HALF_SPREAD", "side_wrap_placement", "side_wrap_for"]

#: Half the width (m) the iCub's four fingers span across the palm, index to little finger, on
#: their collision meshes (75 mm; the test of this module measures it on the hand's FK).
FINGER_HALF_SPREAD = 0.0375

# Extents that differ by less than this (m) are a tie (a body of revolution's round sides).
_TIE = 1e-6


def _in_plane(facet: Any) -> Sequence[np.ndarray]:
    """The four thumb directions of a facet, ``(u, v, −u, −v)``, as ``kinematics.GraspPose`` numbers them."""
    u, v = np.asarray(facet.u_axis, dtype=np.float64), np.asarray(facet.v_axis, dtype=np.float64)
    return (u, v, -u, -v)


def side_wrap_placement(obb: Any, up: Sequence[float] = (0.0, 0.0, 1.0), base: Optional[Placement] = None
                        ) -> Placement:
    """The side-wrap placement of an object (module docstring): its facet and thumb, ``base`` otherwise.

    Args:
        obb: the object's box (``simulators.objects.bounding_box.OrientedBoundingBox``: ``facet(i)``
            with ``normal``, ``u_axis``, ``v_axis``, ``half_u``, ``half_v``).
        up: the world's vertical in the object's frame (3,), any length > 0.
        base: the placement whose other fields are kept (``None``: ``Placement()``).

    Returns:
        ``base`` with ``facet``, ``thumb`` and ``inset`` (``FINGER_HALF_SPREAD``) set by the rule.

    Raises:
        ValueError: ``up`` is not a finite non-zero 3-vector.
    """
    up = np.asarray(up, dtype=np.float64)
    if up.shape != (3,) or not np.all(np.isfinite(up)) or not np.linalg.norm(up) > 0:
        raise ValueError(f"up must be a finite non-zero 3-vector, got {up.tolist()}")
    up = up / np.linalg.norm(up)
    facets = [obb.facet(i) for i in range(6)]
    tilt = [abs(float(np.dot(f.normal, up))) for f in facets]
    # The two box axes most nearly horizontal give the four side facets (pairs i, i + 1).
    side_axes = sorted(range(3), key=lambda k: (tilt[2 * k], k))[:2]
    best = None
    for i in sorted(2 * k + s for k in side_axes for s in (0, 1)):
        directions = _in_plane(facets[i])
        thumb = int(np.argmin([float(np.dot(t, up)) for t in directions]))
        # The fingers run along the other in-plane axis: u for a thumb along ±v, v for one along ±u.
        span = 2.0 * (facets[i].half_u if thumb % 2 else facets[i].half_v)
        if best is None or span < best[0] - _TIE:
            best = (span, i, thumb)
    base = Placement() if base is None else base
    return replace(base, facet=best[1], thumb=best[2], inset=FINGER_HALF_SPREAD)


def side_wrap_for(obj: Any, base: Optional[Placement] = None) -> Placement:
    """:func:`side_wrap_placement` of an object given by name, mesh file or mesh, standing upright.

    Raises:
        ValueError, FileNotFoundError: as ``simulators.objects.resolve.resolve_object``.
    """
    from simulators.objects.resolve import resolve_object

    return side_wrap_placement(resolve_object(obj)[2], base=base)

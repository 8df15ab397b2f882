"""The built-in objects and where the hand is placed on them: plain data, cheap to import.

Nothing here imports PyBullet, trimesh or torch, so a command line can check an object name or
print a placement before the heavy simulation modules load.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, fields, replace
from pathlib import Path
from typing import Dict, Optional

__all__ = ["APPROACHES", "MESH_OBJECTS", "OBJECT_NAMES", "Placement", "default_placement", "mesh_object_file"]

#: The procedural objects ``simulators.objects.shapes.make_object`` builds (the paper's four).
OBJECT_NAMES = ("bottle", "mug", "glass", "drill")
#: Objects beyond the paper's, loaded from the mesh files of ``simulators/meshes`` (written by its
#: ``make_meshes.py``: PyBullet's Stanford bunny at hand size, and a juice carton).
MESH_OBJECTS = ("bunny", "carton")
#: How the hand reaches its grasp pose (``Placement.approach``).
APPROACHES = ("fixed", "contact")


def mesh_object_file(name: str) -> Path:
    """The mesh file of ``MESH_OBJECTS`` entry ``name`` (inside the installed package).

    Raises:
        ValueError: ``name`` is not in ``MESH_OBJECTS``.
    """
    if name not in MESH_OBJECTS:
        raise ValueError(f"mesh object must be one of {MESH_OBJECTS}, got {name!r}")
    return Path(__file__).resolve().parents[1] / "meshes" / f"{name}.obj"


def _check_int(name: str, value, high: int) -> None:
    if isinstance(value, bool) or not isinstance(value, int) or not 0 <= value <= high:
        raise ValueError(f"{name} must be an integer in 0..{high}, got {value!r}")


def _check_float(name: str, value, non_negative: bool) -> None:
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value):
        raise ValueError(f"{name} must be a finite number, got {value!r}")
    if non_negative and value < 0:
        raise ValueError(f"{name} must be non-negative, got {value!r}")


@dataclass(frozen=True)
class Placement:
    """Where and how the open hand is put on an object before it closes.

    The palm faces OBB facet ``facet`` (``simulators.objects.bounding_box.OrientedBoundingBox.facet``) with the
    thumb along in-plane direction ``thumb`` (``(u, v, −u, −v)``, see ``kinematics.GraspPose``).
    The hand's grasp centre, the palm-skin point ``reach`` metres from the palm centre along the
    fingers (hand x) and ``lateral`` along hand y, goes to the point ``(dx, dy)`` of the facet at
    ``standoff + (2dz − 1)·dz_range`` from its plane, tilted by ``(2r − 1)·angle_range`` about each
    axis for the rotation parameters; ``opposition`` presets the thumb. Along the thumb's axis the
    grasp centre's range keeps ``inset`` inside the facet's edges.

    Attributes:
        facet: OBB facet 0..5 the palm faces.
        thumb: thumb direction 0..3 on that facet.
        reach: grasp centre offset along hand x (m).
        lateral: grasp centre offset along hand y (m).
        standoff: palm-skin-to-facet distance (m) at ``dz = 0.5``, ≥ 0.
        opposition: ``l_hand_metacarpus_joint`` angle (rad) of ``kinematics.PowerGrasp``.
        dz_range: half range (m) of the stand-off change ``dz`` gives, ≥ 0.
        angle_range: half range (rad) of the angles ``rx, ry, rz`` give, ≥ 0 (π/4 as in the
            authors' code).
        approach: ``"fixed"`` (the paper's: the hand closes where the parameters put it) or
            ``"contact"`` (from there the open hand moves along its palm normal until it touches the
            object, ``simulators.grasp.approach``; the stand-off and ``dz`` then only set where it
            starts).
        inset: how far (m) the grasp centre's range keeps inside the facet's edges along the
            thumb's axis, across which the fingers spread, ≥ 0 (0: the whole facet, the paper's).

    Raises:
        ValueError: naming the field that is out of range or not a number.
    """

    facet: int = 0
    thumb: int = 0
    reach: float = 0.06
    lateral: float = 0.0
    standoff: float = 0.005
    opposition: float = 0.9
    dz_range: float = 0.02
    angle_range: float = math.pi / 4
    approach: str = "fixed"
    inset: float = 0.0

    def __post_init__(self) -> None:
        _check_int("facet", self.facet, 5)
        _check_int("thumb", self.thumb, 3)
        for name in ("reach", "lateral", "opposition"):
            _check_float(name, getattr(self, name), non_negative=False)
        for name in ("standoff", "dz_range", "angle_range", "inset"):
            _check_float(name, getattr(self, name), non_negative=True)
        if self.approach not in APPROACHES:
            raise ValueError(f"approach must be one of {', '.join(APPROACHES)}, got {self.approach!r}")

    def override(self, **changes: Optional[float]) -> "Placement":
        """A copy with the fields given as non-``None`` keywords replaced (``None``: keep).

        Raises:
            TypeError: for a keyword that is not a field.
        """
        names = {field.name for field in fields(self)}
        unknown = sorted(set(changes) - names)
        if unknown:
            raise TypeError(f"Placement has no field {', '.join(unknown)}")
        given = {name: value for name, value in changes.items() if value is not None}
        return replace(self, **given) if given else self


#: Per-object placements, from a sweep over facets, thumbs, stand-offs, oppositions and reaches on
#: 7 x 7 grids (the bottle's narrow side with the thumb across it, the glass from above its rim),
#: reach and lateral then set so that the facet centre falls in the good region: the default
#: facets of the bottle and the glass show broad good regions next to sharp drops.
_DEFAULTS: Dict[str, Placement] = {
    "bottle": Placement(facet=2, thumb=1, reach=0.095, lateral=-0.024),
    "glass": Placement(facet=0, thumb=0, reach=0.06, lateral=0.0),
    # The mesh objects: the facet and thumb of the highest mean quality over a 5 x 5 grid of
    # (dx, dy) in [0.1, 0.9]^2 among all 24, at the generic reach and stand-off (bunny 0.205 with
    # 64 % of the grid above 0, carton 0.129 with 32 %); not tuned further.
    "bunny": Placement(facet=2, thumb=0),
    "carton": Placement(facet=0, thumb=2),
}


def default_placement(name: Optional[str]) -> Placement:
    """The placement used for object ``name`` when none is given.

    Args:
        name: an object name (``OBJECT_NAMES``, ``MESH_OBJECTS``); names without an entry
            (``"mug"``, ``"drill"``, a user's mesh file's name) get the generic ``Placement()``.

    Returns:
        The object's default ``Placement``.
    """
    return _DEFAULTS.get(name, Placement())

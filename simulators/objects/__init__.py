"""The objects to grasp: the catalog (names, placements, mesh files), their shapes, bounding boxes,
and the object-independent placement rule.

Names are exported lazily (PEP 562): ``import simulators.objects.catalog`` loads no trimesh.
"""

from ubotorch.lazy_exports import lazy_exports

__all__, __getattr__, __dir__ = lazy_exports(__name__, {
    "catalog": ("APPROACHES", "MESH_OBJECTS", "OBJECT_NAMES", "Placement", "default_placement", "mesh_object_file"),
    "shapes": ("load_mesh", "make_object"),
    "bounding_box": ("Facet", "OrientedBoundingBox"),
    "placement_rules": ("side_wrap_placement", "side_wrap_for"),
    "resolve": ("resolve_object",),
}, globals())

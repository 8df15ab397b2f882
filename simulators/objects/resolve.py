"""An object given by name, mesh file or mesh, resolved to its name, mesh and bounding box."""

from __future__ import annotations

import os
from typing import Union

import trimesh

from simulators.objects.bounding_box import OrientedBoundingBox
from simulators.objects.catalog import MESH_OBJECTS, OBJECT_NAMES, mesh_object_file
from simulators.objects.shapes import load_mesh, make_object

__all__ = ["resolve_object"]


def resolve_object(obj: Union[str, os.PathLike, trimesh.Trimesh]):
    """Turn a name, a mesh file or a mesh into ``(name, mesh, obb)``.

    Raises:
        ValueError: unknown name, or a mesh ``simulators.objects`` rejects.
        FileNotFoundError: a path that does not exist.
    """
    if isinstance(obj, trimesh.Trimesh):
        name, mesh = "mesh", obj
    elif isinstance(obj, str) and obj in OBJECT_NAMES:
        name, mesh = obj, make_object(obj)
    elif isinstance(obj, str) and obj in MESH_OBJECTS:
        name, mesh = obj, load_mesh(mesh_object_file(obj))
    elif isinstance(obj, (str, os.PathLike)):
        path = os.fspath(obj)
        if not os.path.splitext(path)[1]:
            raise ValueError(f"object must be one of {(*OBJECT_NAMES, *MESH_OBJECTS)}, a mesh file or a trimesh.Trimesh, "
                             f"got {obj!r}")
        name, mesh = os.path.basename(path), load_mesh(path)
    else:
        raise ValueError(f"object must be a name, a mesh file or a trimesh.Trimesh, got {type(obj).__name__}")
    return name, mesh, OrientedBoundingBox.from_mesh(mesh)

"""Tests of simulators.objects.shapes: procedural meshes, mesh loading and the PCA bounding box."""

import numpy as np
import pytest
import trimesh
from scipy.spatial import cKDTree

from simulators.objects.bounding_box import OrientedBoundingBox
from simulators.objects.shapes import OBJECT_NAMES, load_mesh, make_object

# Extents (m) of the YCB meshes (REFERENCE section 7); the glass is the brief's tumbler.
TARGETS = {
    "bottle": (0.097, 0.067, 0.191),
    "mug": (0.117, 0.093, 0.081),
    "glass": (0.08, 0.08, 0.12),
    "drill": (0.184, 0.188, 0.057),
}


@pytest.fixture(scope="module", params=OBJECT_NAMES)
def named_mesh(request):
    return request.param, make_object(request.param)


def test_procedural_objects_are_single_watertight_solids(named_mesh):
    name, mesh = named_mesh
    assert mesh.is_watertight and mesh.is_winding_consistent and mesh.is_volume, name
    assert mesh.body_count == 1
    assert mesh.volume > 0
    assert mesh.area_faces.min() > 1e-8  # no sliver triangles (they have no normal)
    np.testing.assert_allclose(mesh.extents, TARGETS[name], rtol=0.15)


def test_hand_sized_widths():
    # The child-sized iCub hand (palm ~5 cm) must be able to wrap the bottle and the glass.
    for name in ("bottle", "glass"):
        assert np.sort(make_object(name).extents)[:2].max() <= 0.09


def test_glass_is_rotationally_symmetric():
    # The vertex set maps onto itself under a rotation by one section (2 pi / 48) and the
    # volume's centroid lies on the axis.
    glass = make_object("glass")
    angle = 2 * np.pi / 48
    turn = np.array([[np.cos(angle), -np.sin(angle), 0], [np.sin(angle), np.cos(angle), 0], [0, 0, 1]])
    distance, _ = cKDTree(glass.vertices).query(glass.vertices @ turn.T)
    assert distance.max() < 1e-12
    np.testing.assert_allclose(glass.center_mass[:2], 0.0, atol=1e-12)


def test_unknown_object_name():
    with pytest.raises(ValueError, match="unknown object"):
        make_object("teapot")


def test_obb_contains_vertices_and_has_outward_facets(named_mesh):
    name, mesh = named_mesh
    box = OrientedBoundingBox.from_mesh(mesh)
    assert box.contains(mesh.vertices, tol=1e-12).all()
    np.testing.assert_allclose(box.axes.T @ box.axes, np.eye(3), atol=1e-12)
    assert np.linalg.det(box.axes) == pytest.approx(1.0)
    assert np.all(np.diff(box.half_extents) <= 0)  # axis 0 is the longest
    for i, facet in enumerate(box.facets):
        k, sign = divmod(i, 2)
        np.testing.assert_allclose(facet.normal, (1 - 2 * sign) * box.axes[:, k], atol=1e-12)
        assert np.linalg.norm(facet.normal) == pytest.approx(1.0)
        assert abs(facet.normal @ facet.u_axis) < 1e-12 and abs(facet.normal @ facet.v_axis) < 1e-12
        np.testing.assert_allclose(np.cross(facet.u_axis, facet.v_axis), facet.normal, atol=1e-12)
        # Outward: the facet centre lies half an extent from the box centre along the normal,
        # and no vertex is beyond the facet plane.
        assert (facet.center - box.center) @ facet.normal == pytest.approx(box.half_extents[k])
        assert np.max((mesh.vertices - facet.center) @ facet.normal) <= 1e-12
        assert facet.half_u >= facet.half_v - 1e-12 or k == 0


def test_obb_of_box_is_exact_and_deterministic():
    rotation = trimesh.transformations.random_rotation_matrix(np.random.default_rng(0).random(3))
    mesh = trimesh.creation.box(extents=(0.3, 0.1, 0.2), transform=rotation)
    box = OrientedBoundingBox.from_mesh(mesh)
    np.testing.assert_allclose(box.half_extents, (0.15, 0.1, 0.05), atol=1e-12)
    np.testing.assert_allclose(box.center, rotation[:3, 3], atol=1e-12)
    np.testing.assert_allclose(np.abs(box.axes[:, 0]), np.abs(rotation[:3, 0]), atol=1e-9)
    again = OrientedBoundingBox.from_mesh(mesh.copy())
    np.testing.assert_array_equal(again.axes, box.axes)
    for k in (0, 1):  # sign convention: largest-magnitude component positive
        assert box.axes[np.argmax(np.abs(box.axes[:, k])), k] > 0


def test_obb_of_symmetric_glass_follows_world_axes():
    box = OrientedBoundingBox.from_mesh(make_object("glass"))
    np.testing.assert_allclose(np.abs(box.axes), np.array([[0, 1, 0], [0, 0, 1], [1, 0, 0]]), atol=1e-9)


def test_facet_index_validation():
    box = OrientedBoundingBox.from_mesh(trimesh.creation.box())
    for bad in (-1, 6, 1.5, True):
        with pytest.raises(ValueError, match="facet index"):
            box.facet(bad)


@pytest.mark.parametrize("suffix", [".stl", ".obj", ".ply"])
def test_load_mesh_round_trip(tmp_path, suffix):
    mesh = make_object("mug")
    path = tmp_path / f"mug{suffix}"
    mesh.export(path)
    loaded = load_mesh(str(path))
    assert loaded.is_watertight and loaded.volume == pytest.approx(mesh.volume, rel=1e-6)
    scaled = load_mesh(path, scale=10.0)
    np.testing.assert_allclose(scaled.extents, 10.0 * mesh.extents, rtol=1e-6)


def test_load_mesh_repairs_inverted_winding(tmp_path):
    mesh = trimesh.creation.icosphere(subdivisions=1)
    mesh.invert()
    path = tmp_path / "inside_out.stl"
    mesh.export(path)
    assert load_mesh(path).volume > 0


def test_load_mesh_missing_file(tmp_path):
    path = tmp_path / "nothing.stl"
    with pytest.raises(FileNotFoundError, match="nothing.stl"):
        load_mesh(path)


@pytest.mark.parametrize("scale", [0.0, -1.0, float("nan")])
def test_load_mesh_bad_scale(tmp_path, scale):
    with pytest.raises(ValueError, match="scale"):
        load_mesh(tmp_path / "any.stl", scale=scale)


def _write(path, vertices, faces):
    trimesh.Trimesh(vertices, faces, process=False).export(path)
    return path


def test_load_mesh_rejects_open_mesh(tmp_path):
    box = trimesh.creation.box()
    path = _write(tmp_path / "open.stl", box.vertices, box.faces[:-1])
    with pytest.raises(ValueError, match="not watertight"):
        load_mesh(path)


def test_load_mesh_rejects_flat_mesh(tmp_path):
    # A closed "pillow" of zero thickness: two copies of a square with opposite windings.
    square = np.array([[0, 0, 0], [1, 0, 0], [1, 1, 0], [0, 1, 0.0]])
    path = tmp_path / "flat.obj"
    path.write_text(
        "".join(f"v {x} {y} {z}\n" for x, y, z in square) + "f 1 2 3\nf 1 3 4\nf 1 3 2\nf 1 4 3\n"
    )
    with pytest.raises(ValueError, match="degenerate|flat"):
        load_mesh(path)


def test_load_mesh_rejects_empty_and_tiny_meshes(tmp_path):
    empty = tmp_path / "empty.obj"
    empty.write_text("# nothing here\n")
    with pytest.raises(ValueError, match="empty"):
        load_mesh(empty)
    triangle = tmp_path / "triangle.obj"
    triangle.write_text("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 3\nf 1 3 2\n")
    with pytest.raises(ValueError, match="degenerate"):
        load_mesh(triangle)


def test_load_mesh_rejects_unreadable_file(tmp_path):
    junk = tmp_path / "junk.stl"
    junk.write_bytes(b"\x00\x01 not a mesh")
    with pytest.raises(ValueError, match="junk.stl"):
        load_mesh(junk)

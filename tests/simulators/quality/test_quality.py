"""Tests of simulators.quality.wrench_space against hand-derived values and an independent facet enumeration."""

import itertools

import numpy as np
import pytest
import torch
import trimesh
from scipy.spatial import ConvexHull
from scipy.spatial.transform import Rotation

from simulators.quality.wrench_space import (
    GraspQuality,
    ObjectWrenchSpace,
    contact_wrenches,
    evaluate_grasp_quality,
    ferrari_canny,
    grasp_volume,
    object_wrench_space,
    simox_quality,
)

ORIGIN = np.zeros(3)
CUBE = np.concatenate([np.eye(3), -np.eye(3)])  # face-centre contacts of the cube [-1, 1]^3; normals equal points
TETRA = np.array([[1, 1, 1], [1, -1, -1], [-1, 1, -1], [-1, -1, 1]]) / np.sqrt(3.0)  # on the unit sphere


def brute_force_epsilon(wrenches, tol=1e-9):
    """Distance from the origin to the hull boundary by enumerating every 6-subset as a facet
    candidate (independent of qhull): a hyperplane through 6 affinely independent wrenches is a
    facet iff all wrenches lie on one side; returns 0 if the origin is outside some facet."""
    subsets = np.array(list(itertools.combinations(range(len(wrenches)), 6)))
    rows = np.concatenate([wrenches[subsets], np.ones(subsets.shape + (1,))], axis=2)
    _, singular, vt = np.linalg.svd(rows)
    plane = vt[:, -1, :]  # (n, b) with n . w + b = 0 on the 6 points
    keep = singular[:, -1] > 1e-9 * singular[:, 0]
    norm = np.linalg.norm(plane[:, :6], axis=1)
    plane = plane[keep] / norm[keep, None]
    side = wrenches @ plane[:, :6].T + plane[:, 6]
    facet = np.all(side <= tol, axis=0) | np.all(side >= -tol, axis=0)
    plane = plane[facet] * np.where(np.all(side[:, facet] <= tol, axis=0), 1.0, -1.0)[:, None]  # outward
    return max(0.0, float(-plane[:, 6].max()))


def test_contact_wrenches_cone_geometry():
    points, normals = TETRA * 0.05, TETRA
    w = contact_wrenches(points, normals, ORIGIN, 20.0, mu=0.5, num_edges=8)
    assert w.shape == (32, 6)
    forces = w[:, :3].reshape(4, 8, 3)
    np.testing.assert_allclose(np.linalg.norm(forces, axis=2), 1.0, atol=1e-12)
    # Every edge makes the angle atan(mu) with the INWARD normal.
    cos = np.einsum("kej,kj->ke", forces, -normals)
    np.testing.assert_allclose(cos, np.cos(np.arctan(0.5)), atol=1e-12)
    torques = 20.0 * np.cross(points[:, None, :], forces)
    np.testing.assert_allclose(w[:, 3:], torques.reshape(-1, 3), atol=1e-12)


@pytest.mark.parametrize("mu", [0.2, 0.5])
def test_cube_face_centres_hand_derived(mu):
    # Contact on face sigma*e_i at p = sigma*a*e_i pushes along -sigma*e_i.  With 4 edges along
    # the other two box axes e_j: w = (1/N) (-sigma e_i + mu tau e_j, s a mu sigma tau e_i x e_j),
    # N = sqrt(1 + mu^2): every torque lies along ONE axis with length s a mu / N.  The
    # pure-torque direction u = (0, (+-1, +-1, +-1)/sqrt 3) therefore has support
    # h(u) = max_w u.w = s a mu / (sqrt(3) N), attained by 12 wrenches that span its hyperplane:
    # the grasp is weakest against torques about a body diagonal, so eps = s a mu / (sqrt 3 N)
    # (mu = 0.2: 0.1132277; mu = 0.5: 0.2581989; forces alone would give >= (1 + mu)/(sqrt 3 N)).
    # With 8 edges the 45-degree edges have torque components mu/(N sqrt 2) on two axes, so
    # u.tau gains a factor (1/sqrt2 + 1/sqrt2) = sqrt 2: eps_8 = sqrt(2) eps_4.
    expected = mu / (np.sqrt(3.0) * np.sqrt(1.0 + mu * mu))
    assert ferrari_canny(CUBE, CUBE, ORIGIN, 1.0, mu, num_edges=4) == pytest.approx(expected, rel=1e-9)
    assert ferrari_canny(CUBE, CUBE, ORIGIN, 1.0, mu, num_edges=8) == pytest.approx(np.sqrt(2.0) * expected, rel=1e-9)
    # Torque scale and cube size enter only through s * a while torque limits the grasp.
    assert ferrari_canny(0.5 * CUBE, CUBE, ORIGIN, 1.5, mu, num_edges=4) == pytest.approx(0.75 * expected, rel=1e-9)


def test_cube_against_brute_force_facets():
    wrenches = contact_wrenches(CUBE, CUBE, ORIGIN, 1.0, mu=0.2, num_edges=4)
    assert ferrari_canny(CUBE, CUBE, ORIGIN, 1.0, 0.2, 4) == pytest.approx(brute_force_epsilon(wrenches), rel=1e-9)


def test_tetrahedral_sphere_grasp_against_brute_force():
    wrenches = contact_wrenches(TETRA, TETRA, ORIGIN, 1.0, mu=0.35, num_edges=4)
    value = ferrari_canny(TETRA, TETRA, ORIGIN, 1.0, 0.35, 4)
    assert value > 0.05
    assert value == pytest.approx(brute_force_epsilon(wrenches), rel=1e-9)
    hull = ConvexHull(wrenches)
    assert grasp_volume(TETRA, TETRA, ORIGIN, 1.0, 0.35, 4) == pytest.approx(hull.volume, rel=1e-12)


def test_antipodal_pair_on_sphere_cannot_resist_axial_torque():
    points = np.array([[0.0, 0.0, 1.0], [0.0, 0.0, -1.0]])
    wrenches = contact_wrenches(points, points, ORIGIN, 1.0, mu=0.8)
    # (p - c) is parallel to the contact axis z, so (p - c) x f has no z component: the hull is
    # flat in tau_z and no finite grasp force can balance a torque about the axis.
    np.testing.assert_allclose(wrenches[:, 5], 0.0, atol=1e-15)
    assert ferrari_canny(points, points, ORIGIN, 1.0, mu=0.8) == 0.0
    assert grasp_volume(points, points, ORIGIN, 1.0, mu=0.8) == 0.0


def test_frictionless_sphere_contacts_give_zero():
    # Without friction every force passes through the centre: no torque, a 3-D wrench set.
    assert ferrari_canny(TETRA, TETRA, ORIGIN, 1.0, mu=0.0) == 0.0


def test_single_contact_empty_and_planar_sets_give_zero():
    assert ferrari_canny(TETRA[:1], TETRA[:1], ORIGIN, 1.0) == 0.0
    assert ferrari_canny(np.zeros((0, 3)), np.zeros((0, 3)), ORIGIN, 1.0) == 0.0
    # Frictionless contacts in the plane z = 0 with in-plane normals: only (fx, fy, tau_z) occur.
    square = np.array([[1.0, 0, 0], [0, 1.0, 0], [-1.0, 0, 0], [0, -1.0, 0]])
    offset = square + np.array([0.0, 0.3, 0.0])  # off-centre so torques are not all zero
    assert ferrari_canny(offset, square, ORIGIN, 1.0, mu=0.0) == 0.0
    assert grasp_volume(offset, square, ORIGIN, 1.0, mu=0.0) == 0.0


def test_one_sided_contacts_have_no_force_closure():
    # Four fingers on the upper cap of a sphere, 30 degrees from the pole: the wrenches span 6-D,
    # but every edge has f_z = (-cos 30 + mu sin 30 ...) / N < 0 for mu = 0.5, so nothing pulls up.
    azimuth = np.arange(4) * np.pi / 2
    points = np.stack([0.5 * np.cos(azimuth), 0.5 * np.sin(azimuth), np.full(4, np.sqrt(0.75))], axis=1)
    wrenches = contact_wrenches(points, points, ORIGIN, 1.0, mu=0.5)
    assert np.all(wrenches[:, 2] < 0)
    assert grasp_volume(points, points, ORIGIN, 1.0, mu=0.5) > 0.0
    assert ferrari_canny(points, points, ORIGIN, 1.0, mu=0.5) == 0.0


def test_invariance_to_rigid_motion():
    rng = np.random.default_rng(3)
    rotation = Rotation.random(random_state=4).as_matrix()
    shift = np.array([0.3, -1.2, 2.0])
    points = TETRA * 0.04 + 0.01 * rng.normal(size=(4, 3))
    normals = TETRA + 0.1 * rng.normal(size=(4, 3))
    center = np.array([0.002, -0.001, 0.003])
    tangents = rng.normal(size=(4, 3))
    base = ferrari_canny(points, normals, center, 25.0, 0.4, tangents=tangents)
    assert base > 0.0
    moved = dict(center=center @ rotation.T + shift, tangents=tangents @ rotation.T)
    value = ferrari_canny(points @ rotation.T + shift, normals @ rotation.T, moved["center"], 25.0, 0.4, tangents=moved["tangents"])
    assert value == pytest.approx(base, rel=1e-9)
    # Translation leaves the default cone orientation unchanged: exact too.
    assert ferrari_canny(points + shift, normals, center + shift, 25.0, 0.4) == pytest.approx(
        ferrari_canny(points, normals, center, 25.0, 0.4), rel=1e-12
    )
    # With the default (world-fixed) tangents a rotation turns each cone about its axis; a
    # 24-gon rim departs from the circle by 1 - cos(pi / 24) = 0.9 %, about the size of the change.
    fine = ferrari_canny(points, normals, center, 25.0, 0.4, num_edges=24)
    rotated = ferrari_canny(points @ rotation.T, normals @ rotation.T, center @ rotation.T, 25.0, 0.4, num_edges=24)
    assert rotated == pytest.approx(fine, rel=1e-2)


def test_epsilon_grows_with_friction():
    values = [ferrari_canny(TETRA, TETRA, ORIGIN, 1.0, mu) for mu in (0.1, 0.2, 0.35, 0.5, 0.8, 1.0)]
    assert np.all(np.diff(values) > 0), values
    assert values[2] == pytest.approx(0.2280731672, rel=1e-8)  # reference value, 8 edges, mu = 0.35


def test_numpy_and_torch_inputs_agree():
    expected = ferrari_canny(TETRA, TETRA, ORIGIN, 1.0)
    assert ferrari_canny(torch.tensor(TETRA), torch.tensor(TETRA), torch.zeros(3, dtype=torch.float64), 1.0) == expected
    assert grasp_volume(torch.tensor(TETRA), torch.tensor(TETRA), torch.zeros(3), 1.0) == grasp_volume(TETRA, TETRA, ORIGIN, 1.0)
    assert isinstance(expected, float)


@pytest.mark.parametrize(
    "kwargs, name",
    [
        (dict(points=np.zeros((4, 2))), "points"),
        (dict(normals=TETRA[:3]), "same length"),
        (dict(normals=np.array([[0.0, 0, 0]] + TETRA[1:].tolist())), "normals"),
        (dict(center=np.array([0.0, np.nan, 0.0])), "center"),
        (dict(center=np.zeros(2)), "center"),
        (dict(points=np.full((4, 3), np.inf)), "points"),
        (dict(torque_scale=0.0), "torque_scale"),
        (dict(torque_scale=-1.0), "torque_scale"),
        (dict(torque_scale=float("nan")), "torque_scale"),
        (dict(mu=-0.1), "mu"),
        (dict(num_edges=2), "num_edges"),
        (dict(num_edges=4.5), "num_edges"),
    ],
)
def test_invalid_inputs_raise_naming_the_argument(kwargs, name):
    args = dict(points=TETRA, normals=TETRA, center=ORIGIN, torque_scale=1.0, mu=0.35, num_edges=8)
    args.update(kwargs)
    for function in (ferrari_canny, grasp_volume, contact_wrenches):
        with pytest.raises(ValueError, match=name):
            function(**args)


@pytest.fixture(scope="module")
def sphere():
    return trimesh.creation.icosphere(subdivisions=2, radius=0.04)


@pytest.fixture(scope="module")
def sphere_ows(sphere):
    return ObjectWrenchSpace.from_mesh(sphere, num_faces=40, seed=0)  # small OWS: a fast test


def test_object_wrench_space_constants(sphere, sphere_ows):
    np.testing.assert_allclose(sphere_ows.center, sphere.vertices.mean(axis=0))
    assert sphere_ows.torque_scale == pytest.approx(2.0 / 0.08)
    assert sphere_ows.fc_torque_scale == pytest.approx(1.0 / 0.04)
    assert sphere_ows.epsilon > 0 and sphere_ows.volume > 0
    again = ObjectWrenchSpace.from_mesh(sphere, num_faces=40, seed=0)
    assert again.epsilon == sphere_ows.epsilon  # seeded sampling


def test_object_wrench_space_is_cached_by_content(sphere):
    first = object_wrench_space(sphere, num_faces=40)
    assert object_wrench_space(sphere.copy(), num_faces=40) is first
    assert object_wrench_space(sphere, num_faces=40, seed=1) is not first


def test_simox_quality_construction(sphere_ows):
    points, normals = TETRA * 0.04, TETRA
    result = simox_quality(points, normals, sphere_ows)
    # Recompute by hand: 45-degree cone (mu = 1), torque 2/L about the vertex mean, QJ hull,
    # distance from the hull's vertex centroid.
    wrenches = contact_wrenches(points, normals, sphere_ows.center, sphere_ows.torque_scale, mu=1.0)
    hull = ConvexHull(wrenches, qhull_options="QJ")
    centroid = hull.points[hull.vertices].mean(axis=0)
    epsilon = -(hull.equations[:, :-1] @ centroid + hull.equations[:, -1]).max()
    assert result.force_closure
    assert result.epsilon == pytest.approx(epsilon, rel=1e-6)
    assert result.quality == pytest.approx(epsilon / sphere_ows.epsilon, rel=1e-6)
    assert result.volume_ratio == pytest.approx(hull.volume / sphere_ows.volume, rel=1e-6)
    assert 0 < result.quality < 2


def test_simox_quality_zero_without_force_closure(sphere_ows):
    # Upper-cap contacts 20 degrees from the pole: even the 45-degree cones all push down.
    azimuth = np.arange(4) * np.pi / 2
    normals = np.stack([np.sin(0.35) * np.cos(azimuth), np.sin(0.35) * np.sin(azimuth), np.full(4, np.cos(0.35))], axis=1)
    result = simox_quality(0.04 * normals, normals, sphere_ows)
    assert not result.force_closure and result.quality == 0.0 and result.epsilon > 0.0
    flat = simox_quality(TETRA[:1] * 0.04, TETRA[:1], sphere_ows)
    assert flat == GraspQuality(0.0, 0.0, 0.0, False, 0.0)


def test_evaluate_grasp_quality_dispatch(sphere, sphere_ows):
    points, normals = TETRA * 0.04, TETRA
    simox = evaluate_grasp_quality(points, normals, sphere_ows, metric="simox")
    assert simox == simox_quality(points, normals, sphere_ows)
    standard = evaluate_grasp_quality(points, normals, sphere, metric="ferrari-canny", mu=0.5)
    expected = ferrari_canny(points, normals, sphere.center_mass, 1.0 / 0.04, mu=0.5)
    assert standard.quality == pytest.approx(expected, rel=1e-9) and standard.epsilon == standard.quality
    assert standard.force_closure and np.isnan(standard.volume_ratio)
    via_ows = evaluate_grasp_quality(points, normals, sphere_ows, metric="ferrari-canny", mu=0.5)
    assert via_ows.quality == pytest.approx(expected, rel=1e-9)
    with pytest.raises(ValueError, match="metric"):
        evaluate_grasp_quality(points, normals, sphere_ows, metric="volume")


def test_object_wrench_space_skips_zero_area_faces(sphere):
    faces = np.vstack([sphere.faces, [[0, 1, 1]] * 50])  # slivers without a normal
    mesh = trimesh.Trimesh(sphere.vertices, faces, process=False)
    assert ObjectWrenchSpace.from_mesh(mesh, num_faces=40).epsilon > 0
    with pytest.raises(ValueError, match="num_faces"):
        ObjectWrenchSpace.from_mesh(sphere, num_faces=1)

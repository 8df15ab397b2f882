"""GraspPose: palm parallel to the facet at the stand-off, thumb directions, batching, validation."""

import math

import pytest
import torch

from kinematics import GraspPose, HandKinematics


class _Box:
    """A minimal OBB stand-in: facet 0 is the +z face of a 0.1 x 0.06 x 0.2 box, shifted."""

    def facet(self, index):
        return {"center": [0.01, 0.02, 0.13], "normal": [0.0, 0.0, 1.0], "u_axis": [1.0, 0.0, 0.0],
                "v_axis": [0.0, 1.0, 0.0], "half_u": 0.05, "half_v": 0.03}


@pytest.fixture(scope="module")
def hand():
    return HandKinematics()


def _pose(hand, **kwargs):
    return GraspPose.from_obb(_Box(), facet=0, palm_offset=hand.palm_frame, **kwargs)


@pytest.mark.parametrize("thumb", range(4))
def test_palm_parallel_at_standoff(hand, thumb):
    pose = _pose(hand, thumb=thumb, standoff=0.015)
    base = pose(torch.tensor([[0.5, 0.5]], dtype=torch.float64))
    palm = base @ hand.palm_frame
    approach = palm[0, :3, :3] @ hand.approach_direction
    assert torch.allclose(approach, torch.tensor([0.0, 0.0, -1.0], dtype=torch.float64), atol=1e-12)
    assert torch.allclose(palm[0, :3, 3], torch.tensor([0.01, 0.02, 0.145], dtype=torch.float64), atol=1e-12)
    assert torch.allclose(base[0, :3, :3] @ base[0, :3, :3].T, torch.eye(3, dtype=torch.float64), atol=1e-12)
    assert float(torch.linalg.det(base[0, :3, :3])) == pytest.approx(1.0)


def test_thumb_directions_orthogonal(hand):
    directions = torch.stack([_pose(hand, thumb=t).thumb_direction for t in range(4)])
    gram = directions @ directions.T
    expected = torch.tensor([[1, 0, -1, 0], [0, 1, 0, -1], [-1, 0, 1, 0], [0, -1, 0, 1]], dtype=torch.float64)
    assert torch.allclose(gram, expected, atol=1e-12)
    # The thumb (hand -y) really points along the chosen direction.
    for t in range(4):
        base = _pose(hand, thumb=t)(torch.tensor([0.5, 0.5], dtype=torch.float64))
        assert torch.allclose(-base[0, :3, 1], directions[t], atol=1e-12)


def test_dx_dy_span_the_facet(hand):
    pose = _pose(hand, standoff=0.02)
    corners = torch.tensor([[0.0, 0.0], [1.0, 1.0]], dtype=torch.float64)
    palm = pose.palm_poses(corners)
    assert torch.allclose(palm[0, :3, 3], torch.tensor([-0.04, -0.01, 0.15], dtype=torch.float64), atol=1e-12)
    assert torch.allclose(palm[1, :3, 3], torch.tensor([0.06, 0.05, 0.15], dtype=torch.float64), atol=1e-12)


@pytest.mark.parametrize("thumb", range(4))
def test_the_inset_keeps_the_grasp_centre_inside_the_edges_along_the_thumb_only(hand, thumb):
    corners = torch.tensor([[0.0, 0.0], [1.0, 1.0], [0.5, 0.5]], dtype=torch.float64)
    whole = _pose(hand, thumb=thumb).palm_poses(corners)[:, :3, 3]
    inset = _pose(hand, thumb=thumb, inset=0.02).palm_poses(corners)[:, :3, 3]
    along = thumb % 2  # the facet's u (0) or v (1) axis, the thumb's, runs along object x or y
    half = (0.05, 0.03)
    reach = inset[1] - inset[0]
    assert float(reach[along]) == pytest.approx(2 * (half[along] - 0.02))  # 0.02 in from both edges
    assert float(reach[1 - along]) == pytest.approx(2 * half[1 - along])  # the other axis: the whole facet
    assert torch.allclose(inset[2], whole[2], atol=1e-15)  # the centre stays
    # A facet narrower than the inset allows keeps the grasp centre in its middle quarter.
    narrow = _pose(hand, thumb=thumb, inset=0.06).palm_poses(corners)[:, :3, 3]
    assert float((narrow[1] - narrow[0])[along]) == pytest.approx(half[along] / 2)
    assert torch.equal(_pose(hand, thumb=thumb, inset=0.0).palm_poses(corners), _pose(hand, thumb=thumb).palm_poses(corners))


def test_six_dims_angles_and_dz(hand):
    pose = _pose(hand, dims=6, standoff=0.02, dz_range=0.01)
    neutral = pose.palm_poses(torch.full((1, 6), 0.5, dtype=torch.float64))
    assert torch.allclose(neutral, _pose(hand, standoff=0.02).palm_poses(torch.full((1, 2), 0.5, dtype=torch.float64)))
    x = torch.tensor([[0.5, 0.5, 1.0, 0.5, 0.5, 1.0]], dtype=torch.float64)
    palm = pose.palm_poses(x)
    assert float(palm[0, 2, 3]) == pytest.approx(0.13 + 0.03)
    relative = neutral[0, :3, :3].T @ palm[0, :3, :3]
    assert float(torch.atan2(relative[1, 0], relative[0, 0])) == pytest.approx(math.pi / 4)


def test_batched_equals_loop(hand):
    pose = _pose(hand, dims=6, thumb=2)
    params = torch.rand(7, 6, dtype=torch.float64)
    batched = pose(params)
    assert batched.shape == (7, 4, 4)
    for b in range(7):
        assert torch.allclose(pose(params[b])[0], batched[b], atol=1e-12)


@pytest.mark.parametrize("kwargs, match", [
    ({"dims": 1}, "dims"), ({"dims": 7}, "dims"), ({"thumb": 4}, "thumb"), ({"thumb": -1}, "thumb"),
    ({"facet": 6}, "facet"), ({"facet": -1}, "facet"), ({"inset": -0.01}, "inset"),
])
def test_bad_arguments(hand, kwargs, match):
    with pytest.raises(ValueError, match=match):
        _pose(hand, **kwargs) if "facet" not in kwargs else GraspPose.from_obb(
            _Box(), palm_offset=hand.palm_frame, **kwargs)


@pytest.mark.parametrize("params", [[float("inf"), 0.5], [float("nan"), 0.5], [0.5, 0.5, 0.5]])
def test_bad_params(hand, params):
    with pytest.raises(ValueError, match="params"):
        _pose(hand)(torch.tensor(params, dtype=torch.float64))


def test_poses_continue_beyond_the_parameter_box(hand):
    # The map is affine: a step of 0.2 past the edge moves the hand as far as 0.2 inside it does.
    pose = _pose(hand)
    inside, edge, beyond = (pose(torch.tensor(p, dtype=torch.float64))[0]
                            for p in ([0.8, -0.1], [1.0, -0.1], [1.2, -0.1]))
    assert torch.allclose(beyond[:3, 3] - edge[:3, 3], edge[:3, 3] - inside[:3, 3], atol=1e-12)
    assert torch.allclose(beyond[:3, :3], edge[:3, :3], atol=1e-12)


def test_reach_and_lateral_move_the_grasp_centre(hand):
    plain, moved = _pose(hand, standoff=0.02), _pose(hand, standoff=0.02, reach=0.03, lateral=-0.01)
    x = torch.tensor([0.3, 0.6], dtype=torch.float64)
    # The grasp centre (palm centre + reach along hand x + lateral along hand y) goes where the
    # palm centre goes without offsets; orientation is unchanged.
    centre = moved(x)[0] @ hand.palm_frame @ torch.tensor([0.03, -0.01, 0.0, 1.0], dtype=torch.float64)
    plain_palm = plain(x)[0] @ hand.palm_frame
    assert torch.allclose(centre[:3], plain_palm[:3, 3], atol=1e-12)
    assert torch.allclose(moved(x)[0, :3, :3], plain(x)[0, :3, :3], atol=1e-12)
    assert (moved.reach, moved.lateral) == (0.03, -0.01)

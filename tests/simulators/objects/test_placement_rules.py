import numpy as np
import pytest
from scipy.spatial.transform import Rotation

from simulators.objects.bounding_box import OrientedBoundingBox
from simulators.objects.catalog import Placement
from simulators.objects.placement_rules import FINGER_HALF_SPREAD, side_wrap_placement


def _box(sizes, rotation=None):
    """The OBB of a box with edge lengths ``sizes`` (x, y, z), turned by ``rotation``."""
    corners = np.array([[sx, sy, sz] for sx in (-1, 1) for sy in (-1, 1) for sz in (-1, 1)]) * np.asarray(sizes) / 2
    if rotation is not None:
        corners = corners @ rotation.as_matrix().T
    return OrientedBoundingBox.from_points(corners)


def _thumb(obb, placement):
    facet = obb.facet(placement.facet)
    return (facet.u_axis, facet.v_axis, -facet.u_axis, -facet.v_axis)[placement.thumb]


def _span(obb, placement):
    """The extent along the fingers, ``(−t) × n``: what the hand must span."""
    facet = obb.facet(placement.facet)
    fingers = np.cross(-_thumb(obb, placement), facet.normal)
    return max(abs(np.dot(fingers, facet.u_axis)) * 2 * facet.half_u, abs(np.dot(fingers, facet.v_axis)) * 2 * facet.half_v)


def test_an_upright_box_is_wrapped_from_a_side_across_its_narrow_width_with_the_thumb_down():
    obb = _box((0.055, 0.04, 0.11))  # a juice carton standing on the table
    placement = side_wrap_placement(obb)
    normal = obb.facet(placement.facet).normal
    assert abs(normal[2]) < 1e-9  # a side facet
    assert np.allclose(_thumb(obb, placement), [0, 0, -1])  # the thumb points down
    assert _span(obb, placement) == pytest.approx(0.04)  # the fingers span the narrow side
    assert abs(normal[0]) == pytest.approx(1.0)  # the palm on an x face: the fingers run along y
    spans = []
    for facet in range(6):  # no other side facet and thumb needs less span
        for thumb in range(4):
            other = Placement(facet=facet, thumb=thumb)
            if abs(obb.facet(facet).normal[2]) < 1e-9 and abs(_thumb(obb, other)[2]) > 0.99:
                spans.append(_span(obb, other))
    assert _span(obb, placement) == pytest.approx(min(spans))


def test_the_rule_follows_the_vertical_and_keeps_the_base_fields():
    obb = _box((0.055, 0.04, 0.11))
    base = Placement(reach=0.05, standoff=0.01, opposition=0.7)
    lying = side_wrap_placement(obb, up=(1.0, 0.0, 0.0), base=base)  # the carton on its side
    assert abs(obb.facet(lying.facet).normal[0]) < 1e-9
    assert np.allclose(_thumb(obb, lying), [-1, 0, 0])
    assert (lying.reach, lying.standoff, lying.opposition) == (0.05, 0.01, 0.7)


def test_a_tilted_object_gets_its_most_horizontal_facets():
    turn = Rotation.from_euler("x", 20, degrees=True)
    obb = _box((0.05, 0.07, 0.12), turn)
    placement = side_wrap_placement(obb)
    tilts = sorted(abs(obb.facet(i).normal[2]) for i in range(6))
    assert abs(obb.facet(placement.facet).normal[2]) <= tilts[3] + 1e-12
    assert _thumb(obb, placement)[2] == pytest.approx(-np.cos(np.radians(20)))


@pytest.mark.parametrize("up", [(0, 0, 0), (0, 0, np.nan), (1, 2)])
def test_a_bad_vertical_is_refused_by_name(up):
    with pytest.raises(ValueError, match="up must be"):
        side_wrap_placement(_box((0.05, 0.04, 0.1)), up=up)


def test_the_rule_keeps_every_finger_on_the_facet():
    obb = _box((0.055, 0.04, 0.11))
    placement = side_wrap_placement(obb, base=Placement(inset=0.01))
    assert placement.inset == FINGER_HALF_SPREAD  # the rule's, not the base's
    with pytest.raises(ValueError, match="inset"):
        Placement(inset=-0.001)


def test_the_finger_half_spread_is_the_hands():
    """Half the width of the four fingers across the palm, index to little, on their collision meshes."""
    import torch

    from kinematics import HandKinematics
    from kinematics.hand import link_meshes

    hand = HandKinematics()
    frames = hand(torch.zeros(1, hand.num_joints, dtype=torch.float64))
    to_palm = torch.linalg.inv(hand.palm_frame.to(torch.float64))
    across = []
    for name, mesh in link_meshes(hand.urdf_path.read_text()).items():
        if any(finger in name for finger in ("index", "medium", "pinky")):
            pose = (to_palm @ frames[name][0].to(torch.float64)).numpy()
            across.append((mesh.vertices @ pose[:3, :3].T + pose[:3, 3])[:, 1])  # palm y: across the fingers
    across = np.concatenate(across)
    assert FINGER_HALF_SPREAD == pytest.approx((across.max() - across.min()) / 2, abs=0.001)

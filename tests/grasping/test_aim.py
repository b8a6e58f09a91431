"""Approaches from above aimed along an elongated object's long axis (planner.aim_points)."""
import numpy as np
import pytest
import trimesh

from visuotactile.errors import InputError
from visuotactile.grasping.planner import AIM_SPACING, aim_points, plan_grasps
from visuotactile.grasping.quality import object_frame

TABLE = np.array([0.0, 0.0, 1.0, 0.0])          # z = 0, up +z


@pytest.fixture(scope="module")
def spatula():
    """A 19 mm handle, 15 cm long, joined to a 12 x 10 cm blade 6 mm thick, on the table.

    The blade outweighs the handle, so the centre of mass lies on the blade, which is
    thinner than a fingertip's radius: no pinch from above holds it there."""
    handle = trimesh.creation.cylinder(radius=0.0095, height=0.15, sections=32)
    handle.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    handle.apply_translation([-0.075, 0.0, 0.0095])
    blade = trimesh.creation.box((0.12, 0.10, 0.006))
    blade.apply_translation([0.06, 0.0, 0.003])
    return trimesh.util.concatenate([handle, blade])


def test_aim_points_lie_along_the_long_axis_inside_the_ends(spatula):
    center, _ = object_frame(spatula)
    assert center[0] > 0.0                       # on the blade
    points, axis = aim_points(spatula, TABLE)
    np.testing.assert_allclose(np.abs(axis), [1.0, 0.0, 0.0], atol=1e-6)
    # AIM_SPACING apart on both sides of the centre of mass, at its height
    np.testing.assert_allclose(points[:, 0] - center[0], [-2 * AIM_SPACING, -AIM_SPACING,
                                                          AIM_SPACING, 2 * AIM_SPACING])
    np.testing.assert_allclose(points[:, 1:], np.tile(center[1:], (4, 1)), atol=1e-12)
    # a bar too short for a second step on either side gets one each way
    short = trimesh.creation.box((0.12, 0.02, 0.02))
    pts, _ = aim_points(short, TABLE)
    np.testing.assert_allclose(np.sort(pts[:, 0]), [-AIM_SPACING, AIM_SPACING], atol=1e-9)


def test_no_aim_points_on_a_compact_footprint_or_from_a_tilted_table():
    box = trimesh.creation.box((0.06, 0.05, 0.08))
    points, _ = aim_points(box, TABLE)
    assert points.shape == (0, 3)
    # the long axis is the footprint's, in the table's plane, whichever way the table faces
    bar = trimesh.creation.box((0.02, 0.02, 0.20))            # long along z ...
    side = np.array([1.0, 0.0, 0.0, 0.0])                     # ... lying on the table x = 0
    points, axis = aim_points(bar, side)
    assert len(points) == 4 and abs(axis[2]) == pytest.approx(1.0)
    with pytest.raises(InputError):
        aim_points(bar, np.array([0.0, 0.0, 0.0, 1.0]))


def test_aimed_approaches_find_the_handle_the_centred_ones_miss(spatula):
    few = dict(n_directions=4, spreads=(0.0,), preshapes=(1.2,), table=TABLE,
               ranking="energy")
    centred = plan_grasps(spatula, aim=False, **few)
    assert not any(g.epsilon > 0 for g in centred)
    aimed = plan_grasps(spatula, **few)
    best = aimed[0]
    assert best.epsilon > 0.01
    # every contact on the handle, the palm from straight above, fingers across the handle
    assert np.all(best.contacts.points[:, 0] < 0.0)
    assert best.pose[:3, 2] @ TABLE[:3] == pytest.approx(-1.0)
    assert abs(best.pose[:3, 0] @ [1.0, 0.0, 0.0]) > np.cos(np.radians(31.0))


def test_a_compact_object_gets_the_same_grasps_either_way():
    box = trimesh.creation.box((0.06, 0.05, 0.04))
    box.apply_translation([0.0, 0.0, 0.02])
    few = dict(n_directions=4, spreads=(0.0,), preshapes=(1.2,), table=TABLE,
               ranking="energy")
    a, b = plan_grasps(box, **few), plan_grasps(box, aim=False, **few)
    assert len(a) == len(b) > 0
    for g, h in zip(a, b):
        np.testing.assert_array_equal(g.pose, h.pose)
        assert g.config == h.config

"""Guarded-move touches of the simulated Barrett hand behind an object."""
import numpy as np
import pytest
import trimesh

from visuotactile.errors import InputError
from visuotactile.sensing.guarded_touch import guarded_touch

R = 0.05


@pytest.fixture(scope="module")
def ball():
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=R)
    mesh.apply_translation([0.02, -0.01, 1.0])
    return mesh


def test_touches_lie_on_the_surface_from_behind(ball):
    pts = guarded_touch(ball, seed=3)
    assert pts.shape[1] == 3 and len(pts) >= 6
    centre = np.array([0.02, -0.01, 1.0])
    np.testing.assert_allclose(np.linalg.norm(pts - centre, axis=1), R, atol=6e-4)
    # the hand comes from behind (+z, away from the camera at the origin): the palm meets
    # the back of the ball; the long fingers reach round a ball this small
    assert pts[:, 2].max() > centre[2] + 0.95 * R
    assert np.mean(pts[:, 2] > centre[2]) > 0.3


def test_a_deep_object_is_touched_only_behind():
    # 40 cm deep: the fingers (16 cm) cannot reach round to the half the camera sees
    box = trimesh.creation.box((0.08, 0.08, 0.4))
    box.apply_translation([0.0, 0.0, 1.0])
    pts = guarded_touch(box, seed=1)
    assert len(pts) >= 6
    assert pts[:, 2].min() > 1.0
    assert np.isclose(pts[:, 2], 1.2, atol=3e-4).any()     # the palm on the back face


def test_camera_position_decides_the_far_side(ball):
    front = guarded_touch(ball, seed=3)
    back = guarded_touch(ball, camera_position=(0.02, -0.01, 2.0), seed=3)
    # a camera behind the ball mirrors the moves through the ball's centre plane
    # (up to the facets of the icosphere, which is not mirror symmetric)
    np.testing.assert_allclose(np.sort(back[:, 2] - 1.0), np.sort(1.0 - front[:, 2]), atol=5e-3)


def test_seeded(ball):
    a = guarded_touch(ball, seed=7)
    np.testing.assert_array_equal(a, guarded_touch(ball, seed=7))
    b = guarded_touch(ball, seed=8)
    assert a.shape != b.shape or not np.allclose(a, b)


def test_a_move_per_request(ball):
    one = guarded_touch(ball, n_moves=1, seed=0)
    six = guarded_touch(ball, n_moves=6, seed=0)
    # the first move is the same in both; the others add their own contacts
    np.testing.assert_array_equal(six[:len(one)], one)
    assert len(six) > len(one)


def test_bad_input(ball):
    with pytest.raises(InputError, match="inside the object"):
        guarded_touch(ball, camera_position=(0.02, -0.01, 1.0))
    with pytest.raises(InputError, match="at least one"):
        guarded_touch(ball, n_moves=0)

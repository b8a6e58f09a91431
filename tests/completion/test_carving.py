"""What a depth view proves: the re-rasterised image, and the bounds it puts on a field."""
import numpy as np
import pytest
import trimesh

from visuotactile.completion.carving import depth_image, observation_bounds, touch_bounds
from visuotactile.errors import InputError
from visuotactile.sensing.camera import Camera, render_depth


@pytest.fixture(scope="module")
def wall():
    """A 10 cm square facing the camera 0.9 m away, rendered."""
    box = trimesh.creation.box((0.1, 0.1, 0.02))
    box.apply_translation([0.0, 0.0, 0.91])
    return render_depth(box, Camera())


def test_pixel_pitch_is_the_cameras(wall):
    img = depth_image(wall)
    fx = Camera().intrinsics[0, 0]
    assert img.pitch == pytest.approx(1.0 / fx, rel=1e-3)
    assert img.seen.sum() == pytest.approx(len(wall), rel=0.02)


def test_lookup_gives_depth_and_silhouette_distance(wall):
    img = depth_image(wall)
    rays = np.array([[0.0, 0.0, 1.0], [0.02, -0.01, 1.0], [0.3, 0.0, 1.0]])
    z, seen, inside = img.lookup(rays * 0.5)      # any point along a ray looks up its pixel
    np.testing.assert_allclose(z[:2], 0.9, atol=1e-9)
    assert seen.tolist() == [True, True, False]
    # the square's half-width is 0.05 / 0.9 in normalised coordinates
    edge = 0.05 / 0.9 / img.pitch
    assert inside[0] == pytest.approx(edge, abs=1.0)
    assert inside[2] < 0


def test_bounds_free_in_front_solid_on_and_behind_free_beside(wall):
    img = depth_image(wall)
    w, slab = 0.002, 0.005
    pts = np.array([[0.0, 0.0, 0.80],       # in front of the wall: free
                    [0.0, 0.0, 0.90],       # on it: exactly 0.5
                    [0.0, 0.0, 0.904],      # just behind: solid
                    [0.0, 0.0, 0.95],       # far behind: unknown
                    [0.2, 0.0, 0.90]])      # beside the silhouette: free
    lower, upper = observation_bounds(pts, img, w, slab)
    np.testing.assert_allclose(upper, [0.0, 0.5, 1.0, 1.0, 0.0], atol=1e-6)
    np.testing.assert_allclose(lower, [0.0, 0.5, 1.0, 0.0, 0.0], atol=1e-6)


def test_touch_bounds_make_a_solid_ball():
    lower = touch_bounds((21, 21, 21), np.zeros(3), 0.001, [[0.010, 0.010, 0.010]],
                         radius=0.003, width=0.001)
    assert lower[10, 10, 10] == 1.0
    assert lower[13, 10, 10] == pytest.approx(0.5)
    assert lower[15, 10, 10] == 0.0 and lower[0, 0, 0] == 0.0


def test_depth_image_needs_points_in_front_of_the_camera():
    with pytest.raises(InputError, match="in front of the camera"):
        depth_image(np.array([[0.0, 0.0, -1.0], [0.1, 0.0, -1.0]]))

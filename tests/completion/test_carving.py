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


def _seen_first(target, others, camera=Camera()):
    """The points of ``target`` a camera sees in a scene with ``others``, and the rest."""
    scene = trimesh.util.concatenate([target] + others)
    pts, px = render_depth(scene, camera, return_pixels=True)
    alone, apx = render_depth(target, camera, return_pixels=True)
    z_alone = np.full((camera.height, camera.width), np.inf)
    z_alone[apx[:, 0], apx[:, 1]] = alone[:, 2]
    mine = np.abs(z_alone[px[:, 0], px[:, 1]] - pts[:, 2]) < 1e-6
    return pts[mine], pts[~mine]


def test_occluders_lift_the_silhouette_bound_only_behind_them():
    from visuotactile.completion.carving import occluder_depth

    ball = trimesh.creation.icosphere(4, radius=0.04).apply_translation([0.0, 0.0, 0.8])
    # a board 20 cm in front of the ball hides its left half (-x)
    board = trimesh.creation.box((0.1, 0.2, 0.01)).apply_translation([-0.05, 0.0, 0.6])
    obj, rest = _seen_first(ball, [board])
    img = depth_image(obj)
    hidden = occluder_depth(rest, img, bounds=np.array([[-0.1, -0.1, 0.7], [0.1, 0.1, 0.9]]))
    # on the ball's equator, left (behind the board) and right (in plain view) of the centre
    left, right = np.array([[-0.03, 0.0, 0.8]]), np.array([[0.03, 0.0, 0.8]])
    # the right sample lies inside the ball behind the surface the camera saw: never carved,
    # with the occluders or without
    assert observation_bounds(right, img, 0.002, 0.005)[1][0] == 1.0
    assert observation_bounds(right, img, 0.002, 0.005, occluders=hidden)[1][0] == 1.0
    # the left sample is outside the visible silhouette: carved without occluders...
    assert observation_bounds(left, img, 0.002, 0.005)[1][0] == 0.0
    # ...and left alone with them, since the camera never saw past the board there
    assert observation_bounds(left, img, 0.002, 0.005, occluders=hidden)[1][0] == 1.0
    # beyond the ball's outline on the right the camera did see past: still free
    far_right = np.array([[0.06, 0.0, 0.8]])
    assert observation_bounds(far_right, img, 0.002, 0.005, occluders=hidden)[1][0] == 0.0
    # an occluder behind a sample hides nothing
    behind = trimesh.creation.box((0.3, 0.3, 0.01)).apply_translation([0.0, 0.0, 1.2])
    obj2, rest2 = _seen_first(ball, [behind])
    img2 = depth_image(obj2)
    hidden2 = occluder_depth(rest2, img2, bounds=np.array([[-0.1, -0.1, 0.7], [0.1, 0.1, 0.9]]))
    assert observation_bounds(far_right, img2, 0.002, 0.005, occluders=hidden2)[1][0] == 0.0


def test_a_ball_half_hidden_keeps_its_hidden_half():
    # a perfect network (the true occupancy as its probabilities) on a ball whose left part a
    # board hides: the silhouette alone carves that part away, the occluder-aware carving
    # keeps it
    from visuotactile.completion.surface import carved_surface
    from visuotactile.grid import VoxelGrid
    from visuotactile.metrics import mesh_jaccard
    from visuotactile.voxelize import solid_occupancy

    ball = trimesh.creation.icosphere(4, radius=0.04).apply_translation([0.0, 0.0, 0.8])
    board = trimesh.creation.box((0.1, 0.2, 0.01)).apply_translation([-0.0575, 0.0, 0.6])
    obj, rest = _seen_first(ball, [board])
    grid = VoxelGrid.from_points(obj)
    truth = solid_occupancy(ball, grid).astype(np.float64)
    plain = carved_surface(truth, grid, obj)
    aware = carved_surface(truth, grid, obj, occluders=rest)
    assert plain.bounds[0, 0] > -0.025            # cut at the board's edge
    assert aware.bounds[0, 0] < grid.origin[0] + 0.002   # out to the grid's edge
    assert mesh_jaccard(aware, ball) > mesh_jaccard(plain, ball) + 0.15


def test_the_support_plane_carves_what_lies_inside_the_table():
    from visuotactile.completion.carving import support_bounds

    plane = np.array([0.0, -1.0, 0.0, 0.05])       # y = 0.05, the camera (y < 0.05) above it
    pts = np.array([[0.0, 0.0, 1.0], [0.0, 0.049, 1.0], [0.0, 0.06, 1.0]])
    np.testing.assert_allclose(support_bounds(pts, plane, 0.002), [1.0, 0.75, 0.0])

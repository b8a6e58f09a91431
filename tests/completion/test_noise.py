"""How noisy a depth cloud is: measured on the cloud, and what the carving makes of it."""
import numpy as np
import pytest
import trimesh

from visuotactile.completion.noise import (NOISE_FLOOR, NOISY_MARGIN, NOISY_SMOOTHING, SMOOTHING_RANGE,
                                          depth_noise, depth_smoothing, silhouette_margin)
from visuotactile.errors import InputError
from visuotactile.sensing.camera import Camera, render_depth
from visuotactile.sensing.noise import KinectNoise


def _rays(n=60, f=500.0):
    u, v = np.meshgrid(np.arange(-n, n), np.arange(-n, n), indexing="ij")
    return np.c_[u.ravel() / f, v.ravel() / f, np.ones(u.size)]


@pytest.mark.parametrize("sigma", [0.001, 0.003, 0.005])
def test_the_noise_of_a_wall_is_measured(sigma):
    rng = np.random.default_rng(0)
    rays = _rays()
    wall = rays * (1.0 + rng.normal(0, sigma, (len(rays), 1)))
    assert depth_noise(wall) == pytest.approx(sigma, rel=0.1)
    # lateral noise (points off the pixel grid) does not change the measure
    jitter = rays + np.c_[rng.normal(0, 0.5 / 500.0, (len(rays), 2)), np.zeros(len(rays))]
    assert depth_noise(jitter * (1.0 + rng.normal(0, sigma, (len(rays), 1)))) == \
        pytest.approx(sigma, rel=0.2)


def test_a_clean_render_is_clean_and_a_kinect_render_is_not():
    mug = trimesh.creation.cylinder(radius=0.05, height=0.12, sections=64)
    mug.apply_translation([0.0, 0.0, 1.0])
    clean = render_depth(mug, Camera())
    noisy = render_depth(mug, Camera(), noise=KinectNoise(), seed=0)
    assert depth_noise(clean) < NOISE_FLOOR and silhouette_margin(clean) == 0.0
    assert depth_noise(noisy) > 0.001 and silhouette_margin(noisy) == NOISY_MARGIN


def test_a_large_cloud_is_measured_on_a_patch():
    rng = np.random.default_rng(2)
    rays = _rays(200)                                           # 160,000 points
    wall = rays * (1.0 + rng.normal(0, 0.002, (len(rays), 1)))
    assert depth_noise(wall) == pytest.approx(0.002, rel=0.1)


def test_a_noisy_cameras_silhouette_no_longer_cuts_the_object():
    # a perfect network (the true occupancy) under a Kinect view: the outline pixels the
    # camera loses make the silhouette narrower than the rod; the widened one does not cut
    from visuotactile.completion.surface import carved_surface
    from visuotactile.grid import VoxelGrid
    from visuotactile.metrics import mesh_jaccard
    from visuotactile.voxelize import solid_occupancy

    # a marker-like rod: 2.4 cm across, the lost outline is a good part of it
    rod = trimesh.creation.cylinder(radius=0.012, height=0.12, sections=48)
    rod.apply_transform(trimesh.transformations.euler_matrix(0.4, 0.6, 0.2))
    rod.apply_translation([0.0, 0.0, 1.0])
    noisy = render_depth(rod, Camera(), noise=KinectNoise(), seed=3)
    grid = VoxelGrid.from_points(noisy)
    truth = solid_occupancy(rod, grid).astype(np.float64)
    exact = carved_surface(truth, grid, noisy, silhouette_margin=0.0)
    auto = carved_surface(truth, grid, noisy)                 # "auto": the noisy margin
    assert mesh_jaccard(auto, rod) > mesh_jaccard(exact, rod) + 0.1
    # a clean view keeps its exact silhouette
    clean = render_depth(rod, Camera())
    grid = VoxelGrid.from_points(clean)
    truth = solid_occupancy(rod, grid).astype(np.float64)
    assert np.array_equal(carved_surface(truth, grid, clean).vertices,
                          carved_surface(truth, grid, clean, silhouette_margin=0.0).vertices)


def test_a_noisy_cameras_depth_is_smoothed_along_its_surfaces():
    # a perfect network (the true occupancy) under a Kinect view of a box: the carved
    # surface passes through the observed depth, so smoothing that depth along the faces
    # brings the seen faces closer to the box and raises the mesh Jaccard
    from visuotactile.completion.surface import carved_surface
    from visuotactile.grid import VoxelGrid
    from visuotactile.metrics import mesh_jaccard
    from visuotactile.voxelize import solid_occupancy

    box = trimesh.creation.box((0.09, 0.07, 0.05))
    box.apply_transform(trimesh.transformations.euler_matrix(0.5, 0.4, 0.3))
    box.apply_translation([0.0, 0.0, 0.9])
    noisy = render_depth(box, Camera(), noise=KinectNoise(), seed=1)
    sigma = depth_noise(noisy)
    assert depth_smoothing(noisy) == (NOISY_SMOOTHING, pytest.approx(SMOOTHING_RANGE * sigma))
    grid = VoxelGrid.from_points(noisy)
    truth = solid_occupancy(box, grid).astype(np.float64)
    rough = carved_surface(truth, grid, noisy)                   # the default: none
    smooth = carved_surface(truth, grid, noisy, depth_smoothing="auto")
    assert mesh_jaccard(smooth, box) > mesh_jaccard(rough, box) + 0.002

    def seen_side_error(mesh):
        # distance to the box of the mesh's vertices that face the camera
        v = mesh.vertices[(mesh.vertex_normals * mesh.vertices).sum(axis=1) < 0]
        return np.abs(trimesh.proximity.signed_distance(box, v)).mean()

    assert seen_side_error(smooth) < 0.8 * seen_side_error(rough)
    # a clean camera's depth is left as it is
    clean = render_depth(box, Camera())
    assert depth_smoothing(clean) == (0.0, 0.0)
    grid = VoxelGrid.from_points(clean)
    truth = solid_occupancy(box, grid).astype(np.float64)
    assert np.array_equal(carved_surface(truth, grid, clean, depth_smoothing="auto").vertices,
                          carved_surface(truth, grid, clean).vertices)
    for bad in ("lots", -1.0):
        with pytest.raises(InputError, match="depth_smoothing must be a number of pixels"):
            carved_surface(truth, grid, clean, depth_smoothing=bad)

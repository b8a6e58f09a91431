"""How noisy a depth cloud is: measured on the cloud, and what the carving makes of it."""
import numpy as np
import pytest
import trimesh

from visuotactile.completion.noise import NOISE_FLOOR, NOISY_MARGIN, depth_noise, silhouette_margin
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

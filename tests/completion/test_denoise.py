"""Depth noise out of a cloud: measured on the cloud, smoothed along the rays, edges kept."""
import numpy as np
import pytest
import trimesh

from visuotactile.completion.denoise import NOISE_FLOOR, denoise_depth, depth_noise
from visuotactile.sensing.camera import Camera, render_depth


def _rays(n=60, f=500.0):
    u, v = np.meshgrid(np.arange(-n, n), np.arange(-n, n), indexing="ij")
    return np.c_[u.ravel() / f, v.ravel() / f, np.ones(u.size)]


def test_the_noise_of_a_wall_is_measured_and_smoothed_away():
    rng = np.random.default_rng(0)
    rays = _rays()
    wall = rays * (1.0 + rng.normal(0, 0.003, (len(rays), 1)))
    assert depth_noise(wall) == pytest.approx(0.003, rel=0.15)
    out = denoise_depth(wall)
    # the points moved along their own rays only
    np.testing.assert_allclose(out[:, :2] / out[:, 2:], wall[:, :2] / wall[:, 2:], atol=1e-12)
    assert np.std(out[:, 2]) < 0.3 * np.std(wall[:, 2])


def test_a_clean_cloud_is_left_exactly_as_it_is():
    box = trimesh.creation.box((0.1, 0.1, 0.1)).apply_translation([0.0, 0.0, 0.8])
    pts = render_depth(box, Camera())
    assert depth_noise(pts) < NOISE_FLOOR
    assert denoise_depth(pts) is not None and np.array_equal(denoise_depth(pts), pts)


def test_a_depth_edge_stays_sharp():
    # two walls 10 cm apart in depth, side by side in the image, 2 mm noise
    rng = np.random.default_rng(1)
    rays = _rays()
    z = np.where(rays[:, 0] < 0, 1.0, 1.1) + rng.normal(0, 0.002, len(rays))
    out = denoise_depth(rays * z[:, None])
    between = (out[:, 2] > 1.02) & (out[:, 2] < 1.08)
    assert not between.any()

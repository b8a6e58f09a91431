import numpy as np
import pytest
import trimesh

from visuotactile.grid import VoxelGrid
from visuotactile.voxelize import solid_occupancy


def _analytic_ball_counts(grid, r):
    """Exact voxel counts of a ball at the origin: centres inside, and voxels it intersects."""
    c = grid.centers().reshape(-1, 3)
    inside = np.linalg.norm(c, axis=1) <= r
    h = grid.voxel_size / 2
    nearest = np.clip(0.0, c - h, c + h)  # the voxel's point closest to the ball centre
    touches = np.linalg.norm(nearest, axis=1) <= r
    return inside.sum(), touches.sum()


def test_sphere_voxel_count_matches_analytic_volume():
    r = 0.05
    g = VoxelGrid(center=np.zeros(3), voxel_size=0.1 / 32)
    sphere = trimesh.creation.icosphere(subdivisions=5, radius=r)
    centres = solid_occupancy(sphere, g, mode="centers").sum()
    analytic_volume = 4 / 3 * np.pi * r ** 3 / g.voxel_size ** 3
    assert centres == pytest.approx(analytic_volume, rel=0.02)
    exact_inside, exact_touch = _analytic_ball_counts(g, r)
    assert centres == pytest.approx(exact_inside, rel=0.01)
    touched = solid_occupancy(sphere, g).sum()
    assert touched == pytest.approx(exact_touch, rel=0.02)
    assert touched > centres


def test_closed_mesh_matches_exact_inside_test():
    mesh = trimesh.creation.annulus(r_min=0.02, r_max=0.05, height=0.06)
    mesh.apply_transform(trimesh.transformations.rotation_matrix(0.4, [1, 1, 0]))
    g = VoxelGrid(center=np.zeros(3), voxel_size=0.0035)
    ours = solid_occupancy(mesh, g, mode="centers")
    exact = mesh.contains(g.centers().reshape(-1, 3)).reshape(g.shape)
    assert (ours != exact).sum() <= 0.002 * exact.sum()
    assert exact.sum() > 1000


def test_open_mesh_is_still_solid():
    sphere = trimesh.creation.icosphere(subdivisions=4, radius=0.05)
    keep = sphere.triangles_center[:, 2] < 0.042   # cut a cap off the top
    cut = trimesh.Trimesh(sphere.vertices, sphere.faces[keep])
    assert not cut.is_watertight
    g = VoxelGrid(center=np.zeros(3), voxel_size=0.1 / 32)
    full = solid_occupancy(sphere, g)
    ours = solid_occupancy(cut, g)
    # The centre and nearly all the ball stay occupied despite the hole.
    assert ours[20, 20, 18]
    assert ours.sum() >= 0.97 * full.sum()


def test_thin_object_between_voxel_centres_is_kept():
    plate = trimesh.creation.box((0.08, 0.08, 0.0005))
    g = VoxelGrid(center=np.array([0.0, 0.0, 0.0013]), voxel_size=0.004)
    assert solid_occupancy(plate, g, mode="centers").sum() == 0
    assert solid_occupancy(plate, g).sum() >= 20 * 20

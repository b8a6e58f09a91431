import numpy as np
import pytest

from visuotactile.errors import InputError
from visuotactile.grid import VoxelGrid, pack, unpack


def test_anchor_voxel_of_known_cloud():
    # Box from (-0.1, -0.05, 0.9) to (0.06, 0.05, 1.0): centre (-0.02, 0, 0.95), extent 0.16.
    pts = np.array([[-0.1, -0.05, 0.9], [0.06, 0.05, 1.0], [0.0, 0.0, 0.95]])
    g = VoxelGrid.from_points(pts)
    np.testing.assert_allclose(g.center, [-0.02, 0.0, 0.95])
    assert g.voxel_size == pytest.approx(0.16 / 32)
    assert g.points_to_indices(g.center[None]).tolist() == [[20, 20, 18]]
    # The longest side spans exactly 32 voxels: from index 4 to index 36 along x.
    idx = g.points_to_indices(pts[:2] + [[1e-9, 1e-9, 1e-9], [-1e-9, -1e-9, -1e-9]])
    assert idx[:, 0].tolist() == [4, 35]
    # z: 0.9 -> 18 - 10 = 8; more room behind the object (+z) than in front.
    assert idx[0, 2] == 8


def test_points_outside_are_dropped_and_centres_round_trip():
    g = VoxelGrid(center=np.zeros(3), voxel_size=0.01)
    assert g.points_to_indices(np.array([[1.0, 0, 0], [0, 0, 0]])).tolist() == [[20, 20, 18]]
    idx = np.array([[0, 0, 0], [39, 39, 39], [20, 20, 18]])
    np.testing.assert_array_equal(g.points_to_indices(g.indices_to_points(idx)), idx)
    np.testing.assert_allclose(g.centers()[3, 4, 5], g.indices_to_points([[3, 4, 5]])[0])


def test_voxelize_and_pack_round_trip():
    rng = np.random.default_rng(0)
    pts = rng.uniform(-0.1, 0.1, size=(500, 3))
    g = VoxelGrid.from_points(pts)
    occ = g.voxelize(pts)
    assert occ.shape == (40, 40, 40) and occ.dtype == bool
    assert 0 < occ.sum() <= 500
    assert pack(occ).shape == (8000,)
    np.testing.assert_array_equal(unpack(pack(occ)), occ)


@pytest.mark.parametrize("pts", [np.zeros((0, 3)), np.full((5, 3), np.nan), np.ones((4, 3))])
def test_degenerate_clouds_are_refused(pts):
    with pytest.raises(InputError):
        VoxelGrid.from_points(pts)


def test_wrong_shape_is_refused():
    with pytest.raises(InputError, match=r"\(N, 3\)"):
        VoxelGrid.from_points(np.zeros((4, 2)))


def test_point_offsets_are_each_voxels_mean_point_in_voxel_units():
    import doctest

    from visuotactile import grid as grid_module
    assert doctest.testmod(grid_module).failed == 0
    rng = np.random.default_rng(4)
    pts = rng.uniform([-0.05, -0.04, 0.95], [0.05, 0.04, 1.0], (3000, 3))
    g = VoxelGrid.from_points(pts)
    off = g.point_offsets(pts)
    occ = g.voxelize(pts)
    assert off.shape == (3, 40, 40, 40) and off.dtype == np.float32
    assert np.all(off[:, ~occ] == 0) and np.all(np.abs(off) <= 0.5)
    idx = g.points_to_indices(pts)
    for v in map(tuple, idx[:20]):         # against the definition, voxel by voxel
        mine = pts[np.all(idx == v, axis=1)]
        want = (mine.mean(0) - g.indices_to_points([v])[0]) / g.voxel_size
        np.testing.assert_allclose(off[(slice(None),) + v], want, atol=1e-5)


def test_offsets_of_a_plane_tell_its_depth_within_the_voxel():
    # a fronto-parallel plane 0.3 voxel behind a voxel layer's centre: every occupied voxel
    # says so, though the occupancy is the same for any depth within the layer
    g = VoxelGrid(center=np.zeros(3), voxel_size=0.01)
    xy = np.stack(np.meshgrid(np.linspace(-0.1, 0.1, 60), np.linspace(-0.1, 0.1, 60)), -1)
    z = g.indices_to_points([[0, 0, 10]])[0, 2] + 0.003
    pts = np.concatenate([xy.reshape(-1, 2), np.full((3600, 1), z)], 1)
    off = g.point_offsets(pts)
    occ = g.voxelize(pts)
    assert set(np.argwhere(occ)[:, 2]) == {10}
    np.testing.assert_allclose(off[2][occ], 0.3, atol=1e-6)

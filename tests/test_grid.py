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

"""The grid's mirror symmetries and test-time averaging over them."""
import doctest

import numpy as np
import pytest

from visuotactile.errors import InputError
from visuotactile.grid import VoxelGrid
from visuotactile.models import symmetry
from visuotactile.models.symmetry import (SYMMETRIES, apply_symmetry, average_over_symmetries,
                                          invert_symmetry)


def test_examples_run():
    assert doctest.testmod(symmetry).failed == 0


def test_eight_distinct_maps_each_undone_by_its_inverse():
    a = np.random.default_rng(0).random((2, 3, 4, 4, 5))
    images = {apply_symmetry(a, s).tobytes() for s in SYMMETRIES}
    assert len(SYMMETRIES) == 8 and len(images) == 8
    assert SYMMETRIES[0] == (False, False, False)
    for s in SYMMETRIES:
        np.testing.assert_array_equal(invert_symmetry(apply_symmetry(a, s), s), a)
        assert apply_symmetry(a, s).shape[-1] == 5      # depth is never touched


def test_a_mirrored_cloud_lands_in_the_mirrored_voxels():
    # the premise of the module: mirroring the scene about the cloud's box centre in x (or
    # swapping x and y) maps the 40^3 grid onto itself, voxel i to 39 - i; the two points
    # at the ends of the box's longest side lie exactly on voxel faces (20 +- 16), where
    # floor() is not symmetric, and are the only exception
    rng = np.random.default_rng(1)
    pts = rng.uniform([-0.1, -0.07, 0.9], [0.1, 0.07, 1.05], (500, 3))
    grid = VoxelGrid.from_points(pts)
    c = grid.center
    occ = grid.voxelize(pts)
    mirrored_x = pts.copy()
    mirrored_x[:, 0] = 2 * c[0] - pts[:, 0]
    swapped = np.stack([pts[:, 1] - c[1] + c[0], pts[:, 0] - c[0] + c[1], pts[:, 2]], 1)
    for moved, s in ((mirrored_x, SYMMETRIES[2]), (swapped, SYMMETRIES[4])):
        g2 = VoxelGrid.from_points(moved)
        np.testing.assert_allclose(g2.center, c, atol=1e-12)
        wrong = np.argwhere(g2.voxelize(moved) != apply_symmetry(occ, s))
        assert len(wrong) <= 4 and set(wrong[:, 0]) <= {3, 4, 35, 36}


def test_the_average_is_equivariant_even_when_the_network_is_not():
    rng = np.random.default_rng(2)
    w = rng.random((6, 6, 4))

    def lopsided(x):     # a "network" that prefers one corner of the grid
        return 1 / (1 + np.exp(-(x[:, 0] * w - 0.5)))

    x = rng.random((3, 1, 6, 6, 4)).astype(np.float32)
    p = average_over_symmetries(lopsided, x)
    assert p.shape == (3, 6, 6, 4) and p.dtype == np.float32
    for s in SYMMETRIES:
        moved = np.ascontiguousarray(apply_symmetry(x, s))
        np.testing.assert_allclose(average_over_symmetries(lopsided, moved),
                                   apply_symmetry(p, s), rtol=1e-6)
    assert not np.allclose(lopsided(x), p)


def test_bad_inputs_are_refused():
    with pytest.raises(InputError, match="B, C, X, X, Z"):
        average_over_symmetries(lambda x: x[:, 0], np.zeros((1, 1, 4, 5, 6)))
    with pytest.raises(InputError, match="expected"):
        average_over_symmetries(lambda x: x[:1, 0], np.zeros((2, 1, 4, 4, 6)))

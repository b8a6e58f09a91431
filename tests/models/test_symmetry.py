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


def _mirrored_scenes(pts, c):
    """The cloud mirrored in x about ``c``, and with x and y swapped about it, each with its
    grid symmetry."""
    mirrored_x = pts.copy()
    mirrored_x[:, 0] = 2 * c[0] - pts[:, 0]
    swapped = np.stack([pts[:, 1] - c[1] + c[0], pts[:, 0] - c[0] + c[1], pts[:, 2]], 1)
    return ((mirrored_x, SYMMETRIES[2]), (swapped, SYMMETRIES[4]))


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
    for moved, s in _mirrored_scenes(pts, c):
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


def test_offsets_of_a_mirrored_cloud_are_the_mapped_offsets():
    # the sub-voxel offsets are a vector field: mirrored with the scene, each voxel's
    # offset is its mirror voxel's with the flipped component negated (and x, y swapped)
    from visuotactile.models.symmetry import apply_symmetry_to_input, invert_symmetry_of_input
    rng = np.random.default_rng(3)
    pts = rng.uniform([-0.1, -0.07, 0.9], [0.1, 0.07, 1.05], (800, 3))
    grid = VoxelGrid.from_points(pts)
    c = grid.center
    off = grid.point_offsets(pts)
    for moved, s in _mirrored_scenes(pts, c):
        g2 = VoxelGrid.from_points(moved)
        mapped = apply_symmetry(off, s, vector_axis=0)
        same = g2.voxelize(moved) == apply_symmetry(grid.voxelize(pts), s)
        assert same.mean() > 0.999        # the box-end voxels of the test above excepted
        np.testing.assert_allclose(g2.point_offsets(moved)[:, same], mapped[:, same], atol=1e-6)
    x = np.concatenate([grid.voxelize(pts)[None], off])[None].astype(np.float32)
    for s in SYMMETRIES:
        y = apply_symmetry_to_input(x, s, "offsets")
        np.testing.assert_array_equal(y[:, 0], apply_symmetry(x[:, 0], s))
        np.testing.assert_allclose(invert_symmetry_of_input(y, s, "offsets"), x)
    with pytest.raises(InputError, match="3 components"):
        apply_symmetry(np.zeros((2, 4, 4, 4)), SYMMETRIES[1], vector_axis=0)
    with pytest.raises(InputError, match="4 channels"):
        apply_symmetry_to_input(np.zeros((1, 2, 4, 4, 4)), SYMMETRIES[1], "offsets")


def test_the_average_over_offsets_inputs_is_equivariant():
    # mirroring an "offsets" input (its vectors mapped) mirrors the averaged prediction,
    # for a network that reads the offsets lopsidedly; mapping them as plain grids does not
    from visuotactile.models.symmetry import apply_symmetry_to_input
    rng = np.random.default_rng(5)
    w = rng.random((3, 6, 6, 4))

    def reads_offsets(z):
        return 1 / (1 + np.exp(-(z[:, 0] + (z[:, 1:] * w).sum(1))))

    x = np.concatenate([rng.random((2, 1, 6, 6, 4)) > 0.5,
                        rng.uniform(-0.5, 0.5, (2, 3, 6, 6, 4))], 1).astype(np.float32)
    p = average_over_symmetries(reads_offsets, x, "offsets")
    for s in SYMMETRIES[1:]:
        moved = apply_symmetry_to_input(x, s, "offsets")
        np.testing.assert_allclose(average_over_symmetries(reads_offsets, moved, "offsets"),
                                   apply_symmetry(p, s), rtol=1e-5)
        as_grids = average_over_symmetries(reads_offsets, moved, "merged")
        assert not np.allclose(as_grids, apply_symmetry(
            average_over_symmetries(reads_offsets, x, "merged"), s), rtol=1e-3)

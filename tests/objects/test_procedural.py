"""Procedural household-like objects (visuotactile.objects.procedural)."""
import igl
import numpy as np
import pytest

from visuotactile.errors import InputError
from visuotactile.objects.procedural import (CATEGORIES, SIZE_RANGES, procedural_object,
                                             procedural_objects)

N = 5 * len(CATEGORIES)  # 55 objects, 5 of each category


@pytest.fixture(scope="module")
def objects():
    return procedural_objects(N, seed=0)


def _winding(mesh, points):
    """Generalised winding numbers, as the voxeliser uses them.

    libigl's exact winding number (hierarchical, multithreaded) varies run to run by up
    to about 1e-3 near a surface, so the tests compare with a tolerance of 0.01: inside
    is about 1, outside about 0, both far from the 0.5 threshold.
    """
    return igl.winding_number(np.asarray(mesh.vertices, dtype=np.float64),
                              np.asarray(mesh.faces, dtype=np.int64),
                              np.asarray(points, dtype=np.float64))


def _category(name):
    return name.split("_", 2)[2]


def test_every_category_in_each_cycle(objects):
    for start in range(0, N, len(CATEGORIES)):
        cycle = [_category(name) for name, _ in objects[start:start + len(CATEGORIES)]]
        assert sorted(cycle) == sorted(CATEGORIES)
    assert objects[7][0].startswith("procedural_0007_")


def test_meshes_are_light_closed_outward_and_centred(objects):
    for name, mesh in objects:
        assert np.isfinite(mesh.vertices).all(), name
        assert len(mesh.faces) <= 20_000, name
        assert mesh.is_watertight and mesh.is_winding_consistent, name
        assert mesh.volume > 0, name  # outward normals
        assert mesh.body_count == 1, name  # a mug's handle is fused to its body
        np.testing.assert_allclose(mesh.bounds.mean(axis=0), 0.0, atol=1e-9, err_msg=name)


def test_sizes_like_ycb(objects):
    for name, mesh in objects:
        longest = mesh.extents.max()
        assert 0.03 <= longest <= 0.30, name
        lo, hi = SIZE_RANGES[_category(name)]
        assert lo - 1e-12 <= longest <= hi + 1e-12, name


def test_winding_numbers_see_solids(objects):
    # the bounding-box centre of a ball, box, can, bottle is inside (winding number 1)
    for name, mesh in objects:
        if _category(name) in ("ball", "box", "can", "superquadric", "bottle"):
            assert _winding(mesh, [[0.0, 0.0, 0.0]])[0] == pytest.approx(1.0, abs=0.01), name


def test_vessels_are_open_and_thin_walled(objects):
    for name, mesh in objects:
        if _category(name) not in ("cup", "mug", "bowl", "vase"):
            continue
        (x0, y0, z0), (x1, y1, z1) = mesh.bounds
        axis_x = 0.0 if _category(name) != "mug" else _axis_of_mug(mesh)
        # on the axis, just above the inner base and halfway up, is the empty cavity
        cavity = [[axis_x, 0.0, z0 + 0.6 * (z1 - z0)], [axis_x, 0.0, z0 + 0.9 * (z1 - z0)]]
        np.testing.assert_allclose(_winding(mesh, cavity), 0.0, atol=0.01, err_msg=name)
        # just above the outer base, inside the bottom wall, is solid
        assert _winding(mesh, [[axis_x, 0.0, z0 + 0.001]])[0] == pytest.approx(1.0, abs=0.01), name
        # thin walls: far less material than the solid of the same outline
        assert mesh.volume < 0.5 * mesh.convex_hull.volume, name


def _axis_of_mug(mesh):
    """The handle sticks out along +x; the body's axis is the centre of its y extent."""
    top = mesh.vertices[mesh.vertices[:, 2] > mesh.bounds[1, 2] - 1e-4]
    return 0.5 * (top[:, 0].min() + top[:, 0].max())


def _solid_runs(mesh, start, direction, length, step=2e-4):
    """Number of separate solid stretches along a ray segment."""
    t = np.arange(0.0, length, step)
    solid = _winding(mesh, np.asarray(start) + t[:, None] * np.asarray(direction)) > 0.5
    return int(np.count_nonzero(solid[1:] & ~solid[:-1]) + solid[0])


def test_mug_has_a_handle_with_a_hole(objects):
    mugs = [(name, mesh) for name, mesh in objects if _category(name) == "mug"]
    assert len(mugs) == 5
    for name, mesh in mugs:
        # the handle adds width along +x only
        assert mesh.extents[0] > 1.25 * mesh.extents[1], name
        axis = [_axis_of_mug(mesh), 0.0, 0.0]  # on the axis, halfway up
        # from the axis through the wall and the handle: wall, gap (the handle's hole),
        # handle; the other way only the wall
        assert _solid_runs(mesh, axis, [1, 0, 0], mesh.bounds[1, 0] - axis[0]) == 2, name
        assert _solid_runs(mesh, axis, [-1, 0, 0], axis[0] - mesh.bounds[0, 0]) == 1, name
        assert _solid_runs(mesh, axis, [0, 1, 0], mesh.bounds[1, 1]) == 1, name


def test_deterministic_by_seed():
    name, mesh = procedural_object(9, seed=3)
    name2, mesh2 = procedural_object(9, seed=3)
    assert name == name2
    np.testing.assert_array_equal(mesh.vertices, mesh2.vertices)
    np.testing.assert_array_equal(mesh.faces, mesh2.faces)
    assert procedural_objects(10, seed=3)[9][0] == name
    other = procedural_object(9, seed=4)[1]
    assert other.vertices.shape != mesh.vertices.shape or not np.allclose(other.vertices,
                                                                           mesh.vertices)


def test_bad_arguments():
    with pytest.raises(InputError, match=">= 0"):
        procedural_object(-3)
    with pytest.raises(InputError, match="at least 1"):
        procedural_objects(0)


def test_a_subset_of_categories_draws_only_those():
    from visuotactile.objects.procedural import CATEGORIES, check_categories

    solid = ["ball", "box", "can"]
    names = [name for name, _ in procedural_objects(9, seed=2, categories=solid)]
    # every run of three holds each category once
    assert [sorted(n.split("_", 2)[2] for n in names[i:i + 3]) for i in (0, 3, 6)] == [solid] * 3
    # the full set, named or not, is the set it always was
    assert check_categories(None) == CATEGORIES
    full = procedural_object(9, seed=3)
    again = procedural_object(9, seed=3, categories=list(CATEGORIES))
    assert full[0] == again[0]
    np.testing.assert_array_equal(full[1].vertices, again[1].vertices)
    with pytest.raises(InputError, match="unknown procedural categories .*'jug'"):
        procedural_objects(3, categories="box,jug")
    with pytest.raises(InputError, match="none given"):
        check_categories(" , ")

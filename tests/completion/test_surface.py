"""Surface extraction: coordinates, the carved extractor's guarantees, the 2017 approximation."""
import numpy as np
import pytest
import trimesh
from scipy import ndimage

from conftest import CENTRE, RADIUS
from visuotactile import metrics
from visuotactile.completion.meshrecon import fill_column_gaps, lempitsky_smooth
from visuotactile.completion.surface import (SURFACES, erode_thick, extract_surface,
                                             keep_large_components, marching_cubes,
                                             umbrella_operator, upsample_linear)
from visuotactile.errors import InputError
from visuotactile.grid import VoxelGrid


def test_marching_cubes_maps_voxel_centres_to_metres():
    grid = VoxelGrid(center=np.array([0.1, -0.2, 1.0]), voxel_size=0.01)
    occ = np.zeros(grid.shape)
    occ[10:20, 5:15, 0:40] = 1.0              # a bar reaching both z faces of the grid
    mesh = marching_cubes(occ, grid.origin + grid.voxel_size / 2, grid.voxel_size, 0.5)
    # the surface runs halfway between occupied and empty centres, on the voxels' faces;
    # the padding closes it on the grid's boundary
    lo = grid.origin + np.array([10, 5, 0]) * 0.01
    hi = grid.origin + np.array([20, 15, 40]) * 0.01
    np.testing.assert_allclose(mesh.bounds, [lo, hi], atol=1e-6)
    assert mesh.is_watertight and mesh.volume > 0


def test_marching_cubes_of_an_empty_field_is_an_empty_mesh():
    assert len(marching_cubes(np.zeros((5, 5, 5)), np.zeros(3), 1.0).faces) == 0


def test_upsample_linear_matches_scipy_zoom():
    rng = np.random.default_rng(0)
    a = rng.random((9, 7, 5)).astype(np.float32)
    for u in (2, 3):
        ref = ndimage.zoom(a, u, order=1, mode="nearest", grid_mode=True)
        np.testing.assert_allclose(upsample_linear(a, u), ref, atol=1e-6)


def test_umbrella_operator_rows_average_neighbours_even_where_edges_are_shared_by_four_faces():
    # two voxels touching along one edge: marching cubes makes a non-manifold edge there
    occ = np.zeros((4, 4, 4))
    occ[1, 1, 1] = occ[2, 2, 1] = 1
    mesh = marching_cubes(occ, np.zeros(3), 1.0)
    L = umbrella_operator(mesh)
    np.testing.assert_allclose(np.asarray(L.sum(axis=1)).ravel(), 1.0)


def test_erode_thick_trims_thick_parts_and_keeps_thin_ones():
    field = np.zeros((30, 30, 30))
    field[5:20, 5:20, 5:20] = 1.0          # a thick block
    field[22:24, 5:25, 5:25] = 1.0         # a plate two samples thick
    out = erode_thick(field, 1.0)
    assert (out[5:20, 5:20, 5:20] > 0.5).sum() == 13 ** 3
    np.testing.assert_array_equal(out[22:24], field[22:24])


def test_keep_large_components_keeps_evidence():
    occ = np.zeros((20, 20, 20), bool)
    occ[2:12, 2:12, 2:12] = True
    occ[15, 15, 15] = True                  # a speck
    occ[18, 2, 2] = True                    # another, touched
    evidence = np.zeros_like(occ)
    evidence[18, 2, 2] = True
    kept = keep_large_components(occ, 0.1, keep=evidence)
    assert kept[5, 5, 5] and kept[18, 2, 2] and not kept[15, 15, 15]


# ---------------------------------------------------------------------------- carved
@pytest.fixture(scope="module")
def perfect(sphere_view):
    """The truth as the network's output: what an ideal network would say."""
    return ndimage.gaussian_filter(sphere_view.truth.astype(np.float32), 0.7)


def test_carved_recovers_a_sphere_from_an_ideal_output(sphere_view, perfect):
    v = sphere_view
    plain = extract_surface(perfect, v.grid, v.depth, v.tactile, method="marching-cubes")
    carved = extract_surface(perfect, v.grid, v.depth, v.tactile, method="carved")
    assert carved.is_watertight
    h_plain = metrics.hausdorff(plain, v.mesh).mean
    h_carved = metrics.hausdorff(carved, v.mesh).mean
    assert h_carved < 0.25 * v.grid.voxel_size
    assert h_carved < 0.6 * h_plain
    assert metrics.mesh_jaccard(carved, v.mesh) > 0.9


def test_carved_passes_through_the_observed_points(sphere_view):
    # a network that predicts nothing: the view alone still makes a surface at the points
    v = sphere_view
    mesh = extract_surface(np.zeros(v.grid.shape, np.float32), v.grid, v.depth, None)
    d = metrics._distances(v.depth, mesh)
    assert np.median(d) < 0.1 * v.grid.voxel_size


def test_carved_never_leaves_the_silhouette_or_comes_nearer_than_the_surface(sphere_view):
    # a network that fills the whole grid: the view carves it down to the visual hull
    v = sphere_view
    mesh = extract_surface(np.ones(v.grid.shape, np.float32), v.grid, v.depth, None,
                           smooth_iterations=0)
    vs = v.grid.voxel_size
    rays = mesh.vertices / np.linalg.norm(mesh.vertices, axis=1, keepdims=True)
    to_centre = CENTRE / np.linalg.norm(CENTRE)
    cone = np.arcsin(RADIUS / np.linalg.norm(CENTRE))     # the silhouette's half-angle
    angle = np.arccos(np.clip(rays @ to_centre, -1, 1))
    assert angle.max() < cone + vs / np.linalg.norm(CENTRE)
    # nothing in front of the visible cap
    r = np.linalg.norm(mesh.vertices - CENTRE, axis=1)
    front = mesh.vertices[:, 2] < CENTRE[2]
    assert r[front].min() > RADIUS - vs


def test_carved_makes_every_touch_solid(sphere_view):
    v = sphere_view
    mesh = extract_surface(np.zeros(v.grid.shape, np.float32), v.grid, v.depth, v.tactile)
    from visuotactile.voxelize import inside

    assert inside(mesh, v.tactile).all()


def test_surface_options_are_checked(sphere_view):
    v = sphere_view
    with pytest.raises(InputError, match="unknown surface extractor"):
        extract_surface(np.zeros(v.grid.shape), v.grid, method="poisson")
    with pytest.raises(InputError, match="shape"):
        extract_surface(np.zeros((20, 20, 20)), v.grid)
    with pytest.raises(InputError, match="level"):
        extract_surface(np.zeros(v.grid.shape), v.grid, level=1.0)
    assert set(SURFACES) == {"marching-cubes", "carved", "varley2017"}


# ---------------------------------------------------------------------------- varley2017
def test_fill_column_gaps_closes_short_gaps_after_the_first_run_only():
    occ = np.zeros((1, 4, 12), bool)
    occ[0, 0, [1, 2, 4, 5]] = True          # gap of 1 after the first run: filled
    occ[0, 1, [1, 5, 6]] = True             # gap of 3: kept
    occ[0, 2, [1, 3, 4, 7]] = True          # gap of 1, then a later gap of 2: only the first
    out = fill_column_gaps(occ, max_gap=2)
    assert out[0, 0, 1:6].all()
    np.testing.assert_array_equal(out[0, 1], occ[0, 1])
    assert out[0, 2, 1:5].all() and not out[0, 2, 5:7].any()


def test_lempitsky_smoothing_keeps_the_sign_of_every_voxel():
    X, Y, Z = np.mgrid[:30, :30, :30]
    occ = (X - 15) ** 2 + (Y - 15) ** 2 + (Z - 15) ** 2 < 8 ** 2
    f = lempitsky_smooth(occ, iterations=100)
    np.testing.assert_array_equal(f > 0, occ)
    # smoother than the binary field: the level set of a sphere comes out rounder
    rough = marching_cubes(occ.astype(float), np.zeros(3), 1.0, 0.5)
    smooth = marching_cubes(f, np.zeros(3), 1.0, 0.0)
    spread = lambda m: np.std(np.linalg.norm(m.vertices - 15, axis=1))  # noqa: E731
    assert spread(smooth) < spread(rough)


def test_varley2017_meshes_an_ideal_output(sphere_view, perfect):
    v = sphere_view
    mesh = extract_surface(perfect, v.grid, v.depth, v.tactile, method="varley2017",
                           iterations=100)
    assert metrics.mesh_jaccard(mesh, v.mesh) > 0.75


def test_carved_removes_what_the_hand_swept_through(sphere_view):
    # a network that fills the whole grid, and the guarded moves that touched the sphere:
    # the hand's path carves the visual hull's long tail behind the sphere
    from visuotactile.sensing.free_space import free_space_distance
    from visuotactile.sensing.guarded_touch import guarded_moves

    v = sphere_view
    pts, _, sweeps = guarded_moves(v.mesh, n_moves=6, seed=0, return_sweeps=True)
    field = np.ones(v.grid.shape, np.float32)
    plain = extract_surface(field, v.grid, v.depth, pts, smooth_iterations=0)
    carved = extract_surface(field, v.grid, v.depth, pts, smooth_iterations=0,
                             free_space=sweeps)
    assert carved.is_watertight
    h = v.grid.voxel_size / 2                  # the sample spacing at upsample 2
    d_plain = free_space_distance(sweeps, trimesh.sample.volume_mesh(plain, 20000))
    d_carved = free_space_distance(sweeps, trimesh.sample.volume_mesh(carved, 20000))
    assert (d_plain < -h).mean() > 0.01 and d_plain.min() < -4 * h
    assert d_carved.min() > -h               # nothing left where the hand went
    j_plain, j_carved = metrics.mesh_jaccard(plain, v.mesh), metrics.mesh_jaccard(carved, v.mesh)
    assert j_carved > j_plain + 0.02         # 0.83 -> 0.86
    # no sweeps, no change
    same = extract_surface(field, v.grid, v.depth, pts, smooth_iterations=0, free_space=[])
    np.testing.assert_array_equal(same.vertices, plain.vertices)

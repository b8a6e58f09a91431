"""The paper's baselines on a sphere: where their meshes lie and how much they complete."""
import numpy as np
import pytest
import trimesh

from conftest import CENTRE, RADIUS
from visuotactile import metrics
from visuotactile.completion import complete
from visuotactile.completion.gpis import GaussianProcessSurface, estimate_normals, thin_plate
from visuotactile.completion.hull import hull_planes
from visuotactile.completion.surface import marching_cubes, sample_implicit


def radial_error(vertices):
    """Distance of points from the true sphere's surface."""
    return np.abs(np.linalg.norm(vertices - CENTRE, axis=1) - RADIUS)


# ---------------------------------------------------------------------------- partial
def test_partial_hugs_the_observed_surface_and_fills_nothing(sphere_view):
    c = complete(sphere_view.depth, method="partial")
    vs = sphere_view.grid.voxel_size
    # a sheet one voxel thick around the visible cap
    assert np.percentile(radial_error(c.mesh.vertices), 95) < 1.0 * vs
    assert metrics.mesh_jaccard(c.mesh, sphere_view.mesh) < 0.1
    assert c.occupancy.sum() == sphere_view.grid.voxelize(sphere_view.depth).sum()


def test_partial_includes_the_touches(sphere_view):
    c = complete(sphere_view.depth, sphere_view.tactile, method="partial")
    d = metrics._distances(sphere_view.tactile, c.mesh)
    assert d.max() < sphere_view.grid.voxel_size


# ---------------------------------------------------------------------------- convex hull
def test_convex_hull_of_the_view_and_touches_is_the_sphere(sphere_view):
    c = complete(sphere_view.depth, sphere_view.tactile, method="convex-hull")
    assert c.mesh.is_watertight
    assert metrics.mesh_jaccard(c.mesh, sphere_view.mesh) > 0.8
    assert metrics.jaccard(c.occupancy, sphere_view.truth) > 0.7
    # the hull lies inside the sphere, up to the smoothing and the touches' voxel centres
    r = np.linalg.norm(c.mesh.vertices - CENTRE, axis=1)
    assert r.max() < RADIUS + sphere_view.grid.voxel_size


def test_hull_planes_of_a_cube_are_its_six_faces():
    corners = trimesh.creation.box((2, 2, 2)).vertices
    pts = np.vstack([corners, np.random.default_rng(0).uniform(-1, 1, (200, 3))])
    planes = hull_planes(pts, merge=1e-6)
    assert len(planes) == 6
    np.testing.assert_allclose(np.sort(np.abs(planes[:, 3])), np.ones(6))


def test_coplanar_points_give_a_warning_not_a_crash():
    rng = np.random.default_rng(0)
    flat = np.column_stack([rng.uniform(-0.05, 0.05, (300, 2)), np.full(300, 1.0)])
    c = complete(flat, method="convex-hull")
    assert len(c.mesh.faces) == 0 or c.mesh.volume < 1e-7
    assert len(c.mesh.faces) > 0 or c.warnings == ["the convex hull is flat: the points are coplanar"]


# ---------------------------------------------------------------------------- GPIS
def test_pca_normals_of_a_sphere_point_outwards_to_the_camera(sphere_view):
    n = estimate_normals(sphere_view.depth)
    radial = sphere_view.depth - CENTRE
    radial /= np.linalg.norm(radial, axis=1, keepdims=True)
    assert np.median(np.einsum("ij,ij->i", n, radial)) > 0.99


def test_thin_plate_kernel_values():
    R = 2.0
    np.testing.assert_allclose(thin_plate(np.array([0.0, R, 1.0]), R), [R ** 3, 0.0, 2 - 6 + 8])


def test_gp_mean_interpolates_its_observations():
    rng = np.random.default_rng(0)
    X = rng.uniform(-1, 1, (60, 3))
    y = rng.choice([-1.0, 0.0, 1.0], 60)
    gp = GaussianProcessSurface(X, y, noise=1e-9)
    np.testing.assert_allclose(gp.mean(X), y, atol=1e-4)


def test_coarse_to_fine_sampling_gives_the_full_evaluation_where_it_matters():
    # a sphere's signed distance: the refined field has the same zero set as the full one
    ax = np.linspace(-1, 1, 61)
    func = lambda p: 0.7 - np.linalg.norm(p, axis=1)  # noqa: E731
    full = func(np.stack(np.meshgrid(ax, ax, ax, indexing="ij"), -1).reshape(-1, 3)).reshape(61, 61, 61)
    calls = []
    fast = sample_implicit(lambda p: (calls.append(len(p)), func(p))[1], [ax, ax, ax])
    assert sum(calls) < 0.5 * full.size
    np.testing.assert_array_equal(fast > 0, full > 0)
    a = marching_cubes(full, [-1, -1, -1], ax[1] - ax[0], 0.0)
    b = marching_cubes(fast, [-1, -1, -1], ax[1] - ax[0], 0.0)
    np.testing.assert_allclose(a.vertices, b.vertices)


def test_gpis_at_the_papers_settings_completes_the_sphere(sphere_view):
    c = complete(sphere_view.depth, sphere_view.tactile, method="gpis")
    assert c.mesh.is_watertight
    assert metrics.mesh_jaccard(c.mesh, sphere_view.mesh) > 0.8
    assert metrics.hausdorff(c.mesh, sphere_view.mesh).mean < 0.5 * sphere_view.grid.voxel_size
    assert metrics.jaccard(c.occupancy, sphere_view.truth) > 0.8
    assert {"normals", "fit", "evaluate", "marching_cubes"} <= set(c.timings)


def test_gpis_is_seeded(sphere_view):
    a = complete(sphere_view.depth, method="gpis", n=30, seed=1)
    b = complete(sphere_view.depth, method="gpis", n=30, seed=1)
    np.testing.assert_array_equal(a.mesh.vertices, b.mesh.vertices)


def test_gpis_options_are_checked(sphere_view):
    from visuotactile.errors import InputError

    with pytest.raises(InputError, match="tactile_normals"):
        complete(sphere_view.depth, method="gpis", tactile_normals="up")
    with pytest.raises(InputError, match="d > 0"):
        complete(sphere_view.depth, method="gpis", d=0.0)

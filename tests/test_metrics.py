"""Metrics against closed forms: sphere lenses, nested cubes, identical meshes."""
import numpy as np
import pytest
import trimesh

from visuotactile import metrics
from visuotactile.errors import InputError


def sphere(radius=1.0, centre=(0.0, 0.0, 0.0), subdivisions=4):
    m = trimesh.creation.icosphere(subdivisions=subdivisions, radius=radius)
    m.apply_translation(centre)
    return m


# ---------------------------------------------------------------------------- grids
def test_jaccard_of_grids_counts_overlap():
    a = np.zeros((4, 4, 4), bool)
    b = np.zeros((4, 4, 4), bool)
    a[:2] = True          # 32 voxels
    b[1:3] = True         # 32 voxels, 16 shared
    assert metrics.jaccard(a, b) == pytest.approx(16 / 48)
    assert metrics.jaccard(a, a) == 1.0
    assert metrics.jaccard(np.zeros(3, bool), np.zeros(3, bool)) == 1.0
    assert metrics.jaccard(a, ~a) == 0.0


def test_jaccard_rejects_mismatched_shapes():
    with pytest.raises(InputError, match="same shape"):
        metrics.jaccard(np.zeros((40, 40, 40)), np.zeros((40, 40, 39)))


# ---------------------------------------------------------------------------- meshes
def test_mesh_jaccard_of_offset_spheres_is_the_lens_ratio():
    r, d = 1.0, 0.6
    lens = np.pi * (4 * r + d) * (2 * r - d) ** 2 / 12.0     # volume of the intersection
    ball = 4.0 / 3.0 * np.pi * r ** 3
    expected = lens / (2 * ball - lens)
    got = metrics.mesh_jaccard(sphere(r), sphere(r, (d, 0.0, 0.0)))
    assert got == pytest.approx(expected, abs=0.01)


def test_mesh_jaccard_of_nested_cubes_is_the_volume_ratio():
    # side 1 inside side 1.25: on an 80^3 grid over the outer cube the inner one is exactly
    # 64^3 voxels, so the ratio 1 / 1.25^3 is reproduced exactly
    inner, outer = trimesh.creation.box((1, 1, 1)), trimesh.creation.box((1.25, 1.25, 1.25))
    assert metrics.mesh_jaccard(inner, outer) == pytest.approx(1 / 1.25 ** 3, abs=1e-9)
    assert metrics.mesh_jaccard(outer, inner) == pytest.approx(1 / 1.25 ** 3, abs=1e-9)


def test_mesh_jaccard_handles_open_meshes():
    # a scanned mesh with holes still counts as solid (generalised winding numbers)
    closed = trimesh.creation.icosphere(subdivisions=3)
    holed = closed.copy()
    holed.update_faces(np.arange(len(closed.faces)) % 40 != 0)     # 2.5 % of faces missing
    assert not holed.is_watertight
    assert metrics.mesh_jaccard(holed, closed) > 0.98


def test_mesh_jaccard_of_disjoint_and_identical_meshes():
    a = sphere(1.0)
    assert metrics.mesh_jaccard(a, a.copy()) == 1.0
    assert metrics.mesh_jaccard(a, sphere(1.0, (3.0, 0, 0))) == 0.0
    assert metrics.mesh_jaccard(a, trimesh.Trimesh()) == 0.0


# ---------------------------------------------------------------------------- distances
def test_hausdorff_of_identical_meshes_is_zero():
    a = sphere(0.05)
    d = metrics.hausdorff(a, a.copy())
    assert d.mean == pytest.approx(0.0, abs=1e-12)
    assert d.max == pytest.approx(0.0, abs=1e-12)
    assert metrics.chamfer(a, a.copy()) == pytest.approx(0.0, abs=1e-12)


def test_hausdorff_of_concentric_spheres_is_the_radius_gap():
    d = metrics.hausdorff(sphere(0.05), sphere(0.06))
    # icosphere vertices lie on the sphere, face centres slightly inside: within 0.1 mm
    assert d.mean == pytest.approx(0.01, abs=1e-4)
    assert d.max == pytest.approx(0.01, abs=1e-4)


def test_hausdorff_of_nested_cubes_matches_the_closed_form():
    inner, outer = trimesh.creation.box((1, 1, 1)), trimesh.creation.box((1.25, 1.25, 1.25))
    d = metrics.hausdorff(inner, outer, n_samples=20000, seed=1)
    # every point of the inner cube is 0.125 from the outer one
    assert d.a_to_b == pytest.approx(0.125, abs=1e-9)
    # the outer cube's corners are 0.125 sqrt(3) from the inner cube's corners
    assert d.max == pytest.approx(0.125 * np.sqrt(3), abs=1e-9)
    # mean distance from an outer face to the inner cube, by the midpoint rule
    t = (np.arange(2000) + 0.5) / 2000 * 1.25 - 0.625
    e = np.maximum(np.abs(t) - 0.5, 0.0)
    face_mean = np.sqrt(0.125 ** 2 + e[:, None] ** 2 + e[None, :] ** 2).mean()
    assert d.b_to_a == pytest.approx(face_mean, abs=1e-3)
    # equal sample counts: the weighted mean is the plain mean of the two directions
    assert d.mean == pytest.approx((0.125 + face_mean) / 2, abs=1e-3)
    assert metrics.chamfer(inner, outer, n_samples=20000, seed=1) == pytest.approx(d.mean, abs=1e-3)


def test_hausdorff_weights_directions_by_sample_count():
    # vertices only (n_samples=0): 642 samples one way, 8 the other, so the weighted mean
    # lies far from the plain mean of the two directions
    a = trimesh.creation.icosphere(3, radius=0.05)
    b = trimesh.creation.box((0.2, 0.2, 0.2))
    d = metrics.hausdorff(a, b, n_samples=0)
    na, nb = len(a.vertices), len(b.vertices)
    assert (na, nb) == (642, 8)
    weighted = (na * d.a_to_b + nb * d.b_to_a) / (na + nb)
    assert d.mean == pytest.approx(weighted, rel=1e-9)
    assert abs(d.mean - (d.a_to_b + d.b_to_a) / 2) > 0.01   # the plain mean would be caught


def test_hausdorff_is_reproducible_and_seeded():
    a, b = sphere(0.05), trimesh.creation.box((0.1, 0.08, 0.06))
    assert metrics.hausdorff(a, b, seed=3) == metrics.hausdorff(a, b, seed=3)
    assert metrics.hausdorff(a, b, seed=3).mean != metrics.hausdorff(a, b, seed=4).mean


def test_distances_refuse_empty_meshes():
    with pytest.raises(InputError, match="no faces"):
        metrics.hausdorff(sphere(), trimesh.Trimesh())
    with pytest.raises(InputError, match="trimesh"):
        metrics.chamfer(sphere(), np.zeros((3, 3)))

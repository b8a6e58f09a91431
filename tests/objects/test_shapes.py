"""The geometric-shapes set (visuotactile.objects.shapes)."""
import numpy as np
import pytest

from visuotactile.errors import InputError
from visuotactile.objects.shapes import (HYPOTHESIS_DEPTHS, HYPOTHESIS_WIDTH, MAX_VIEW_TILT,
                                         PRIMITIVES, SHAPES_VIEW_ORIENTATIONS, SIZE_RANGE,
                                         geometric_shape, geometric_shapes, hypothesis_shapes,
                                         shape_pairs, shape_views, two_part_shape)
from visuotactile.sensing.camera import Camera, object_pose, render_depth


@pytest.fixture(scope="module")
def first_cycle():
    return geometric_shapes(len(shape_pairs()))


def test_first_cycle_covers_every_pairing_once(first_cycle):
    pairs = shape_pairs()
    assert len(pairs) == 60 and all(f != b for _, f, b in pairs)
    names = [name for name, _ in first_cycle]
    made = sorted((m.metadata["section"], m.metadata["front"], m.metadata["back"])
                  for _, m in first_cycle)
    assert made == sorted(pairs)
    assert len(set(names)) == 60
    assert names[7] == "shape_0007_{section}_{front}_{back}".format(**first_cycle[7][1].metadata)


def test_shapes_are_closed_convex_solids_of_the_right_size(first_cycle):
    lo, hi = SIZE_RANGE
    for name, mesh in first_cycle:
        assert mesh.is_watertight and mesh.is_winding_consistent and mesh.volume > 0, name
        assert mesh.is_convex, name
        assert np.isfinite(mesh.vertices).all()
        assert len(mesh.faces) < 5000
        assert ((mesh.extents >= lo - 1e-9) & (mesh.extents <= hi + 1e-9)).all(), name
        # canonical frame: section centred on the z axis, seam at z = 0 between the halves
        np.testing.assert_allclose(mesh.bounds.mean(axis=0)[:2], 0.0, atol=1e-12)
        assert mesh.bounds[0, 2] < 0 < mesh.bounds[1, 2]


def test_same_seed_same_shape_and_set_is_prefix_stable():
    name, mesh = geometric_shape(17, seed=4)
    name2, mesh2 = geometric_shape(17, seed=4)
    assert name == name2
    np.testing.assert_array_equal(mesh.vertices, mesh2.vertices)
    name3, mesh3 = geometric_shapes(20, seed=4)[17]
    assert name3 == name
    np.testing.assert_array_equal(mesh3.vertices, mesh.vertices)
    other = geometric_shape(17, seed=5)[1]
    assert other.vertices.shape != mesh.vertices.shape or not np.allclose(other.vertices,
                                                                           mesh.vertices)


def test_analytic_volumes():
    # box 10 x 20 cm, 5 cm deep, in front of a 6 cm pyramid: a b d1 + a b d2 / 3
    mesh = two_part_shape("rect", "box", "pyramid", 0.1, 0.2, 0.05, 0.06)
    assert mesh.volume == pytest.approx(0.1 * 0.2 * 0.05 + 0.1 * 0.2 * 0.06 / 3, rel=1e-12)
    np.testing.assert_allclose(mesh.bounds, [[-0.05, -0.1, -0.05], [0.05, 0.1, 0.06]])
    # wedge: half the box of its depth; frustum of taper k: a b d (1 + k + k^2) / 3
    mesh = two_part_shape("rect", "wedge", "frustum", 0.1, 0.1, 0.04, 0.08, taper=0.5)
    assert mesh.volume == pytest.approx(0.01 * 0.04 / 2 + 0.01 * 0.08 * 1.75 / 3, rel=1e-12)
    # cylinder and cone over a 48-gon of circumradius r: area 24 r^2 sin(2 pi / 48)
    r = 0.05
    area = 24 * r**2 * np.sin(2 * np.pi / 48)
    mesh = two_part_shape("round", "cylinder", "cone", 2 * r, 2 * r, 0.03, 0.09)
    assert mesh.volume == pytest.approx(area * 0.03 + area * 0.09 / 3, rel=1e-9)
    # dome: a half ellipsoid, 2/3 pi a b c, up to the tessellation
    mesh = two_part_shape("round", "dome", "cylinder", 0.1, 0.1, 0.05, 0.01)
    assert mesh.volume == pytest.approx(2 / 3 * np.pi * 0.05**3 + np.pi * 0.05**2 * 0.01,
                                        rel=0.02)


def test_bad_parameters():
    with pytest.raises(InputError, match="unknown back primitive 'cone' for a rect"):
        two_part_shape("rect", "box", "cone", 0.1, 0.1, 0.05, 0.05)
    with pytest.raises(InputError, match="unknown section"):
        two_part_shape("hex", "box", "box", 0.1, 0.1, 0.05, 0.05)
    with pytest.raises(InputError, match="positive"):
        two_part_shape("rect", "box", "wedge", 0.1, 0.0, 0.05, 0.05)
    with pytest.raises(InputError, match=">= 0"):
        geometric_shape(-1)
    assert set(PRIMITIVES["rect"].values()) == set(PRIMITIVES["round"].values())


def _object_frame(points, pose):
    return (points - pose[:3, 3]) @ pose[:3, :3]


def test_camera_sees_only_the_front_half():
    camera = Camera()
    # the smallest section (5 cm) with a straight back is the hardest case for a tilt
    small = two_part_shape("rect", "pyramid", "box", 0.05, 0.05, 0.03, 0.1)
    cases = [small] + [geometric_shape(i)[1] for i in range(0, 60, 7)]
    corners = SHAPES_VIEW_ORIENTATIONS[np.hypot(*SHAPES_VIEW_ORIENTATIONS[:, :2].T) > 0]
    for mesh in cases:
        for rpy in corners[::3]:
            pose = object_pose(rpy, camera)
            pts = render_depth(mesh, camera, pose=pose)
            assert len(pts) > 100
            assert _object_frame(pts, pose)[:, 2].max() < 1e-6
    # a larger tilt shows the back's side: the bound is not arbitrary
    pose = object_pose((0.0, 0.1, 0.0), camera)
    assert _object_frame(render_depth(small, camera, pose=pose), pose)[:, 2].max() > 0.05


def test_depth_cannot_tell_the_back():
    camera = Camera()
    pose = object_pose(SHAPES_VIEW_ORIENTATIONS[7], camera)
    clouds = [render_depth(two_part_shape("round", "dome", back, 0.12, 0.08, 0.04, 0.1),
                           camera, pose=pose)
              for back in ("cylinder", "cone", "wedge")]
    for other in clouds[1:]:
        assert other.shape == clouds[0].shape
        np.testing.assert_allclose(other, clouds[0], atol=1e-9)


def test_view_orientations_keep_the_tilt_small():
    assert SHAPES_VIEW_ORIENTATIONS.shape == (55, 3)
    views = shape_views(500, seed=1)
    assert views.shape == (500, 3)
    np.testing.assert_array_equal(views, shape_views(500, seed=1))
    for rpy in np.vstack([views, SHAPES_VIEW_ORIENTATIONS]):
        z_axis = object_pose(rpy)[:3, 2]  # the shape's z axis in the camera frame
        assert np.arccos(np.clip(z_axis[2], -1, 1)) <= MAX_VIEW_TILT + 1e-12
    # yaw spreads over the whole turn
    assert views[:, 2].min() < 0.2 and views[:, 2].max() > 2 * np.pi - 0.2
    wide = shape_views(200, seed=1, max_tilt=0.3)
    assert np.hypot(wide[:, 0], wide[:, 1]).max() > 0.25
    with pytest.raises(InputError):
        shape_views(0)


def test_hypotheses_set_lists_each_of_its_256_objects_once():
    table = hypothesis_shapes()
    assert len(table) == 256
    keys = {tuple(sorted(p.items())) for p in table}
    assert len(keys) == 256
    # 30 ordered pairs per section, 2 x 2 depths, and parallel or crossed ridges for the two
    # pairs whose halves both have one
    assert sum(p["back_ridge_along_y"] for p in table) == 2 * 2 * 4
    got = geometric_shapes(256, seed=3, variant="hypotheses")
    volumes = sorted(round(m.volume, 9) for _, m in got)
    assert sorted(round(two_part_shape(**p).volume, 9) for p in table) == volumes
    for name, mesh in got[:40]:
        assert mesh.is_watertight and mesh.is_convex, name
        np.testing.assert_allclose(mesh.extents[:2], HYPOTHESIS_WIDTH, atol=1e-9)
        depths = (-mesh.bounds[0, 2], mesh.bounds[1, 2])
        assert all(min(abs(d - h) for h in HYPOTHESIS_DEPTHS) < 1e-9 for d in depths), name
    # the order is the seed's; a different seed lists the same objects in another order
    other = [n.split("_", 2)[2] for n, _ in geometric_shapes(256, seed=4, variant="hypotheses")]
    assert other != [n.split("_", 2)[2] for n, _ in got]


def test_hypotheses_set_refuses_what_it_does_not_have():
    from visuotactile.dataset.build import mesh_specs

    with pytest.raises(InputError, match="256 objects"):
        geometric_shape(256, variant="hypotheses")
    with pytest.raises(InputError, match="variant"):
        geometric_shape(0, variant="fancy")
    with pytest.raises(InputError, match="256 objects"):
        mesh_specs(shapes=300, shapes_variant="hypotheses")
    assert mesh_specs(shapes=3, shapes_variant="hypotheses")[0].kind == "shape_hypotheses"

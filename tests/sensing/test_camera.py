import numpy as np
import pytest
import trimesh

from visuotactile.sensing.camera import (Camera, object_pose, render_depth, sample_views,
                                         view_orientations)
from visuotactile.sensing.noise import KinectNoise, axial_sigma


def test_view_grid_is_the_papers_726():
    v = view_orientations()
    assert v.shape == (726, 3)
    assert len(np.unique(v[:, 0])) == 11 and len(np.unique(v[:, 1])) == 6
    assert v[:, 1].min() == pytest.approx(-np.pi / 2)
    s = sample_views(10, seed=3)
    assert len(set(s)) == 10 and np.array_equal(s, sample_views(10, seed=3))
    assert not np.array_equal(s, sample_views(10, seed=4))


def test_box_front_face_depth_and_extent():
    cam = Camera()
    box = trimesh.creation.box((0.1, 0.2, 0.1))
    pts = render_depth(box, cam, pose=object_pose((0, 0, 0), cam))
    # only the face at z = 0.95 is visible (straight on)
    np.testing.assert_allclose(pts[:, 2], 0.95, atol=1e-9)
    assert pts[:, 0].max() - pts[:, 0].min() == pytest.approx(0.1, abs=0.005)
    assert pts[:, 1].max() - pts[:, 1].min() == pytest.approx(0.2, abs=0.005)
    # pixel pitch at 0.95 m is 0.95 / f; count of pixels ~ area / pitch^2
    f = cam.focal
    assert len(pts) == pytest.approx(0.1 * 0.2 / (0.95 / f) ** 2, rel=0.05)


def test_pose_argument_equals_moving_the_mesh():
    cam = Camera()
    m = trimesh.creation.capsule(height=0.1, radius=0.03)
    pose = object_pose(view_orientations()[123], cam)
    moved = m.copy()
    moved.apply_transform(pose)
    a = render_depth(moved, cam)
    b = render_depth(m, cam, pose=pose)
    assert len(a) == len(b) > 500
    np.testing.assert_allclose(a, b, atol=1e-8)


def test_kinect_noise_is_seeded_and_range_dependent():
    cam = Camera()
    sphere = trimesh.creation.icosphere(4, radius=0.08)
    pose = object_pose((0, 0, 0), cam)
    clean = render_depth(sphere, cam, pose=pose)
    a = render_depth(sphere, cam, pose=pose, noise=KinectNoise(), seed=1)
    b = render_depth(sphere, cam, pose=pose, noise=KinectNoise(), seed=1)
    np.testing.assert_array_equal(a, b)
    assert len(a) < len(clean)                 # grazing and edge pixels drop out
    assert axial_sigma(1.0) == pytest.approx(0.0012 + 0.0019 * 0.36)
    assert axial_sigma(2.0) > axial_sigma(1.0)

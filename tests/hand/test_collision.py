"""Collision and contacts against analytic shapes."""
import numpy as np
import pytest
import trimesh

from visuotactile.errors import InputError
from visuotactile.hand.collision import CONTACT_THRESHOLD, ObjectCollider, segment_distances
from visuotactile.hand.kinematics import PALM, BarrettHand, HandConfig, palm_pose_from_approach

R = 0.04


@pytest.fixture(scope="module")
def sphere():
    mesh = trimesh.creation.icosphere(subdivisions=5, radius=R)
    mesh.apply_translation([0.0, 0.0, 1.0])
    return ObjectCollider(mesh)


def palm_above(sphere, gap):
    """Open hand with its palm face ``gap`` above the sphere's top, facing down."""
    top = sphere.mesh.bounds[1, 2]
    return palm_pose_from_approach([0.0, 0.0, top + gap], [0.0, 0.0, -1.0])


def test_collision_follows_the_gap(sphere):
    hand = BarrettHand()
    for gap, expected in [(0.001, False), (-0.001, True)]:
        poses = hand.link_poses(HandConfig(), palm_above(sphere, gap))
        hits = sphere.collisions(poses)
        assert hits[PALM] == expected
        assert hits.sum() == int(expected)        # the open fingers are far from a small ball


def test_palm_contact_on_a_sphere(sphere):
    hand = BarrettHand()
    poses = hand.link_poses(HandConfig(), palm_above(sphere, 0.5 * CONTACT_THRESHOLD))
    c = sphere.contacts(poses)
    assert len(c) == 1 and c.links[0] == PALM
    # the contact is the ball's top, and its normal points out of the ball, at the palm
    np.testing.assert_allclose(c.points[0], [0.0, 0.0, 1.0 + R], atol=2e-4)
    np.testing.assert_allclose(c.normals[0], [0.0, 0.0, 1.0], atol=1e-9)
    far = sphere.contacts(hand.link_poses(HandConfig(), palm_above(sphere, 3 * CONTACT_THRESHOLD)))
    assert len(far) == 0


def test_capsule_contacts_lie_on_the_sphere(sphere):
    # a finger lying on the ball's side: the distal link touches it along its radial normal
    hand = BarrettHand()
    poses = hand.link_poses(HandConfig(), np.eye(4))
    link = 6                                      # distal_1
    direction = np.array([1.0, 0.0, 0.0])
    # the capsule's axis parallel to z, one radius (+ half the threshold) off the ball
    T = np.eye(4)
    T[:3, 3] = [0.0, 0.0, 1.0] + direction * (R + hand.distal_radius + 0.5 * CONTACT_THRESHOLD)
    poses[link] = T
    c = sphere.contacts(poses, links=[link])
    assert len(c) == 1 and c.links[0] == link
    np.testing.assert_allclose(c.points[0], [R, 0.0, 1.0], atol=3e-4)
    np.testing.assert_allclose(c.normals[0], direction, atol=1e-6)


def test_segment_distances():
    p0 = np.array([[0.0, 0, 0], [0, 0, 0], [0, 0, 0], [0, 0, 0]])
    p1 = np.array([[1.0, 0, 0], [1, 0, 0], [1, 0, 0], [1, 0, 0]])
    q0 = np.array([[0.5, 1, -1], [2, 0, 0], [0, 2, 0], [3, 4, 0]])
    q1 = np.array([[0.5, 1, 1], [3, 0, 0], [1, 2, 0], [3, 5, 0]])
    # crossing at 1 above, collinear 1 apart, parallel 2 apart, end-to-end corner (2, 4)
    np.testing.assert_allclose(segment_distances(p0, p1, q0, q1), [1.0, 1.0, 2.0, np.hypot(2, 4)])


def test_bad_mesh():
    with pytest.raises(InputError, match="0 faces"):
        ObjectCollider(trimesh.Trimesh(np.zeros((0, 3)), np.zeros((0, 3), int)))
    with pytest.raises(InputError, match="trimesh"):
        ObjectCollider(np.zeros((3, 3)))

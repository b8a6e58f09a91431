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


def _exact_distance(collider, link, pose):
    """fcl's exact distance of one link to the object (0 where they intersect)."""
    import fcl

    obj = collider._links[link]
    obj.setRotation(pose[:3, :3])
    obj.setTranslation(pose[:3, 3])
    d = fcl.distance(obj, collider._object, fcl.DistanceRequest(), fcl.DistanceResult())
    return max(d, 0.0)


def test_clearance_never_exceeds_the_true_distance():
    # random link poses around a box and a ball standing on a table slab, the bodies apart
    rng = np.random.default_rng(3)
    box = trimesh.creation.box((0.06, 0.1, 0.04))
    box.apply_translation([0.0, 0.0, 0.02])
    ball = trimesh.creation.icosphere(3, radius=0.03)
    ball.apply_translation([0.12, 0.0, 0.03])
    slab = trimesh.creation.box((1.0, 1.0, 0.02))
    slab.apply_translation([0.0, 0.0, -0.01])
    col = ObjectCollider([box, ball, slab])
    excess, useful = [], 0
    for _ in range(200):
        pose = np.eye(4)
        pose[:3, :3] = trimesh.transformations.random_rotation_matrix(rng.random(3))[:3, :3]
        pose[:3, 3] = [rng.uniform(-0.15, 0.25), rng.uniform(-0.15, 0.15), rng.uniform(0.0, 0.2)]
        for link in (PALM, 3, 6):                        # a box, a proximal and a distal capsule
            bound = col.clearance([link], pose[None])[0]
            true = _exact_distance(col, link, pose)
            excess.append(bound - true)
            useful += bound > 0.5 * true > 0.005
    assert max(excess) <= 1e-9
    # and it is no empty bound: of the some 400 poses 5 mm or more from every body, nearly
    # all get over half their distance (the median, 0.997 of it)
    assert useful > 350


def test_clearance_of_a_finger_above_a_table_is_its_height():
    # a box body's own axes are among the directions: its bound is exact along them
    slab = trimesh.creation.box((1.0, 1.0, 0.02))
    slab.apply_translation([0.0, 0.0, -0.01])
    col = ObjectCollider([slab, trimesh.creation.box((0.05, 0.05, 0.05))
                          .apply_translation([0.3, 0.3, 0.025])])
    hand = BarrettHand()
    pose = np.eye(4)
    pose[:3, 3] = [-0.2, -0.2, 0.05]            # a capsule standing upright, 5 cm up
    r, length = hand.link_shapes()[6].size
    expected = 0.05 - 0.5 * length - r
    np.testing.assert_allclose(col.clearance([6], pose[None]), [expected], atol=2e-6)


def test_bodies_collide_as_one_mesh(sphere):
    # giving the bodies apart changes no query: the collider collides their union
    hand = BarrettHand()
    slab = trimesh.creation.box((0.5, 0.5, 0.02))
    slab.apply_translation([0.0, 0.0, 1.0 - R - 0.01])
    apart = ObjectCollider([sphere.mesh, slab])
    joined = ObjectCollider(trimesh.util.concatenate([sphere.mesh, slab]))
    np.testing.assert_array_equal(apart.mesh.vertices, joined.mesh.vertices)
    rng = np.random.default_rng(0)
    for _ in range(20):
        pose = palm_above(sphere, rng.uniform(-0.02, 0.02))
        poses = hand.link_poses(HandConfig(rng.uniform(0, 1.5)), pose)
        np.testing.assert_array_equal(apart.collisions(poses), joined.collisions(poses))
        np.testing.assert_array_equal(apart.links_collide(np.arange(9), poses),
                                      joined.collisions(poses))


def test_bad_bodies():
    with pytest.raises(InputError, match="non-empty sequence"):
        ObjectCollider([])
    with pytest.raises(InputError, match="trimesh.Trimesh"):
        ObjectCollider([trimesh.creation.box(), "box.stl"])


def test_the_separating_axis_prefilter_changes_no_verdict(monkeypatch):
    # links_collide skips fcl for links a separating axis keeps off the object; the
    # verdicts must be those of fcl alone, for hands around, touching and inside a mug
    import visuotactile.hand.collision as collision

    mug = trimesh.creation.annulus(r_min=0.03, r_max=0.04, height=0.1)
    collider = ObjectCollider(mug)
    hand = BarrettHand()
    rng = np.random.default_rng(3)
    poses = []
    for _ in range(300):
        pose = palm_pose_from_approach(rng.uniform(-0.12, 0.12, 3), rng.normal(size=3),
                                       rng.uniform(0, 2 * np.pi))
        config = HandConfig(spread=rng.uniform(0, np.pi), proximal=rng.uniform(0, 2.4, 3),
                            distal=rng.uniform(0, 0.8, 3))
        poses.append(hand.link_poses(config, pose))
    links = np.arange(9)
    with_filter = [collider.links_collide(links, p) for p in poses]
    contacts = [collider.contacts(p) for p in poses]
    monkeypatch.setattr(collision, "_PREFILTER", 10 ** 6)
    without = [collider.links_collide(links, p) for p in poses]
    np.testing.assert_array_equal(with_filter, without)
    hits = np.concatenate(without)
    assert 0.05 < hits.mean() < 0.95           # the poses test both verdicts
    # the contacts too: a link the bound keeps beyond the threshold has none
    for p, found in zip(poses, contacts):
        alone = collider.contacts(p)
        np.testing.assert_array_equal(found.points, alone.points)
        np.testing.assert_array_equal(found.links, alone.links)
    assert sum(len(c) for c in contacts) > 100

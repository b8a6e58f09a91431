"""Approach to contact and autoGrasp on analytic shapes."""
import numpy as np
import pytest
import trimesh

from visuotactile.errors import InputError
from visuotactile.hand.motion import approach_to_contact, auto_grasp, guarded_close
from visuotactile.hand.collision import CONTACT_THRESHOLD, ObjectCollider, segment_distances
from visuotactile.hand.kinematics import (DISTAL_LINKS, PALM, PROXIMAL_LINKS, BarrettHand, HandConfig,
                                        palm_pose_from_approach)

HAND = BarrettHand()


def box_collider(extents, centre=(0.0, 0.0, 1.0)):
    box = trimesh.creation.box(extents)
    box.apply_translation(centre)
    return ObjectCollider(box)


def from_above(collider, height=0.15, spread=0.0):
    top = collider.mesh.bounds[1, 2]
    centre = collider.center
    pose = palm_pose_from_approach([centre[0], centre[1], top + height], [0, 0, -1.0])
    return pose, HandConfig(spread)


def test_approach_stops_within_the_threshold():
    col = box_collider((0.03, 0.06, 0.1))
    start, open_hand = from_above(col)
    pose, touched = approach_to_contact(col, start, open_hand, max_distance=0.3)
    assert touched
    gap = pose[2, 3] - col.mesh.bounds[1, 2]        # palm face above the box top
    assert 0.0 < gap <= CONTACT_THRESHOLD
    np.testing.assert_allclose(pose[:3, :3], start[:3, :3])
    assert not col.any_collision(HAND.link_poses(open_hand, pose))


def test_approach_without_object_runs_its_full_distance():
    col = box_collider((0.03, 0.06, 0.1), centre=(1.0, 0.0, 1.0))
    start = palm_pose_from_approach([0, 0, 1.2], [0, 0, -1.0])
    pose, touched = approach_to_contact(col, start, HandConfig(), max_distance=0.25)
    assert not touched
    np.testing.assert_allclose(pose[:3, 3], [0, 0, 0.95])
    with pytest.raises(InputError, match="max_distance"):
        approach_to_contact(col, start, HandConfig(), max_distance=-1)


def test_autograsp_on_a_sphere_touches_without_penetrating():
    ball = trimesh.creation.icosphere(subdivisions=4, radius=0.045)
    ball.apply_translation([0, 0, 1.0])
    col = ObjectCollider(ball)
    start, open_hand = from_above(col, spread=np.pi / 3)
    pose, _ = approach_to_contact(col, start, open_hand, max_distance=0.3)
    cfg = auto_grasp(col, pose, open_hand)
    poses = HAND.link_poses(cfg, pose)
    assert not col.collisions(poses).any()
    touching = set(col.contacts(poses).links.tolist())
    # the palm and every finger touch the ball; no joint went past its limits
    assert PALM in touching
    for f in range(3):
        assert PROXIMAL_LINKS[f] in touching or DISTAL_LINKS[f] in touching
    HAND.check(cfg)
    assert cfg.spread == pytest.approx(np.pi / 3)


def test_breakaway_keeps_the_distal_joints_closing():
    # a plate over the open hand: it covers the proximal links, not the raised distal ones,
    # so the proximal links stop on it at once and only breakaway closes the distal joints
    col = box_collider((0.23, 0.23, 0.01))
    start, open_hand = from_above(col)
    pose, _ = approach_to_contact(col, start, open_hand, max_distance=0.3)
    free = auto_grasp(col, pose, open_hand, breakaway=True)
    stuck = auto_grasp(col, pose, open_hand, breakaway=False)
    np.testing.assert_allclose(stuck.distal, stuck.proximal * HAND.coupling, atol=1e-12)
    np.testing.assert_allclose(free.proximal, stuck.proximal, atol=1e-12)
    assert np.all(free.distal >= stuck.distal - 1e-12)
    assert np.any(free.distal > stuck.distal + 0.1)
    assert not col.collisions(HAND.link_poses(free, pose)).any()


def test_fingers_close_to_their_limits_in_free_space():
    far = box_collider((0.01, 0.01, 0.01), centre=(2.0, 0.0, 0.0))
    cfg = auto_grasp(far, np.eye(4), HandConfig(0.0))
    np.testing.assert_allclose(cfg.proximal, HAND.proximal_limits[1])
    np.testing.assert_allclose(cfg.distal, HAND.proximal_limits[1] * HAND.coupling)


def test_facing_fingers_stop_on_each_other():
    # at a spread of 90 degrees fingers 1 and 2 close in one plane, towards each other, and
    # finger 3 closes into the same place: they must stop where their capsules meet
    far = box_collider((0.01, 0.01, 0.01), centre=(2.0, 0.0, 0.0))
    cfg = auto_grasp(far, np.eye(4), HandConfig(np.pi / 2))
    assert np.all(cfg.proximal < HAND.proximal_limits[1] - 0.1)
    assert cfg.proximal[0] == pytest.approx(cfg.proximal[1])
    poses = HAND.link_poses(cfg)
    caps = []
    for f in range(3):
        distal_axis = HAND.distal_link - HAND.distal_radius
        for link, r, length in ((PROXIMAL_LINKS[f], HAND.proximal_radius, HAND.proximal_link),
                                (DISTAL_LINKS[f], HAND.distal_radius, distal_axis)):
            T = poses[link]
            half = 0.5 * length * T[:3, 2]
            caps.append((f, r, T[:3, 3] - half, T[:3, 3] + half))
    gaps = [segment_distances(a[2][None], a[3][None], b[2][None], b[3][None])[0] - a[1] - b[1]
            for k, a in enumerate(caps) for b in caps[k + 1:] if a[0] != b[0]]
    # the closest pair of capsules of different fingers touch, within the threshold
    assert 0.0 <= min(gaps) <= CONTACT_THRESHOLD


def test_close_to_a_target():
    far = box_collider((0.01, 0.01, 0.01), centre=(2.0, 0.0, 0.0))
    target = HandConfig(0.0, [0.5, 1.0, 1.5], [0.3, 0.2, 0.6])
    cfg = auto_grasp(far, np.eye(4), HandConfig(0.0), target=target)
    np.testing.assert_allclose(cfg.to_array(), target.to_array(), atol=1e-12)


class EveryStep(ObjectCollider):
    """The same collider with a clearance bound that rules nothing out: GraspIt!'s loop,
    every step queried."""

    def clearance(self, links, poses):
        return np.zeros(len(np.atleast_1d(links)))


def _guarded_grasps(collider, rng, n, target=None, **kw):
    out = []
    centre, radius = collider.center, collider.radius
    for _ in range(n):
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        start = palm_pose_from_approach(centre + d * (radius + 0.2), -d, rng.uniform(0, np.pi))
        shaped = HandConfig(rng.uniform(0, np.pi / 2), np.full(3, rng.choice([0.0, 1.2])))
        pose, touched = approach_to_contact(collider, start, shaped, 2 * radius + 0.2)
        out.append((pose, touched, auto_grasp(collider, pose, shaped, target=target, **kw)))
    return out


@pytest.mark.parametrize("name", ["065-b_cups", "030_fork"])
def test_steps_passed_over_are_the_steps_that_touch_nothing(ycb_dir, name):
    # the bound only lets the motions skip queries: the hand ends where checking every step
    # puts it, bit for bit, on a cup (a handle to reach into) and a fork (thin tines), on
    # a table, with and without breakaway and towards a target; and with far fewer queries
    mesh = trimesh.load(ycb_dir / f"{name}.stl", force="mesh")
    slab = trimesh.creation.box((1.0, 1.0, 0.02))
    slab.apply_translation([*mesh.bounds.mean(axis=0)[:2], mesh.bounds[0, 2] - 0.01])
    fast, slow = ObjectCollider([mesh, slab]), EveryStep([mesh, slab])
    target = HandConfig(0.0, [1.0, 1.4, 0.8], [0.4, 0.5, 0.3])
    for kw in ({}, {"breakaway": False, "step": 0.02}, {"target": target}):
        a = _guarded_grasps(fast, np.random.default_rng(5), 12, **kw)
        b = _guarded_grasps(slow, np.random.default_rng(5), 12, **kw)
        for (pa, ta, ca), (pb, tb, cb) in zip(a, b):
            np.testing.assert_array_equal(pa, pb)
            assert ta == tb
            np.testing.assert_array_equal(ca.to_array(), cb.to_array())
    assert fast.n_queries < 0.5 * slow.n_queries


@pytest.mark.parametrize("name", ["065-b_cups", "030_fork", "013_apple"])
def test_guarded_close_ends_where_autograsp_without_breakaway_does(ycb_dir, name):
    # the swept closing of the guarded touches against GraspIt!'s loop, pass by pass: every
    # link within the bisection's tolerance of where auto_grasp leaves it, on a cup (a
    # handle to reach into), a fork (thin tines) and an apple, each on a table, from the
    # open and a pre-shaped hand; nothing penetrates, and it asks fcl less
    mesh = trimesh.load(ycb_dir / f"{name}.stl", force="mesh")
    slab = trimesh.creation.box((1.0, 1.0, 0.02))
    slab.apply_translation([*mesh.bounds.mean(axis=0)[:2], mesh.bounds[0, 2] - 0.01])
    col = ObjectCollider([mesh, slab])
    rng = np.random.default_rng(3)
    swept = looped = 0
    n_touching = 0
    for _ in range(16):
        d = rng.normal(size=3)
        d /= np.linalg.norm(d)
        start = palm_pose_from_approach(col.center + d * (col.radius + 0.2), -d,
                                        rng.uniform(0, np.pi))
        shaped = HandConfig(rng.uniform(0, np.pi), np.full(3, rng.choice([0.0, 1.2])))
        pose, touched = approach_to_contact(col, start, shaped, 2 * col.radius + 0.2)
        n_touching += touched
        q = col.n_queries
        a = auto_grasp(col, pose, shaped, breakaway=False, step=0.04)
        looped += col.n_queries - q
        q = col.n_queries
        b = guarded_close(col, pose, shaped, step=0.04)
        swept += col.n_queries - q
        assert b.spread == shaped.spread
        np.testing.assert_allclose(HAND.keypoints(b, pose), HAND.keypoints(a, pose), atol=3e-4)
        assert not col.any_collision(HAND.link_poses(b, pose))
    assert n_touching >= 8
    assert swept < looped


def test_guarded_close_in_free_space_and_on_each_other():
    far = box_collider((0.01, 0.01, 0.01), centre=(2.0, 0.0, 0.0))
    open_ = guarded_close(far, np.eye(4), HandConfig(0.0))
    np.testing.assert_allclose(open_.proximal, HAND.proximal_limits[1])
    np.testing.assert_allclose(open_.distal, HAND.proximal_limits[1] * HAND.coupling)
    # fingers 1 and 2 facing each other at 90 degrees stop where auto_grasp stops them
    for spread in (np.pi / 2, 0.8 * np.pi, np.pi):
        a = auto_grasp(far, np.eye(4), HandConfig(spread), breakaway=False)
        b = guarded_close(far, np.eye(4), HandConfig(spread))
        np.testing.assert_allclose(HAND.keypoints(b), HAND.keypoints(a), atol=3e-4)
    assert np.all(b.proximal <= HAND.proximal_limits[1])


def test_guarded_close_holds_a_finger_already_at_its_limit():
    far = box_collider((0.01, 0.01, 0.01), centre=(2.0, 0.0, 0.0))
    top = HAND.proximal_limits[1]
    start = HandConfig(0.0, [top, 0.5, 0.0], [0.2, 0.1, 0.0])
    a = auto_grasp(far, np.eye(4), start, breakaway=False)
    b = guarded_close(far, np.eye(4), start)
    np.testing.assert_allclose(b.to_array(), a.to_array(), atol=1e-9)
    assert b.proximal[0] == top and b.distal[0] == pytest.approx(HAND.distal_limits[1])


def test_free_passes_step_the_joints_as_numpy_does():
    from visuotactile.hand.motion import _free_passes

    rng = np.random.default_rng(0)
    p, d = rng.uniform(0, 1, 3), rng.uniform(0, 0.3, 3)
    vp, vd = np.full(3, 0.01), np.full(3, 0.01 / 3)
    p_end, d_end = np.array([2.44, 1.0, 2.44]), np.array([0.81, 0.81, 0.2])
    p_on, d_on = np.ones(3, bool), np.ones(3, bool)
    q, e, q_on, e_on = _free_passes(250, p, d, p_on, d_on, vp, vd, p_end, d_end, True)
    # numpy, step by step: the joints_at(1.0) of auto_grasp and its end checks
    for _ in range(250):
        tau = np.where(p_on, np.minimum(1.0, (p_end - p) / vp), 0.0)
        p = np.where(p_on, np.minimum(p + tau * vp, p_end), p)
        d = np.where(d_on, np.minimum(d + np.where(p_on, tau, 1.0) * vd, d_end), d)
        reached = p_on & (p >= p_end - 1e-12)
        p_on, d_on = p_on & ~reached, d_on & ~reached & ~(d >= d_end - 1e-12)
    np.testing.assert_array_equal(q, p)
    np.testing.assert_array_equal(e, d)
    np.testing.assert_array_equal(q_on, p_on)
    np.testing.assert_array_equal(e_on, d_on)
    assert not q_on[1] and q[1] == 1.0                  # finger 2 reached its end on the way


def test_a_step_that_is_not_positive_is_refused():
    col = box_collider((0.03, 0.06, 0.1))
    start, open_hand = from_above(col)
    with pytest.raises(InputError, match="positive number of metres"):
        approach_to_contact(col, start, open_hand, max_distance=0.3, step=0.0)
    with pytest.raises(InputError, match="positive number of radians"):
        auto_grasp(col, start, open_hand, step=-0.01)


# ----------------------------------------------------------------- closing along a table
def _marker_on_table():
    """A 19 mm marker lying along x on the table z = 0, with the table as an obstacle."""
    from visuotactile.plane import table_slab

    marker = trimesh.creation.cylinder(radius=0.0095, height=0.127, sections=48)
    marker.apply_transform(trimesh.transformations.rotation_matrix(np.pi / 2, [0, 1, 0]))
    marker.apply_translation([0.0, 0.0, 0.0095])
    table = np.array([0.0, 0.0, 1.0, 0.0])
    scene = ObjectCollider([marker, table_slab(table, marker.bounds.mean(axis=0))])
    return ObjectCollider(marker), scene, table


def _landed(scene, proximal=1.2):
    # from straight above, the fingers' closing plane across the marker (palm y along -y)
    start = palm_pose_from_approach([0.0, 0.0, 0.3], [0, 0, -1.0], np.pi / 2)
    shaped = HandConfig.coupled(0.0, np.full(3, proximal))
    pose, touched = approach_to_contact(scene, start, shaped, max_distance=0.3)
    assert touched
    return pose, shaped


def test_sliding_tips_meet_a_marker_at_its_middle():
    from visuotactile.hand.clearance import hand_clearance
    from visuotactile.hand.motion import slide_grasp

    marker, scene, table = _marker_on_table()
    pose, shaped = _landed(scene)
    # the pre-shaped tips land on the table, 2 cm or more out from the marker's sides
    assert hand_clearance(HAND, pose, shaped, table) < 2 * CONTACT_THRESHOLD
    held = auto_grasp(scene, pose, shaped)
    rising = marker.contacts(HAND.link_poses(held, pose))
    slid_pose, slid = slide_grasp(scene, pose, shaped, table)
    sliding = marker.contacts(HAND.link_poses(slid, slid_pose))
    # with the palm held the tips rise as they close and meet the marker 4 mm above its
    # 9.5 mm middle; following them down, the palm descends 6 mm and they meet it there
    assert rising.points[:, 2].min() > 0.013
    assert 0.003 < pose[2, 3] - slid_pose[2, 3] < 0.01
    assert set(sliding.links.tolist()) == set(DISTAL_LINKS)
    np.testing.assert_allclose(sliding.points[:, 2], 0.0095, atol=0.0012)
    assert np.abs(sliding.normals[:, 2]).max() < 0.12          # squeezing it sideways
    # the hand ends on the table, not in it: within the rise of the last step of closing,
    # taken after the palm's last descent (SLIDE_RISE, 1.5 mm)
    assert -1e-6 < hand_clearance(HAND, slid_pose, slid, table) < 0.0016
    np.testing.assert_allclose(slid_pose[:3, :3], pose[:3, :3])


def test_sliding_closes_as_autograsp_where_the_hand_is_not_on_the_table():
    from visuotactile.hand.motion import slide_grasp

    marker, scene, table = _marker_on_table()
    pose, shaped = _landed(scene)
    lifted = pose.copy()
    lifted[2, 3] += 0.02                        # 2 cm above where the tips would land
    out_pose, out = slide_grasp(scene, lifted, shaped, table)
    np.testing.assert_array_equal(out_pose, lifted)
    np.testing.assert_array_equal(out.proximal, auto_grasp(scene, lifted, shaped).proximal)
    # an approach far from straight down (80 degrees) does not follow the table either
    side = palm_pose_from_approach([0.0, 0.2, 0.05], [0, -1.0, -0.18], 0.0)
    np.testing.assert_array_equal(slide_grasp(scene, side, shaped, table)[0], side)


def test_sliding_towards_a_target_stops_there():
    from visuotactile.hand.motion import slide_grasp

    marker, scene, table = _marker_on_table()
    pose, shaped = _landed(scene)
    target = HandConfig.coupled(0.0, np.full(3, 1.3))
    out_pose, out = slide_grasp(scene, pose, shaped, table, target=target)
    np.testing.assert_allclose(out.proximal, 1.3)
    assert out_pose[2, 3] < pose[2, 3]
    with pytest.raises(InputError, match="step"):
        slide_grasp(scene, pose, shaped, table, step=0.0)

"""Barrett BH8-280 kinematics against hand-worked values from the published dimensions."""
import numpy as np
import pytest

from visuotactile.errors import InputError
from visuotactile.hand.kinematics import (DISTAL_LINKS, JOINT_NAMES, LINK_NAMES, PROXIMAL_LINKS,
                                        BarrettHand, HandConfig, palm_pose_from_approach)

HAND = BarrettHand()
REST = np.deg2rad(42.46)


def test_open_hand_fingertips():
    # open: proximal links flat and pointing outwards, distal links raised by the rest offset
    tips = HAND.fingertips(HandConfig())
    reach = 0.070 + 0.055 * np.cos(REST)
    height = -0.001 + 0.055 * np.sin(REST)
    np.testing.assert_allclose(tips[0], [0.025, 0.050 + reach, height], atol=1e-12)
    np.testing.assert_allclose(tips[1], [-0.025, 0.050 + reach, height], atol=1e-12)
    np.testing.assert_allclose(tips[2], [0.0, -0.050 - reach, height], atol=1e-12)


def test_fingertip_with_proximal_upright():
    # proximal at 90 degrees stands the link straight up; the distal link then leans inwards
    cfg = HandConfig(0.0, [np.pi / 2] * 3, [0.0] * 3)
    tips = HAND.fingertips(cfg)
    angle = np.pi / 2 + REST
    inwards = -0.055 * np.cos(angle)            # positive: past the joint towards the palm centre
    z = -0.001 + 0.070 + 0.055 * np.sin(angle)
    np.testing.assert_allclose(tips[2], [0.0, -0.050 + inwards, z], atol=1e-12)
    np.testing.assert_allclose(tips[0], [0.025, 0.050 - inwards, z], atol=1e-12)


def test_spread_turns_fingers_one_and_two():
    # at 90 degrees fingers 1 and 2 face each other along x; at 180 they sit beside finger 3
    tips = HAND.fingertips(HandConfig(np.pi / 2))
    reach = 0.050 + 0.070 + 0.055 * np.cos(REST)
    np.testing.assert_allclose(tips[0, :2], [0.025 + reach, 0.0], atol=1e-12)
    np.testing.assert_allclose(tips[1, :2], [-0.025 - reach, 0.0], atol=1e-12)
    tips = HAND.fingertips(HandConfig(np.pi))
    np.testing.assert_allclose(tips[0, 1], tips[2, 1], atol=1e-12)
    np.testing.assert_allclose(tips[1, 1], tips[2, 1], atol=1e-12)


def test_palm_pose_moves_keypoints_rigidly():
    cfg = HandConfig.coupled(0.4, [0.3, 0.8, 1.2])
    T = palm_pose_from_approach([0.1, -0.2, 1.0], [0.3, -1.0, 0.5], roll=0.7)
    local = HAND.keypoints(cfg)
    world = HAND.keypoints(cfg, T)
    np.testing.assert_allclose(world[0], [0.1, -0.2, 1.0])
    approach = np.array([0.3, -1.0, 0.5])
    np.testing.assert_allclose(T[:3, 2], approach / np.linalg.norm(approach))
    # rigid: pairwise distances kept
    d0 = np.linalg.norm(local[:, None] - local[None], axis=2)
    d1 = np.linalg.norm(world[:, None] - world[None], axis=2)
    np.testing.assert_allclose(d0, d1, atol=1e-12)


def test_link_poses_are_rigid_and_follow_the_fingers():
    cfg = HandConfig(0.9, [0.2, 1.0, 2.0], [0.1, 0.5, 0.8])
    poses = HAND.link_poses(cfg)
    assert poses.shape == (len(LINK_NAMES), 4, 4)
    for T in poses:
        np.testing.assert_allclose(T[:3, :3] @ T[:3, :3].T, np.eye(3), atol=1e-12)
        assert np.linalg.det(T[:3, :3]) == pytest.approx(1.0)
    for f in range(3):
        (p, q, tip), _ = HAND.finger_points(f, cfg.spread, cfg.proximal[f], cfg.distal[f])
        np.testing.assert_allclose(poses[PROXIMAL_LINKS[f], :3, 3], (p + q) / 2, atol=1e-12)
        # the distal capsule's axis ends one radius short of the fingertip
        T = poses[DISTAL_LINKS[f]]
        end = T[:3, 3] + T[:3, 2] * (HAND.distal_link - HAND.distal_radius) / 2
        np.testing.assert_allclose(end + HAND.distal_radius * T[:3, 2], tip, atol=1e-12)


def test_config_round_trip_and_coupling():
    cfg = HandConfig.coupled(0.5, [0.3, 0.6, 0.9])
    np.testing.assert_allclose(cfg.distal, [0.1, 0.2, 0.3])
    q = cfg.to_array()
    assert len(q) == len(JOINT_NAMES) == 7
    assert HandConfig.from_array(q) == cfg
    assert HandConfig.from_array(q + 0.01) != cfg


def test_limits():
    assert HAND.proximal_limits[1] == pytest.approx(2.443, abs=1e-3)
    assert HAND.distal_limits == (0.0, 0.84)
    HAND.check(HandConfig.coupled(np.pi, [2.44] * 3))
    with pytest.raises(InputError, match="proximal_2"):
        HAND.check(HandConfig(0.0, [0.0, 2.6, 0.0], [0.0] * 3))
    clipped = HAND.clip(HandConfig(4.0, [3.0, -1.0, 1.0], [1.0, 0.0, 0.0]))
    np.testing.assert_allclose(clipped.to_array(),
                               [np.pi, HAND.proximal_limits[1], 0, 1, 0.84, 0, 0])


def test_bad_input():
    with pytest.raises(InputError, match="3 numbers"):
        HandConfig(0.0, [0.0, 0.0], [0.0] * 3)
    with pytest.raises(InputError, match="7 joint values"):
        HandConfig.from_array(np.zeros(6))
    with pytest.raises(InputError, match="non-zero"):
        palm_pose_from_approach([0, 0, 0], [0, 0, 0])


def test_all_fingers_at_once_equal_each_finger():
    hand = BarrettHand()
    rng = np.random.default_rng(0)
    for _ in range(50):
        spread = rng.uniform(0, np.pi)
        p, d = rng.uniform(0, 2.4, 3), rng.uniform(0, 0.84, 3)
        each = np.stack([hand.finger_link_poses(f, spread, p[f], d[f]) for f in range(3)])
        bases = [hand.finger_base(f, spread) for f in range(3)]
        np.testing.assert_array_equal(hand.fingers_link_poses(spread, p, d), each)
        np.testing.assert_array_equal(hand.fingers_link_poses(spread, p, d, bases), each)


def test_a_finger_swept_at_once_equals_each_pose():
    # a closing's joint values along a straight line in joint space, at three spreads
    hand = BarrettHand()
    p = np.linspace(0.0, hand.proximal_limits[1], 25)
    d = np.minimum(p * hand.coupling, hand.distal_limits[1])
    for f, spread in ((0, 0.3), (1, 1.7), (2, 2.9)):
        one_by_one = np.stack([hand.finger_link_poses(f, spread, a, b) for a, b in zip(p, d)])
        swept = hand.finger_sweep_poses(f, spread, p, d)
        np.testing.assert_allclose(swept, one_by_one, atol=1e-15)
        known_base = hand.finger_sweep_poses(f, spread, p, d, hand.finger_base(f, spread))
        np.testing.assert_array_equal(known_base, swept)
    with pytest.raises(InputError, match="same length"):
        hand.finger_sweep_poses(0, 0.0, [0.1, 0.2], [0.1])

"""The free space a guarded move proves: the swept volume of the hand."""
import numpy as np
import pytest
import trimesh

from visuotactile.errors import InputError
from visuotactile.hand.collision import ObjectCollider
from visuotactile.hand.kinematics import BarrettHand, HandConfig
from visuotactile.sensing.free_space import HandSweep, free_space_distance
from visuotactile.sensing.guarded_touch import guarded_moves


def _box_sd(p, half):
    q = np.abs(p) - half
    return np.linalg.norm(np.maximum(q, 0), axis=-1) + np.minimum(q.max(-1), 0)


def _capsule_sd(p, r, length):
    z = np.clip(p[..., 2], -length / 2, length / 2)
    d = p.copy()
    d[..., 2] -= z
    return np.linalg.norm(d, axis=-1) - r


def _sampled_distance(sweep, points, approach_steps=150, close_steps=150):
    """The hand's primitives at many poses along the move, the least distance to any."""
    hand = BarrettHand()
    shapes = hand.link_shapes()
    open_hand = HandConfig(spread=sweep.spread)
    placements = []
    for t in np.linspace(0, 1, approach_steps + 1):
        pose = sweep.start.copy()
        pose[:3, 3] += t * (sweep.stop[:3, 3] - sweep.start[:3, 3])
        placements.append(hand.link_poses(open_hand, pose))
    if sweep.closed is not None:
        q0 = open_hand.to_array()
        for t in np.linspace(0, 1, close_steps + 1):
            config = HandConfig.from_array(q0 + t * (sweep.closed - q0))
            placements.append(hand.link_poses(config, sweep.stop))
    best = np.full(len(points), np.inf)
    for poses in placements:
        for shape, T in zip(shapes, poses):
            local = (points - T[:3, 3]) @ T[:3, :3]
            d = (_box_sd(local, np.array(shape.size) / 2) if shape.kind == "box"
                 else _capsule_sd(local, *shape.size))
            np.minimum(best, d, out=best)
    return best


@pytest.fixture(scope="module")
def sweep():
    start = np.eye(4)
    start[:3, :3] = trimesh.transformations.rotation_matrix(0.4, [1, 1, 0])[:3, :3]
    stop = start.copy()
    stop[:3, 3] = start[:3, 3] + 0.07 * start[:3, 2]      # 7 cm along the palm's axis
    closed = HandConfig.coupled(0.6, [1.1, 0.8, 1.4]).to_array()
    return HandSweep(start, stop, 0.6, closed)


def test_distance_matches_the_hand_moved_in_fine_steps(sweep):
    rng = np.random.default_rng(0)
    pts = rng.uniform([-0.15, -0.15, -0.05], [0.15, 0.15, 0.2], size=(6000, 3))
    ours = free_space_distance([sweep], pts, closing_steps=None)
    ref = _sampled_distance(sweep, pts)
    near = np.abs(ref) < 0.01
    assert near.sum() > 500 and (ref < 0).sum() > 300
    # the approach is exact and the closing a little inside it: within a millimetre or so
    assert np.percentile(np.abs(ours[near] - ref[near]), 99) < 1e-3
    assert np.abs(ours[near] - ref[near]).max() < 3e-3
    # and never calls free what the hand did not sweep
    assert not np.any((ours < 0) & (ref > 1e-5))
    # far points may be left at inf when only near distances are asked for
    cut = free_space_distance([sweep], pts, within=0.005, closing_steps=None)
    close = ours < 0.005
    np.testing.assert_allclose(cut[close], ours[close], atol=1e-12)
    assert np.all(cut[~close] >= 0.005)
    # the closed hand alone is a part of the whole sweep
    final = free_space_distance([sweep], pts)
    assert np.all(final >= ours - 1e-12) and (final < 0).sum() < (ours < 0).sum()
    with pytest.raises(InputError, match="closing_steps"):
        free_space_distance([sweep], pts, closing_steps=0)


def test_margin_shrinks_the_volume(sweep):
    pts = np.random.default_rng(1).uniform(-0.2, 0.25, size=(5000, 3))
    d0 = free_space_distance([sweep], pts)
    d1 = free_space_distance([sweep], pts, margin=0.002)
    np.testing.assert_allclose(d1, d0 + 0.002)
    assert (d1 < 0).sum() < (d0 < 0).sum()
    with pytest.raises(InputError, match="margin"):
        free_space_distance([sweep], pts, margin=-1.0)


def test_guarded_moves_sweep_up_to_the_object_and_never_into_it():
    ball = trimesh.creation.icosphere(subdivisions=4, radius=0.05)
    ball.apply_translation([0.0, 0.0, 1.0])
    collider = ObjectCollider(ball)
    pts, moves, sweeps = guarded_moves(ball, n_moves=4, seed=2, collider=collider,
                                       return_sweeps=True)
    assert len(sweeps) == 4 and all(s is not None for s in sweeps)
    assert all(s.closed is not None for s in sweeps)    # a 10 cm ball: every move touches
    # every contact is on the swept volume's surface (the link that touched it)
    d = free_space_distance(sweeps, pts)
    assert np.all(np.abs(d) < 1e-3)
    # and no part of the ball is inside the swept volume (the contact threshold aside)
    inside = trimesh.sample.volume_mesh(ball, 20000)
    assert free_space_distance(sweeps, inside).min() > -3e-4
    # the sweeps are free space the camera cannot see: behind the ball, plenty of it
    behind = np.random.default_rng(0).uniform([-0.08, -0.08, 1.05], [0.08, 0.08, 1.2], (5000, 3))
    assert (free_space_distance(sweeps, behind) < 0).mean() > 0.2
    # the same contacts as without the sweeps
    np.testing.assert_array_equal(guarded_moves(ball, n_moves=4, seed=2, collider=collider)[0],
                                  pts)


def test_sweep_moves_with_its_frame_and_reads_back(sweep):
    T = trimesh.transformations.rotation_matrix(1.0, [0, 0, 1], point=[0.1, 0.0, 0.0])
    T[:3, 3] += [0.0, 0.3, 1.0]
    pts = np.random.default_rng(2).uniform(-0.2, 0.25, size=(3000, 3))
    moved = sweep.transformed(T)
    np.testing.assert_allclose(free_space_distance([moved], pts @ T[:3, :3].T + T[:3, 3]),
                               free_space_distance([sweep], pts), atol=1e-12)
    back = HandSweep.from_dict(sweep.to_dict())
    np.testing.assert_array_equal(back.start, sweep.start)
    np.testing.assert_array_equal(back.closed, sweep.closed)
    with pytest.raises(InputError, match="start_pose"):
        HandSweep.from_dict({"stop_pose": np.eye(4).tolist()})
    with pytest.raises(InputError, match="4x4"):
        HandSweep(np.eye(3), np.eye(4), 0.0)
    with pytest.raises(InputError, match="7 joint"):
        HandSweep(np.eye(4), np.eye(4), 0.0, closed=[0.1, 0.2])
    assert np.all(np.isinf(free_space_distance([], pts)))

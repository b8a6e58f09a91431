"""Active touch: candidate guarded moves and their uncertainty scores (no network, no truth)."""
import numpy as np
import pytest
import trimesh

from visuotactile.errors import InputError
from visuotactile.grid import VoxelGrid
from visuotactile.hand.collision import ObjectCollider
from visuotactile.hand.kinematics import BarrettHand, HandConfig
from visuotactile.sensing.active import (candidate_moves, check_policy, choose_move,
                                         hand_sample_points, score_moves)
from visuotactile.sensing.guarded_touch import execute_move, guarded_moves, random_moves


@pytest.fixture(scope="module")
def two_hypotheses():
    """A block seen from the front whose back is either flat or 3 cm deeper.

    The left half of the back (x < 0) is known to end at z index 30; the right half is a
    coin toss between ending at 20 and at 30: the two hypotheses differ only there.
    """
    grid = VoxelGrid(center=np.array([0.0, 0.0, 1.0]), voxel_size=0.003)
    p = np.zeros(grid.shape, np.float32)
    p[4:36, 4:36, 10:20] = 1.0
    p[4:20, 4:36, 20:30] = 1.0
    p[20:36, 4:36, 20:30] = 0.5
    return grid, p


def test_the_chosen_move_lands_where_the_hypotheses_differ(two_hypotheses):
    grid, p = two_hypotheses
    moves = candidate_moves(grid=grid, probabilities=p, n=64, seed=0)
    i, scores = choose_move("uncertainty", moves, grid=grid, probabilities=p)
    assert scores.score[i] == scores.score.max() > 0
    land = grid.points_to_indices(scores.landing[i:i + 1])[0]
    # on the uncertain right half, at its back (the first of the two hypotheses it meets)
    assert land[0] >= 20 and 27 <= land[2] <= 30
    # moves landing on the certain left half score less than those on the uncertain half
    hit = np.isfinite(scores.landing[:, 0])
    x = grid.points_to_indices(np.nan_to_num(scores.landing))[:, 0]
    left, right = hit & (x < 16), hit & (x >= 24)
    assert left.any() and right.any()
    assert np.median(scores.score[right]) > 2 * np.median(scores.score[left])


def test_contacts_made_already_count_as_known(two_hypotheses):
    grid, p = two_hypotheses
    moves = candidate_moves(grid=grid, probabilities=p, n=16, seed=1)
    free = score_moves(moves, grid=grid, probabilities=p)
    # every uncertain voxel touched: nothing left to learn but the certain block
    uncertain = grid.indices_to_points(np.argwhere(p == 0.5))
    known = score_moves(moves, grid=grid, probabilities=p, touched=uncertain)
    assert known.score.max() < 0.05 * free.score.max()
    # the block itself still stops every move that reaches it
    np.testing.assert_allclose(known.contact, free.contact)


def test_candidates_start_behind_the_object_and_move_towards_the_camera(two_hypotheses):
    grid, p = two_hypotheses
    moves = candidate_moves(grid=grid, probabilities=p, n=64, seed=2)
    assert len(moves) == 64
    d = np.stack([m.direction for m in moves])
    towards = -grid.center / np.linalg.norm(grid.center)
    tilt = np.degrees(np.arccos(np.clip(d @ towards, -1, 1)))
    assert tilt.max() <= 35.0 + 1e-6 and tilt.max() > 20.0
    starts = np.stack([m.position for m in moves])
    assert starts[:, 2].min() > grid.bounds[1, 2] - 0.03     # beyond the grid's back
    spreads = np.array([m.spread for m in moves])
    assert 0 <= spreads.min() and spreads.max() <= np.pi / 2
    d0 = moves[0].to_dict()
    assert np.array(d0["start_pose"]).shape == (4, 4) and d0["travel_m"] > 0


def test_on_a_table_candidates_tilt_about_the_level_line_and_start_above_it(two_hypotheses):
    from visuotactile.hand.clearance import hand_clearance
    from visuotactile.sensing.guarded_touch import TABLE_CLEARANCE

    grid, p = two_hypotheses
    # a table whose top is the block's underside (+y down in the camera frame), the camera
    # above it looking down: the straight line of sight behind the block runs under it
    occupied = grid.indices_to_points(np.argwhere(p > 0.5))
    table = np.zeros(4)
    table[:3] = [0.0, -np.cos(0.3), -np.sin(0.3)]             # tilted: the camera looks down
    table[3] = -float((occupied @ table[:3]).min())
    plain = candidate_moves(grid=grid, probabilities=p, n=64, seed=2)
    hand = BarrettHand()
    below = [hand_clearance(hand, m.start, HandConfig(spread=m.spread), table) for m in plain]
    assert min(below) < 0.0
    moves = candidate_moves(grid=grid, probabilities=p, n=64, seed=2, table=table)
    up = table[:3]
    level = -grid.center + (grid.center @ up) * up
    level /= np.linalg.norm(level)
    d = np.stack([m.direction for m in moves])
    tilt = np.degrees(np.arccos(np.clip(d @ level, -1, 1)))
    assert tilt.max() <= 35.0 + 1e-6 and tilt.max() > 20.0
    assert (d @ up).max() <= 1e-9                              # level or downwards
    clear = [hand_clearance(hand, m.start, HandConfig(spread=m.spread), table) for m in moves]
    assert min(clear) >= TABLE_CLEARANCE - 1e-9


def test_what_lies_below_the_table_is_worth_nothing(two_hypotheses):
    from visuotactile.sensing.active import score_moves

    grid, p = two_hypotheses
    moves = candidate_moves(grid=grid, probabilities=p, n=32, seed=4)
    free = score_moves(moves, grid=grid, probabilities=p).score
    # a table whose top is above the whole block (+y is down in the camera frame): the
    # block lies inside it, so no move can learn anything there
    top = float(grid.indices_to_points(np.argwhere(p > 0))[:, 1].min()) - 0.01
    table = np.array([0.0, -1.0, 0.0, top])
    assert free.max() > 0
    np.testing.assert_allclose(score_moves(moves, grid=grid, probabilities=p,
                                           table=table).score, 0.0, atol=1e-9)
    # a table under the block changes nothing
    under = np.array([0.0, -1.0, 0.0, top + 0.2])
    np.testing.assert_allclose(score_moves(moves, grid=grid, probabilities=p,
                                           table=under).score, free)


def test_candidates_are_seeded(two_hypotheses):
    grid, p = two_hypotheses
    a = candidate_moves(grid=grid, probabilities=p, n=8, seed=5)
    b = candidate_moves(grid=grid, probabilities=p, n=8, seed=5)
    c = candidate_moves(grid=grid, probabilities=p, n=8, seed=6)
    for x, y in zip(a, b):
        np.testing.assert_array_equal(x.start, y.start)
        assert x.spread == y.spread
    assert not np.allclose(a[0].start, c[0].start)


def test_hand_points_follow_the_kinematics():
    hand = BarrettHand()
    pts = hand_sample_points([0.0, 1.2], 0.01)
    assert pts.shape[0] == 2 and pts.shape[1] == len(hand_sample_points(0.4, 0.01))
    for k, spread in enumerate((0.0, 1.2)):
        tips = hand.fingertips(HandConfig(spread=spread))
        for tip in tips:
            assert np.linalg.norm(pts[k] - tip, axis=1).min() < 1e-9
    assert np.isclose(pts[0][:, 2].min(), -0.001)   # the finger joints, just below the face


def test_bad_input_is_refused(two_hypotheses):
    grid, p = two_hypotheses
    with pytest.raises(InputError, match="unknown touch policy"):
        check_policy("greedy")
    moves = candidate_moves(grid=grid, probabilities=p, n=2)
    with pytest.raises(InputError, match="true object"):
        choose_move("oracle", moves, grid=grid, probabilities=p)
    with pytest.raises(InputError, match="at least one candidate"):
        candidate_moves(grid=grid, probabilities=p, n=0)
    with pytest.raises(InputError, match="no voxel above"):
        candidate_moves(grid=grid, probabilities=np.zeros(grid.shape))
    with pytest.raises(InputError, match="shape"):
        score_moves(moves, grid=grid, probabilities=p[:10])
    with pytest.raises(InputError, match="probabilities"):
        score_moves(moves, grid=grid)


def test_planned_and_executed_moves_are_the_guarded_moves():
    ball = trimesh.creation.icosphere(3, radius=0.05)
    ball.apply_translation([0.0, 0.0, 1.0])
    col = ObjectCollider(ball)
    pts, moves = guarded_moves(ball, n_moves=3, seed=4, collider=col)
    plans = random_moves(col, (0.0, 0.0, 0.0), 3, np.random.default_rng(4))
    again = [execute_move(col, m).points for m in plans]
    np.testing.assert_array_equal(np.vstack(again), pts)
    # a move planned in another frame is the same move there
    T = np.eye(4)
    T[:3, 3] = [0.1, 0.0, 0.0]
    moved = plans[0].transformed(T)
    np.testing.assert_allclose(moved.position, plans[0].position + [0.1, 0, 0])
    assert moved.spread == plans[0].spread and moved.travel == plans[0].travel


def test_candidates_policy_is_a_seeded_uniform_draw_without_scores(two_hypotheses):
    grid, p = two_hypotheses
    moves = candidate_moves(grid=grid, probabilities=p, n=16, seed=3)
    picks = [choose_move("candidates", moves, grid=grid, probabilities=p, seed=s)
             for s in range(200)]
    assert all(scores is None for _, scores in picks)
    counts = np.bincount([i for i, _ in picks], minlength=16)
    # uniform over the 16: every candidate drawn, none more than about 3 times its share
    assert counts.min() >= 1 and counts.max() <= 36
    assert choose_move("candidates", moves, seed=7)[0] == choose_move("candidates", moves, seed=7)[0]


def _straight_move(x, roll=0.0):
    """A guarded move along -z (towards a camera at the origin) from z = 0.86 m."""
    from visuotactile.hand.kinematics import palm_pose_from_approach
    from visuotactile.sensing.guarded_touch import GuardedMove

    start = palm_pose_from_approach([x, 0.0, 0.86], [0.0, 0.0, -1.0], roll)
    return GuardedMove(start, 0.0, 0.5, roll)


@pytest.fixture(scope="module")
def back_and_beyond():
    """Two backs: on the left a certain wall with an undecided object beyond it, on the
    right an undecided layer with nothing beyond it.

    The grid is 0.4 m wide (10 mm voxels) in front of a camera at the origin, its back at
    z = 0.8 m; the hand approaches along -z.
    """
    grid = VoxelGrid(center=np.array([0.0, 0.0, 0.6]), voxel_size=0.01)
    p = np.zeros(grid.shape, np.float32)
    z = lambda m: int(round((m - grid.origin[2]) / grid.voxel_size))      # noqa: E731
    x = lambda m: int(round((m - grid.origin[0]) / grid.voxel_size))      # noqa: E731
    p[x(-0.2):x(-0.02), :, z(0.70):z(0.72)] = 0.999       # left: the back is known ...
    p[x(-0.2):x(-0.02), :, z(0.62):z(0.70)] = 0.5         # ... what lies beyond it is not
    p[x(0.02):x(0.2), :, z(0.71):z(0.72)] = 0.5           # right: one undecided layer
    return grid, p


def test_the_contact_score_values_the_entropy_beyond_the_contact(back_and_beyond):
    from visuotactile.metrics import binary_entropy
    from visuotactile.sensing.active import contact_value

    grid, p = back_and_beyond
    h = binary_entropy(p)
    # lookahead 0: a contact informs its own voxel only
    np.testing.assert_allclose(contact_value(grid, p, h, lookahead=0), p * h, rtol=1e-6)
    v = contact_value(grid, p, h, lookahead=4)
    wall = grid.points_to_indices([[-0.1, 0.0, 0.705]])[0]
    # the wall's front voxel: p ~ 1, own entropy ~ 0, and 4 undecided voxels (1 bit each)
    # beyond it, towards the camera
    assert 3.5 < v[tuple(wall)] < 4.2
    # rolled so that the fingers lie along y: each hand stays over its own half
    left, right = _straight_move(-0.1, np.pi / 2), _straight_move(0.1, np.pi / 2)
    swept = score_moves([left, right], grid=grid, probabilities=p, score_kind="swept")
    contact = score_moves([left, right], grid=grid, probabilities=p, score_kind="contact",
                          fingers=False)
    # the swept entropy prefers the undecided layer (the wall it meets is certain) ...
    assert swept.score[1] > 5 * swept.score[0]
    # ... the contacts' entropy the wall, beyond which the object is undecided
    assert contact.score[0] > 3 * contact.score[1]
    assert contact.contact.min() > 0.99
    with pytest.raises(InputError, match="unknown move score"):
        score_moves([left], grid=grid, probabilities=p, score_kind="best")


def test_closing_fingers_count_where_they_close_through_uncertainty():
    from visuotactile.sensing.active import finger_closing_points

    hand = BarrettHand()
    pts = finger_closing_points([0.0, 0.8], 0.015, 0.12)
    assert pts.shape[:2] == (2, 3) and pts.shape[2] == len(np.arange(0, np.deg2rad(140) + 1e-9, 0.12))
    # the open finger's tip (step 0) and a closed one's are the kinematics' fingertips
    for k, spread in enumerate((0.0, 0.8)):
        tips = hand.fingertips(HandConfig(spread=spread))
        np.testing.assert_allclose(pts[k, :, 0, -1], tips, atol=1e-9)
        closed = hand.fingertips(HandConfig.coupled(spread, [0.12 * 5] * 3))
        np.testing.assert_allclose(pts[k, :, 5, -1], closed, atol=1e-9)
    # a small known block that stops the palm; beside it, undecided space or none
    grid = VoxelGrid(center=np.array([0.0, 0.0, 0.6]), voxel_size=0.01)
    p = np.zeros(grid.shape, np.float32)
    p[15:25, 15:25, 29:31] = 0.999
    move = _straight_move(0.0)
    q = p.copy()
    q[:, :, 18:29] = 0.5          # undecided around the block, nearer the camera, where
    q[14:26, 14:26, 18:29] = 0.0  # the fingers close, but not under the palm
    for kind in ("swept", "contact"):
        gain = [score_moves([move], grid=grid, probabilities=x, score_kind=kind).score[0]
                - score_moves([move], grid=grid, probabilities=x, score_kind=kind,
                              fingers=False).score[0] for x in (p, q)]
        # fingers closing through empty space add nothing; through undecided space, bits
        assert gain[0] < 0.1 and gain[1] > 2.0, (kind, gain)
    assert score_moves([move], grid=grid, probabilities=p).contact[0] > 0.99


def test_a_focus_sends_the_move_where_it_weighs_the_uncertainty():
    """Both halves of the back are equally unsure; the focus picks the half that counts."""
    grid = VoxelGrid(center=np.array([0.0, 0.0, 1.0]), voxel_size=0.003)
    p = np.zeros(grid.shape, np.float32)
    p[4:36, 4:36, 10:20] = 1.0
    p[4:36, 4:36, 20:30] = 0.5
    moves = candidate_moves(grid=grid, probabilities=p, n=64, seed=0)
    for side in ("left", "right"):
        focus = np.full(grid.shape, 0.1, np.float32)
        if side == "left":
            focus[:18] = 1.0
        else:
            focus[22:] = 1.0
        i, scores = choose_move("uncertainty", moves, grid=grid, probabilities=p, focus=focus)
        x = grid.points_to_indices(scores.landing[i:i + 1])[0, 0]
        assert (x < 18) if side == "left" else (x >= 22)
    # a focus of ones is no focus
    plain = score_moves(moves, grid=grid, probabilities=p)
    ones = score_moves(moves, grid=grid, probabilities=p, focus=np.ones(grid.shape))
    np.testing.assert_allclose(ones.score, plain.score, rtol=1e-6)
    with pytest.raises(InputError, match="focus must be non-negative"):
        score_moves(moves, grid=grid, probabilities=p, focus=-np.ones(grid.shape))
    with pytest.raises(InputError, match="grid's shape"):
        score_moves(moves, grid=grid, probabilities=p, focus=np.ones((4, 4, 4)))

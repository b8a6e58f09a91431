"""Guarded-move touches of the simulated Barrett hand behind an object."""
import numpy as np
import pytest
import trimesh

from visuotactile.errors import InputError
from visuotactile.sensing.guarded_touch import guarded_touch

R = 0.05


@pytest.fixture(scope="module")
def ball():
    mesh = trimesh.creation.icosphere(subdivisions=4, radius=R)
    mesh.apply_translation([0.02, -0.01, 1.0])
    return mesh


def test_touches_lie_on_the_surface_from_behind(ball):
    pts = guarded_touch(ball, seed=3)
    assert pts.shape[1] == 3 and len(pts) >= 6
    centre = np.array([0.02, -0.01, 1.0])
    np.testing.assert_allclose(np.linalg.norm(pts - centre, axis=1), R, atol=6e-4)
    # the hand comes from behind (+z, away from the camera at the origin): the palm meets
    # the back of the ball; the long fingers reach round a ball this small
    assert pts[:, 2].max() > centre[2] + 0.95 * R
    assert np.mean(pts[:, 2] > centre[2]) > 0.3


def test_a_deep_object_is_touched_only_behind():
    # 40 cm deep: the fingers (16 cm) cannot reach round to the half the camera sees
    box = trimesh.creation.box((0.08, 0.08, 0.4))
    box.apply_translation([0.0, 0.0, 1.0])
    pts = guarded_touch(box, seed=1)
    assert len(pts) >= 6
    assert pts[:, 2].min() > 1.0
    assert np.isclose(pts[:, 2], 1.2, atol=3e-4).any()     # the palm on the back face


def test_camera_position_decides_the_far_side(ball):
    front = guarded_touch(ball, seed=3)
    back = guarded_touch(ball, camera_position=(0.02, -0.01, 2.0), seed=3)
    # a camera behind the ball mirrors the moves through the ball's centre plane
    # (up to the facets of the icosphere, which is not mirror symmetric)
    np.testing.assert_allclose(np.sort(back[:, 2] - 1.0), np.sort(1.0 - front[:, 2]), atol=5e-3)


def test_seeded(ball):
    a = guarded_touch(ball, seed=7)
    np.testing.assert_array_equal(a, guarded_touch(ball, seed=7))
    b = guarded_touch(ball, seed=8)
    assert a.shape != b.shape or not np.allclose(a, b)


def test_a_move_per_request(ball):
    one = guarded_touch(ball, n_moves=1, seed=0)
    six = guarded_touch(ball, n_moves=6, seed=0)
    # the first move is the same in both; the others add their own contacts
    np.testing.assert_array_equal(six[:len(one)], one)
    assert len(six) > len(one)


def test_bad_input(ball):
    with pytest.raises(InputError, match="inside the object"):
        guarded_touch(ball, camera_position=(0.02, -0.01, 1.0))
    with pytest.raises(InputError, match="at least one"):
        guarded_touch(ball, n_moves=0)


# --- on a table: the moves stay above it and stop on it --------------------------------

def _box_on_table():
    """A 6 x 8 x 5 cm box standing on the table z = 0, a camera 0.8 m away looking down at
    it at 40 degrees: the line of sight, continued behind the box, runs under the table."""
    box = trimesh.creation.box((0.06, 0.08, 0.05))
    box.apply_translation([0.0, 0.0, 0.025])
    e = np.radians(40.0)
    camera = np.array([0.0, 0.0, 0.025]) + 0.8 * np.array([np.cos(e), 0.0, np.sin(e)])
    return box, camera, np.array([0.0, 0.0, 1.0, 0.0])


def test_without_the_table_the_moves_come_from_under_it():
    from visuotactile.hand import HandConfig, ObjectCollider
    from visuotactile.hand.clearance import hand_clearance
    from visuotactile.sensing.guarded_touch import random_moves

    box, camera, table = _box_on_table()
    moves = random_moves(ObjectCollider(box), camera, 12, np.random.default_rng(0))
    low = [hand_clearance(ObjectCollider(box).hand, m.start, HandConfig(spread=m.spread), table)
           for m in moves]
    assert max(low) < 0.0                       # every start is under the table top


def test_on_a_table_moves_are_level_and_start_above_it():
    from visuotactile.hand import HandConfig, ObjectCollider
    from visuotactile.hand.clearance import hand_clearance
    from visuotactile.sensing.guarded_touch import TABLE_CLEARANCE, random_moves

    box, camera, table = _box_on_table()
    collider = ObjectCollider(box)
    moves = random_moves(collider, camera, 12, np.random.default_rng(0), table=table)
    for m in moves:
        assert abs(m.direction[2]) < 1e-9                       # level
        assert m.direction[0] > 0.99                            # towards the camera's side
        clear = hand_clearance(collider.hand, m.start, HandConfig(spread=m.spread), table)
        assert clear == pytest.approx(TABLE_CLEARANCE, abs=1e-9) or clear > TABLE_CLEARANCE
        assert m.position[0] < -0.03                            # behind the box


def test_on_a_table_contacts_are_on_the_object_and_the_hand_stays_above():
    from visuotactile.hand import ObjectCollider
    from visuotactile.sensing.guarded_touch import guarded_moves

    box, camera, table = _box_on_table()
    collider = ObjectCollider(box)
    pts, moves = guarded_moves(box, camera, 6, seed=1, collider=collider, table=table)
    assert len(pts) >= 4 and len(set(moves.tolist())) >= 3
    assert collider.surface_distance(pts).max() <= 1e-3
    assert pts[:, 2].min() > -1e-3                              # nothing under the table
    assert pts[:, 0].min() < -0.029                             # the box's back was touched


def test_a_move_into_the_table_stops_on_it_and_records_nothing():
    from visuotactile.hand import HandConfig, ObjectCollider, palm_pose_from_approach
    from visuotactile.hand.clearance import hand_clearance
    from visuotactile.sensing.guarded_touch import GuardedMove, execute_move, table_obstacles

    box, _, table = _box_on_table()
    collider = ObjectCollider(box)
    # straight down onto the table 15 cm beside the box
    start = palm_pose_from_approach([0.0, 0.15, 0.2], [0.0, 0.0, -1.0])
    move = GuardedMove(start, 0.0, 0.4)
    alone = execute_move(collider, move)
    assert not alone.touched                                 # nothing in its way but the table
    done = execute_move(collider, move, obstacles=table_obstacles(collider, table))
    assert done.touched and len(done.points) == 0            # stopped on the table: no contacts
    low = hand_clearance(collider.hand, done.palm_pose, HandConfig(), table)
    assert -1e-3 < low < 1e-3                                # resting on the table top

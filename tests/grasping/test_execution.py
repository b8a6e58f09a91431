"""The paper's execution protocol and its errors."""
import numpy as np
import pytest
import trimesh

from visuotactile.errors import InputError
from visuotactile.hand.collision import ObjectCollider
from visuotactile.grasping.execution import execute_grasp, grasp_errors
from visuotactile.hand.kinematics import BarrettHand, HandConfig, palm_pose_from_approach
from visuotactile.grasping.planner import plan_grasps

HAND = BarrettHand()


def test_errors_of_known_offsets():
    cfg = HandConfig.coupled(0.3, [0.5, 0.7, 0.9])
    T = palm_pose_from_approach([0, 0, 1.0], [0, 0, -1.0], roll=0.4)
    moved = T.copy()
    moved[:3, 3] += 0.01 * T[:3, 2]
    # a rigid shift moves the palm and every fingertip by the same 10 mm
    pose_err, joint_err = grasp_errors(HAND, T, cfg, moved, cfg)
    assert pose_err == pytest.approx(0.01) and joint_err == 0.0
    bent = HandConfig(cfg.spread, cfg.proximal + [0.07, 0, 0], cfg.distal)
    pose_err, joint_err = grasp_errors(HAND, T, cfg, T, bent)
    assert joint_err == pytest.approx(0.01)
    # only fingertip 1 moved: by its chord about the proximal joint, one quarter of the mean
    (_, _, a), _ = HAND.finger_points(0, cfg.spread, cfg.proximal[0], cfg.distal[0])
    (p, _, b), _ = HAND.finger_points(0, cfg.spread, cfg.proximal[0] + 0.07, cfg.distal[0])
    assert pose_err == pytest.approx(np.linalg.norm(a - b) / 4)


def check_replay(mesh, n_directions):
    col = ObjectCollider(mesh)
    grasps = plan_grasps(mesh, n_directions=n_directions, collider=col)[:6]
    assert grasps
    for g in grasps:
        e = execute_grasp(g, col)
        assert e.touched
        assert e.pose_error_mm < 0.5 and e.joint_error_deg < 0.5
        assert e.quality.epsilon == pytest.approx(g.epsilon, abs=0.02)


def test_grasp_planned_on_the_truth_replays_exactly():
    box = trimesh.creation.cylinder(radius=0.035, height=0.12, sections=48)
    box.apply_translation([0.05, 0.0, 1.0])
    check_replay(box, n_directions=4)


def test_ycb_grasp_planned_on_the_truth_replays_exactly(ycb_dir):
    mesh = trimesh.load(ycb_dir / "013_apple.stl")
    mesh.apply_translation([0.0, 0.0, 1.0] - mesh.bounds.mean(axis=0))
    check_replay(mesh, n_directions=3)


def test_a_wrong_completion_gives_errors():
    truth = trimesh.creation.box((0.05, 0.06, 0.1))
    truth.apply_translation([0.0, 0.0, 1.0])
    completion = trimesh.creation.box((0.07, 0.08, 0.12))     # a completion 1 cm too fat
    completion.apply_translation([0.0, 0.0, 1.0])
    col = ObjectCollider(truth)
    grasps = plan_grasps(completion, n_directions=4)[:4]
    errors = [execute_grasp(g, col) for g in grasps]
    # the hand travels on past the completion's surface to the truth's: about 1 cm
    for e in errors:
        assert e.pose_error_mm > 3.0 and e.joint_error_deg > 0.5
        palm_shift = np.linalg.norm(e.pose[:3, 3] - e.planned.pose[:3, 3])
        assert 0.005 < palm_shift < 0.03


def test_bad_backoff():
    col = ObjectCollider(trimesh.creation.box((0.05, 0.05, 0.05)))
    g = plan_grasps(col.mesh, n_directions=1, collider=col)[0]
    with pytest.raises(InputError, match="non-negative"):
        execute_grasp(g, col, backoff=-0.1)


def test_a_start_inside_the_table_starts_nearer_and_replays_the_grasp():
    """An approach that rises towards the object, backed off 20 cm, sinks into the table: the
    hand starts as far back as it is clear and closes where it was planned, not 20 cm short
    of it inside the table top."""
    from visuotactile.grasping.planner import grasp_from_approach
    from visuotactile.grasping.table import hand_clearance, table_slab

    box = trimesh.creation.box((0.06, 0.06, 0.12)).apply_translation([0.0, 0.0, 0.06])
    col = ObjectCollider(box)
    # from -x, rising 8 degrees towards the box
    a = np.radians(8.0)
    g = grasp_from_approach(col, [-np.cos(a), 0.0, -np.sin(a)], 0.0, 0.0)
    assert g is not None and len(g.contacts) >= 3
    clear = hand_clearance(HAND, g.pose, g.config, np.array([0.0, 0.0, 1.0, 0.0]))
    # a table just under the planned hand: 3 mm below its lowest point
    plane = np.array([0.0, 0.0, 1.0, -(clear - 0.003)])
    back = g.pose.copy()
    back[:3, 3] -= 0.20 * back[:3, 2]
    assert hand_clearance(HAND, back, g.approach_config, plane) < 0      # 20 cm back: inside
    table = ObjectCollider([box, table_slab(plane, box.bounds.mean(axis=0))])
    ex = execute_grasp(g, col, obstacles=table)
    assert ex.touched and ex.pose_error_mm < 0.5 and ex.joint_error_deg < 0.5
    assert len(ex.contacts) == len(g.contacts)
    assert hand_clearance(HAND, ex.pose, ex.config, plane) > 0

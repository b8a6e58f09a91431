"""Robust grasp ranking: confidence at the contacts, pose-error robustness, the table."""
import dataclasses
import json

import numpy as np
import pytest
import trimesh

from visuotactile.cli import main
from visuotactile.completion import Completion
from visuotactile.errors import InputError
from visuotactile.grasping import plan_grasps
from visuotactile.grasping.planner import Grasp, grasp_from_approach
from visuotactile.grasping.quality import grasp_quality, object_frame
from visuotactile.grasping.ranking import (RANKINGS, contact_confidences, parse_ranking,
                                           perturbations, rank_grasps, robust_quality)
from visuotactile.grasping.table import hand_clearance, table_feasible
from visuotactile.grid import VoxelGrid
from visuotactile.hand import (HandConfig, ObjectCollider, approach_to_contact, auto_grasp,
                               palm_pose_from_approach)
from visuotactile.sensing.camera import render_depth

HALF = np.array([0.04, 0.04, 0.08])          # an 8 x 8 x 16 cm box


def _box_completion():
    """A box completed with a sure surface everywhere but its +x face, which the network
    only guessed (probability 0.5 on both sides) and the depth view did not see."""
    box = trimesh.creation.box(2 * HALF)
    grid = VoxelGrid.from_points(box.vertices)
    centres = grid.centers().reshape(-1, 3)
    # the box's signed distance (negative inside), then a sharp occupancy step across it
    q = np.abs(centres) - HALF
    sd = np.linalg.norm(np.maximum(q, 0), axis=1) + np.minimum(q.max(axis=1), 0)
    probs = 1.0 / (1.0 + np.exp(sd / (0.2 * grid.voxel_size)))
    # the slab behind and in front of the +x face, short of the edges it shares
    inner = HALF - 2 * grid.voxel_size
    guessed = ((centres[:, 0] > HALF[0] - 3 * grid.voxel_size)
               & (np.abs(centres[:, 1]) < inner[1]) & (np.abs(centres[:, 2]) < inner[2]))
    probs[guessed] = 0.5
    completion = Completion(box, "cnn", grid=grid,
                            probabilities=probs.reshape(grid.shape).astype(np.float32))
    seen = trimesh.sample.sample_surface_even(box, 20000, seed=0)[0]
    seen = seen[seen[:, 0] < HALF[0] - 1e-4]             # no depth on the +x face
    return completion, seen


def test_a_grasp_on_the_guessed_face_ranks_below_the_same_grasp_on_seen_faces():
    completion, seen = _box_completion()
    col = ObjectCollider(completion.mesh)
    # the same top-down grasp, fingers on the +-x faces (one of them guessed) or the +-y faces
    on_x = grasp_from_approach(col, [0, 0, 1.0], 0.0, 0.0)
    on_y = grasp_from_approach(col, [0, 0, 1.0], np.pi / 2, 0.0)
    assert on_x.epsilon == pytest.approx(on_y.epsilon, rel=0.01) and on_x.epsilon > 0.1
    assert np.isclose(on_x.contacts.normals[:, 0], 1.0, atol=0.05).any()
    # GraspIt!'s energy cannot tell them apart ...
    a, b = rank_grasps([on_x, on_y], "energy")
    assert a.score == pytest.approx(b.score, rel=0.01)
    # ... the confidence lever puts the grasp on observed faces first, in either order
    for given in ([on_x, on_y], [on_y, on_x]):
        ranked = rank_grasps(given, "confidence", completion=completion, observed=seen)
        assert np.allclose(ranked[0].pose, on_y.pose)
        assert ranked[0].confidence > 0.9 and ranked[1].confidence < 0.1
    c = contact_confidences(on_x.contacts.points, on_x.contacts.normals, completion, seen)
    # the fingertips on the +x face (a proximal link also meets its edge with the seen top)
    on_guessed = (on_x.contacts.normals[:, 0] > 0.9) & (on_x.contacts.points[:, 2] < 0.07)
    assert on_guessed.sum() == 2
    assert c[on_guessed].max() < 0.1 and c[~on_guessed].min() > 0.9
    # without depth the network's sure step still vouches for the fingers on the +-y faces
    fingers = on_y.contacts.points[:, 2] < 0.07
    c_net = contact_confidences(on_y.contacts.points[fingers], on_y.contacts.normals[fingers],
                                completion)
    assert c_net.min() > 0.9


def _top_down(col, x, spread):
    center, radius = object_frame(col.mesh)
    start = palm_pose_from_approach([x, 0.0, 0.15], [0, 0, -1.0], roll=np.pi / 2)
    pose, touched = approach_to_contact(col, start, HandConfig(spread=spread), 0.3)
    assert touched
    config = auto_grasp(col, pose, HandConfig(spread=spread))
    contacts = col.contacts(col.hand.link_poses(config, pose))
    return Grasp(pose, config, contacts,
                 grasp_quality(contacts.points, contacts.normals, center, radius))


def test_perturbation_robustness_ranks_a_knife_edge_grasp_below_a_centred_one():
    ball = trimesh.creation.icosphere(3, radius=0.04)
    col = ObjectCollider(ball)
    center, radius = object_frame(ball)
    centred = _top_down(col, 0.0, np.pi / 2)
    # the palm 37 mm off the centre of a 40 mm ball: a finger closes on its rim
    edge = _top_down(col, 0.037, np.pi / 2)
    # nominally the edge grasp is the better one, and GraspIt!'s energy ranks it first
    assert edge.epsilon > centred.epsilon > 0.1
    assert np.allclose(rank_grasps([centred, edge], "energy")[0].pose, edge.pose)
    ranked = rank_grasps([edge, centred], "robust", collider=col, center=center,
                         radius=radius, seed=0, n_samples=8)
    assert np.allclose(ranked[0].pose, centred.pose)
    # the centred grasp keeps its quality under +-5 mm / +-5 degrees; the edge one loses most
    assert ranked[0].robust_epsilon > 0.8 * centred.epsilon
    assert ranked[1].robust_epsilon < 0.5 * edge.epsilon
    e, _ = robust_quality(col, edge, perturbations(8, seed=0)[:2], center, radius)
    assert e[1] < 0.01                # one of the errors costs it its force closure


def test_perturbations_are_seeded_and_within_5_mm_and_5_degrees():
    d = perturbations(50, seed=3)
    np.testing.assert_array_equal(d, perturbations(50, seed=3))
    assert np.abs(d[:, :3, 3]).max() <= 0.005 and np.abs(d[:, :3, 3]).max() > 0.004
    angle = np.arccos(np.clip((np.trace(d[:, :3, :3], axis1=1, axis2=2) - 1) / 2, -1, 1))
    assert angle.max() <= np.deg2rad(5.0) + 1e-9 and angle.max() > np.deg2rad(4.0)
    # about the approach axis only, unless a tilt is asked for
    np.testing.assert_allclose(d[:, :3, 2], np.tile([0, 0, 1.0], (50, 1)), atol=1e-12)
    tilted = perturbations(50, seed=3, tilt=np.deg2rad(5.0))
    assert np.degrees(np.arccos(tilted[:, 2, 2])).max() > 3.0


def _look_at(eye, target) -> np.ndarray:
    """A camera-to-world pose at ``eye`` whose optical axis (+z) meets ``target``, +y down."""
    z = np.subtract(target, eye) / np.linalg.norm(np.subtract(target, eye))
    x = np.cross(z, [0, 0, 1.0])
    x /= np.linalg.norm(x)
    T = np.eye(4)
    T[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    T[:3, 3] = eye
    return T


def test_the_table_removes_grasps_from_below_it():
    box = trimesh.creation.box(2 * HALF)
    hand = ObjectCollider(box).hand
    floor = np.array([0.0, 0.0, 1.0, HALF[2]])           # z = -5 cm: the box stands on it
    free = plan_grasps(box, n_directions=6, spreads=(0.0,), rolls=(0.0,))
    assert any(hand_clearance(hand, g.pose, g.config, floor) < -0.01 for g in free)
    assert any(g.approach[2] > 0.5 for g in free)       # some come up from below
    # (on a table the planner also tries pre-shapes and a top-down approach: more grasps)
    kept = plan_grasps(box, n_directions=6, spreads=(0.0,), rolls=(0.0,), table=floor)
    assert len(kept) > 0
    for g in kept:
        assert table_feasible(hand, g.pose, g.config, floor, preshape=g.approach_config)
        assert g.approach[2] < 0.5                        # none comes from under the box


def test_grasp_plan_table_auto_fits_the_table_and_keeps_the_hand_above_it(tmp_path):
    # a box on a table, seen from 0.8 m by a camera looking 40 degrees down (world z up)
    box = trimesh.creation.box(2 * HALF).apply_translation([0, 0, HALF[2]])
    table = trimesh.creation.box((0.6, 0.6, 0.02)).apply_translation([0, 0, -0.01])
    look = np.deg2rad(40.0)
    cam = _look_at([0.0, -0.8 * np.cos(look), 0.8 * np.sin(look)], [0, 0, 0])
    scene = trimesh.util.concatenate([box, table]).apply_transform(np.linalg.inv(cam))
    np.save(tmp_path / "scene.npy", render_depth(scene))
    np.savetxt(tmp_path / "camera.txt", cam)
    out = tmp_path / "grasps.json"
    assert main(["grasp", "plan", "--depth", str(tmp_path / "scene.npy"), "--method",
                 "convex-hull", "--table", "auto", "--directions", "2", "--grasps", "3",
                 "--ranking", "energy", "--camera-pose", str(tmp_path / "camera.txt"),
                 "--out", str(out)]) == 0
    data = json.loads(out.read_text())
    assert data["frame"] == "world"
    # the plane fitted in the camera frame, reported in the world's: the table z = 0
    plane = np.array(data["table"]["plane"])
    np.testing.assert_allclose(plane, [0, 0, 1, 0], atol=0.003)
    hand = ObjectCollider(box).hand
    assert data["grasps"]
    for g in data["grasps"]:
        config = HandConfig.from_array(list(g["joints"].values()))
        assert hand_clearance(hand, np.array(g["pose"]), config, plane) > -0.004


def test_ranking_names_are_checked():
    assert set(parse_ranking("combined")) == {"confidence", "robust"}
    assert parse_ranking("robust+confidence") == ("confidence", "robust")
    assert all(parse_ranking(n) for n in RANKINGS)
    with pytest.raises(InputError, match="energy, confidence, robust"):
        parse_ranking("fastest")
    ball = trimesh.creation.icosphere(2, radius=0.04)
    with pytest.raises(InputError, match="unknown grasp ranking 'sturdy'"):
        plan_grasps(ball, n_directions=1, ranking="sturdy")


def test_the_cli_refuses_an_unknown_ranking(tmp_path, capsys):
    np.save(tmp_path / "d.npy", np.random.default_rng(0).normal(size=(200, 3)) * 0.02
            + [0, 0, 0.8])
    rc = main(["grasp", "plan", "--depth", str(tmp_path / "d.npy"), "--ranking", "best",
               "--out", str(tmp_path / "g.json")])
    assert rc == 2
    err = capsys.readouterr().err
    assert "unknown grasp ranking 'best'" in err and "combined" in err
    assert not (tmp_path / "g.json").exists()


# ---------------------------------------------------------------------- lift lever
def test_lift_lever_names():
    assert parse_ranking("lift") == ("lift",)
    assert parse_ranking("robust+lift") == ("robust", "lift")


def test_lift_check_holds_a_centred_grasp_and_puts_it_before_one_that_misses():
    # a 4 x 6 x 10 cm box floating (gravity along the camera's +y); a centred grasp from +x
    # lifts it at the lowest friction; the same grasp moved 15 cm off the box touches nothing
    pytest.importorskip("mujoco")
    from visuotactile.grasping.ranking import lift_checks, rank_grasps

    box = trimesh.creation.box((0.04, 0.06, 0.10))
    col = ObjectCollider(box)
    good = grasp_from_approach(col, [1.0, 0.0, 0.0], 0.0, 0.0)
    assert good is not None and good.epsilon > 0
    off = good.pose.copy()
    off[:3, 3] += [0.0, 0.0, 0.15]
    bad = dataclasses.replace(good, pose=off)        # same quality: ranked first as given
    assert lift_checks([good, bad], box) == [0.3, np.inf]
    assert lift_checks([good, bad, good], box, enough=1) == [0.3, None, None]
    # the deeper search: only where fewer than ``enough`` of the first n held
    assert lift_checks([bad, good], box, n=1, more=1, enough=1) == [np.inf, 0.3]
    assert lift_checks([good, bad], box, n=1, more=1, enough=1) == [0.3, None]
    assert lift_checks([bad, good], box, n=1, enough=1) == [np.inf]
    ranked = rank_grasps([bad, good], "lift", collider=col)
    assert ranked[0].lift_check == 0.3 and ranked[1].lift_check == np.inf
    assert ranked[0].pose[2, 3] == pytest.approx(good.pose[2, 3])
    # the check lifts the shape as heavy as its volume at the check's density: a box of
    # 240 cm^3 at 10^5 kg/m^3 (24 kg) slips out of fingers that hold it at 500 kg/m^3
    assert lift_checks([good], box, density=500.0) == [0.3]
    assert lift_checks([good], box, density=1e5) == [np.inf]
    with pytest.raises(InputError, match="density"):
        lift_checks([good], box, density=0.0)


def test_lift_check_pieces_follow_a_long_objects_shape_not_its_hull():
    # a 20 cm screwdriver-like bar: a 3 x 3 cm handle and a 0.8 x 0.8 cm shaft, each 10 cm.
    # CoACD's threshold is relative to the object's size; at the fixed 0.2 of before, the
    # check lifted this bar as its convex hull (one piece, 35 % more volume than the bar)
    pytest.importorskip("coacd")
    from visuotactile.grasping.ranking import (LIFT_CHECK_THRESHOLDS, lift_check_pieces,
                                               lift_check_threshold)

    handle = trimesh.creation.box((0.10, 0.03, 0.03))
    handle.apply_translation((-0.05, 0.0, 0.0))
    shaft = trimesh.creation.box((0.10, 0.008, 0.008))
    shaft.apply_translation((0.05, 0.0, 0.0))
    bar = trimesh.boolean.union([handle, shaft])
    assert bar.convex_hull.volume > 1.3 * bar.volume
    assert lift_check_threshold(bar) == pytest.approx(0.1)
    pieces = lift_check_pieces(bar)
    assert len(pieces) >= 2
    assert sum(p.volume for p in pieces) == pytest.approx(bar.volume, rel=0.1)
    # small objects keep the coarse threshold, huge ones stop at CoACD's default
    assert lift_check_threshold(trimesh.creation.icosphere(radius=0.03)) == LIFT_CHECK_THRESHOLDS[1]
    assert lift_check_threshold(trimesh.creation.box((1.0, 0.1, 0.1))) == LIFT_CHECK_THRESHOLDS[0]


def test_default_ranking_is_lift_with_physics_and_energy_without(monkeypatch):
    from visuotactile.grasping import ranking

    if ranking.physics_available():
        assert parse_ranking(None) == ("lift",)
    monkeypatch.setattr(ranking, "physics_available", lambda: False)
    assert parse_ranking(None) == ("energy",)
    with pytest.raises(InputError, match="physics extra"):
        parse_ranking("lift")
    assert parse_ranking("robust") == ("robust",)

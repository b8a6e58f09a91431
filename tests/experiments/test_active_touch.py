"""The active-touch loop: complete, choose a move, touch the true object, complete again."""
import json

import numpy as np
import pytest
import trimesh

from visuotactile.cli import main
from visuotactile.completion import complete
from visuotactile.errors import InputError
from visuotactile.completion.active_touch import explore_view
from visuotactile.simulation import ObjectScene, protocol_sensing, simulate_views


@pytest.fixture(scope="module")
def box_view():
    box = trimesh.creation.box((0.06, 0.09, 0.05))
    scene = ObjectScene("box", box)
    views = simulate_views("box", box, 1, seed=3, scene=scene,
                           sensing=protocol_sensing("hand", moves=2, contact_error=0.0))
    return scene, views[0]


def test_zero_moves_is_the_depth_only_path_and_a_move_touches_the_truth(box_view):
    scene, view = box_view
    steps = explore_view(view, scene, "uncertainty", 1, contact_error=0.0, n_candidates=16)
    depth_only = complete(view.observation.depth, None, method="cnn")
    assert len(steps) == 2 and len(steps[0].tactile) == 0
    np.testing.assert_array_equal(steps[0].completion.probabilities, depth_only.probabilities)
    # the chosen move was executed on the true box: its contacts lie on its surface,
    # on the far side, and went into the second completion
    new = steps[1].contacts
    assert len(new) >= 1 and steps[1].move is not None
    _, gap, _ = trimesh.proximity.closest_point(view.truth_mesh, new)
    assert gap.max() < 1.5e-3
    # the hand came from behind: its first contact is on the far side (the fingers may
    # then wrap round a box this small)
    assert new[:, 2].max() > view.truth_mesh.centroid[2] + 0.01
    assert not np.array_equal(steps[1].completion.probabilities, depth_only.probabilities)


def test_the_loop_records_what_the_moves_swept_and_carves_with_free_space(box_view):
    from visuotactile.sensing.free_space import free_space_distance

    scene, view = box_view
    plain = explore_view(view, scene, "candidates", 2, contact_error=0.0, n_candidates=8)
    carved = explore_view(view, scene, "candidates", 2, contact_error=0.0, n_candidates=8,
                          free_space=True)
    # the same moves either way (the seeds do not depend on the completion's carving at
    # the first move), each recorded with the volume its hand swept, camera frame
    assert [len(s.sweeps) for s in plain] == [0, 1, 2]
    first = plain[1].sweeps[0]
    np.testing.assert_allclose(first.start, plain[1].move.start)
    np.testing.assert_allclose(first.stop[:3, 3], plain[1].palm_pose[:3, 3])
    # the swept volume lies outside the true box (the hand only touched it)
    inside = trimesh.sample.volume_mesh(view.truth_mesh, 400)
    assert (free_space_distance([first], inside, margin=0.0) > -1e-3).all()
    # carving touches only the surface: same contacts, another mesh
    np.testing.assert_array_equal(carved[1].contacts, plain[1].contacts)
    volumes = [[s.completion.mesh.volume for s in run[1:]] for run in (plain, carved)]
    assert all(c <= 1.001 * p for p, c in zip(*volumes))
    assert min(p - c for p, c in zip(*volumes)) > 0
    # the random policy's sweeps are the view's own
    rnd = explore_view(view, scene, "random", 2)
    assert len(rnd[2].sweeps) == len(view.observation.free_space())


@pytest.mark.slow
def test_random_takes_the_views_own_moves(box_view):
    scene, view = box_view
    steps = explore_view(view, scene, "random", 2)
    np.testing.assert_array_equal(steps[2].tactile, view.observation.tactile)
    with pytest.raises(InputError, match=">= 0"):
        explore_view(view, scene, "random", -1)
    with pytest.raises(InputError, match="unknown touch policy"):
        explore_view(view, scene, "best", 1)


@pytest.mark.slow
def test_the_oracle_is_never_below_random(box_view):
    from visuotactile.metrics import jaccard

    scene, view = box_view
    rnd = explore_view(view, scene, "random", 1)
    ora = explore_view(view, scene, "oracle", 1, oracle_candidates=3, n_candidates=16)
    j = [jaccard(s[1].completion.occupancy, view.truth) for s in (rnd, ora)]
    assert j[1] >= j[0]


def test_bad_touch_policy_and_moves_exit_2(tmp_path, capsys):
    d = tmp_path / "meshes"
    d.mkdir()
    trimesh.creation.icosphere(2, radius=0.04).export(d / "ball.stl")
    rc = main(["evaluate", "--meshes", str(d), "--protocol", "live", "--touch-policy", "smart",
               "--out", str(tmp_path / "r.json")])
    assert rc == 2 and "unknown touch policy 'smart'" in capsys.readouterr().err
    rc = main(["evaluate", "--meshes", str(d), "--touch-policy", "uncertainty",
               "--out", str(tmp_path / "r.json")])
    assert rc == 2 and "guarded moves of the hand" in capsys.readouterr().err
    rc = main(["explore", "--mesh", str(d / "ball.stl"), "--moves", "-2",
               "--out", str(tmp_path / "x")])
    assert rc == 2 and ">= 0" in capsys.readouterr().err
    assert not (tmp_path / "r.json").exists() and not (tmp_path / "x").exists()


@pytest.mark.slow
def test_explore_and_evaluate_with_policies(tmp_path):
    d = tmp_path / "meshes"
    d.mkdir()
    trimesh.creation.box((0.06, 0.09, 0.05)).export(d / "box.stl")
    out = tmp_path / "x"
    assert main(["explore", "--mesh", str(d / "box.stl"), "--moves", "2", "--out", str(out),
                 "--candidates", "16"]) == 0
    rec = json.loads((out / "explore.json").read_text())
    assert [s["moves"] for s in rec["steps"]] == [0, 1, 2]
    assert np.array(rec["steps"][1]["move"]["start_pose"]).shape == (4, 4)
    for f in ("explore.png", "explore.html", "completion_02.ply", "hand_01.ply"):
        assert (out / f).stat().st_size > 1000
    res = tmp_path / "r.json"
    assert main(["evaluate", "--meshes", str(d), "--views", "1", "--protocol", "live",
                 "--methods", "cnn", "--touch-policy", "random,uncertainty",
                 "--moves", "0,1", "--out", str(res)]) == 0
    r = json.loads(res.read_text())
    assert r["config"]["touch_policies"] == ["random", "uncertainty"]
    assert set(r["touch_policies"]) == {"random", "uncertainty"}
    assert set(r["touch_policies"]["uncertainty"]) == {"0", "1"}
    # 0 moves: the same depth-only completion whatever the policy
    zero = {p: r["touch_policies"][p]["0"]["cnn"]["jaccard_80"] for p in r["touch_policies"]}
    assert zero["random"] == zero["uncertainty"]
    t = r["touch_policy_tests"]["uncertainty_vs_random"]["cnn"]["1"]
    assert t["n"] == 1 and set(t) >= {"mean_diff_jaccard_80", "wilcoxon_p"}
    assert (tmp_path / "r_touch_policy.png").stat().st_size > 1000
    assert "per touch policy" in (tmp_path / "r.md").read_text()


def test_explore_on_a_table_moves_above_it(tmp_path, capsys):
    from visuotactile.hand import BarrettHand, HandConfig
    from visuotactile.hand.clearance import hand_clearance
    from visuotactile.plane import plane_height

    mesh = tmp_path / "box.stl"
    trimesh.creation.box((0.06, 0.09, 0.05)).export(mesh)
    out = tmp_path / "t"
    assert main(["explore", "--mesh", str(mesh), "--moves", "2", "--out", str(out),
                 "--candidates", "16", "--setup", "tabletop"]) == 0
    # the message counts what was written: a completion per step, a hand mesh per move
    assert f"and 3 completions and 2 hand meshes in {out}" in capsys.readouterr().out
    assert len(list(out.glob("completion_*.ply"))) == 3 and len(list(out.glob("hand_*.ply"))) == 2
    rec = json.loads((out / "explore.json").read_text())
    table = np.array(rec["config"]["table"])
    assert rec["config"]["setup"] == "tabletop" and table.shape == (4,)
    for step in rec["steps"][1:]:
        start = np.array(step["move"]["start_pose"])
        spread = step["move"]["spread_rad"]
        assert hand_clearance(BarrettHand(), start, HandConfig(spread=spread), table) > 0.004
    # nothing of the completion lies inside the table (the network knows it)
    last = trimesh.load(out / "completion_02.ply")
    assert plane_height(table, last.vertices).min() > -0.002


def test_candidates_and_uncertainty_choose_from_the_same_first_candidates(box_view):
    from visuotactile.sensing.active import candidate_moves

    scene, view = box_view
    first = complete(view.observation.depth, None, method="cnn")
    pool = candidate_moves(first, 16, seed=np.random.default_rng([0, int(view.view), 0xAC7, 0]))
    starts = [m.start for m in pool]
    chosen = {}
    for policy in ("candidates", "uncertainty"):
        steps = explore_view(view, scene, policy, 1, contact_error=0.0, n_candidates=16,
                             first=first)
        move = steps[1].move
        assert any(np.array_equal(move.start, s) for s in starts)
        chosen[policy] = (move, steps[1].score)
    assert chosen["candidates"][1] is None and chosen["uncertainty"][1] > 0


def test_grasp_evaluate_refuses_a_bad_touch_policy(tmp_path, capsys):
    d = tmp_path / "meshes"
    d.mkdir()
    trimesh.creation.icosphere(2, radius=0.04).export(d / "ball.stl")
    out = tmp_path / "g.json"
    rc = main(["grasp", "evaluate", "--meshes", str(d), "--protocol", "live",
               "--touch-policy", "smart", "--out", str(out)])
    assert rc == 2 and "unknown touch policy 'smart'" in capsys.readouterr().err
    rc = main(["grasp", "evaluate", "--meshes", str(d), "--touch-policy", "uncertainty",
               "--out", str(out)])
    assert rc == 2 and "guarded moves of the hand" in capsys.readouterr().err
    assert not out.exists() and not out.with_name(".g.json.partial").exists()


@pytest.mark.slow
def test_grasp_evaluate_after_chosen_moves(tmp_path):
    d = tmp_path / "meshes"
    d.mkdir()
    trimesh.creation.box((0.06, 0.09, 0.05)).export(d / "box.stl")
    out = tmp_path / "g.json"
    assert main(["grasp", "evaluate", "--meshes", str(d), "--views", "1", "--methods",
                 "cnn,partial", "--protocol", "live", "--moves", "1", "--touch-policy",
                 "uncertainty", "--no-lift", "--grasps", "1", "--directions", "4",
                 "--setup", "floating", "--out", str(out)]) == 0
    r = json.loads(out.read_text())
    assert r["config"]["touch_policy"] == "uncertainty"
    policy = {c["method"]: c["touch_policy"] for c in r["cases"]}
    # cnn made its own move; partial (no probabilities) kept the view's random one
    assert policy == {"cnn": "uncertainty", "partial": "random"}

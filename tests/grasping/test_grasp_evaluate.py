"""``visuotactile grasp evaluate``: plan on completions, execute on the truth, report."""
import json

import numpy as np
import pytest
import trimesh

from visuotactile.cli import main
from visuotactile.errors import InputError
from visuotactile.grasping.evaluate import (evaluate_grasps, grasp_case, grasp_markdown,
                                            lifts_per_object, paired_lifts, summarize_grasps)
from visuotactile.grasping.statistics import wilson_interval

SUMMARY_KEYS = {"n_grasps", "pose_error_mm", "joint_error_deg", "lift_success", "epsilon_mean",
                "time_s_median", "lifts", "lift_successes", "lift_ci95", "lift_success_best"}


def objects():
    box = trimesh.creation.box((0.06, 0.08, 0.12))
    can = trimesh.creation.cylinder(radius=0.035, height=0.1, sections=32)
    return [("box", box), ("can", can)]


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    pytest.importorskip("mujoco")
    # 3 grasps executed, the best 2 lifted: the third is executed and never lifted
    # floating views: three approach directions give every view its three grasps (on a
    # table, the ones from below would be dropped; tests/grasping/test_tabletop_lift.py)
    return evaluate_grasps(objects(), views=1, seed=0, methods=["partial", "convex-hull"],
                           n_execute=3, n_lifts=2, n_directions=3, setup="floating",
                           cache_dir=tmp_path_factory.mktemp("coacd"))


def test_cases_and_summary(result):
    assert len(result["cases"]) == 4
    assert result["config"]["n_lifts"] == 2
    for case in result["cases"]:
        assert case["n_grasps"] == 3 and len(case["grasps"]) == 3
        assert np.isfinite(case["pose_error_mm"]) and case["pose_error_mm"] >= 0
        assert isinstance(case["lift_success"], bool)
        # the best two grasps are lifted, each with its own verdict; the best is the old one
        assert [g["lift_success"] for g in case["grasps"][:2]] == case["lifts"]
        assert "lift_success" not in case["grasps"][2]
        assert case["lift_success"] == case["lifts"][0]
        assert case["lift_slip_mm"] == case["grasps"][0]["lift_slip_mm"]
        # the verdict follows the measured slip of the object in the hand (lift.py)
        assert np.isfinite(case["lift_slip_mm"]) and case["lift_slip_mm"] >= 0
        assert case["time_s"] > 0
        ranks = [g["energy"] for g in case["grasps"]]
        assert ranks == sorted(ranks)
    for method in ("partial", "convex-hull"):
        rows = [c for c in result["cases"] if c["method"] == method]
        summary = result["methods"][method]
        assert SUMMARY_KEYS <= set(summary)
        assert summary["n_grasps"] == 6
        lifts = [t for c in rows for t in c["lifts"]]
        assert summary["lifts"] == 4 and summary["lift_successes"] == sum(lifts)
        assert summary["lift_success"] == pytest.approx(np.mean(lifts))
        assert summary["lift_success_best"] == pytest.approx(np.mean([c["lift_success"]
                                                                      for c in rows]))
        assert summary["lift_ci95"] == pytest.approx(wilson_interval(sum(lifts), 4))
        errors = [g["pose_error_mm"] for c in rows for g in c["grasps"]]
        assert summary["pose_error_mm"] == pytest.approx(np.mean(errors))
        per_object = [r for r in result["lifts_per_object"] if r["method"] == method]
        assert [(r["object"], r["lifts"]) for r in per_object] == [("box", 2), ("can", 2)]
        assert [r["successes"] for r in per_object] == [sum(c["lifts"]) for c in rows]
    # without cnn, every method is compared with the first on the same 4 trials
    (paired,) = result["paired"]
    assert (paired["method"], paired["baseline"], paired["trials"]) == ("convex-hull",
                                                                        "partial", 4)
    hull = [t for c in result["cases"] if c["method"] == "convex-hull" for t in c["lifts"]]
    part = [t for c in result["cases"] if c["method"] == "partial" for t in c["lifts"]]
    assert paired["only_method"] == sum(h and not p for h, p in zip(hull, part))
    assert paired["only_baseline"] == sum(p and not h for h, p in zip(hull, part))
    summary = result["methods"]["convex-hull"]
    # the hull of a convex object's view is close to it: the hand ends near its plan
    assert summary["pose_error_mm"] < 40
    md = grasp_markdown(result["methods"], "", result["lifts_per_object"], result["paired"])
    assert "| convex-hull | 6 |" in md and "Table III" in md
    lo, hi = summary["lift_ci95"]
    assert f"({summary['lift_successes']}/4, {100 * lo:.1f}-{100 * hi:.1f})" in md
    assert "| object | partial | convex-hull |" in md and "| convex-hull | partial | 4 |" in md


def test_one_lift_is_the_best_grasp_of_several():
    # --lifts 1 is the old single lift: the best grasp's verdict and slip are the same
    # whether or not the next grasps are lifted too
    pytest.importorskip("mujoco")
    from visuotactile.hand.collision import ObjectCollider

    box = objects()[0][1]      # convex: one convex piece is its own decomposition
    one, three = (grasp_case(box, ObjectCollider(box), n_execute=3, n_directions=2,
                             pieces=[box], n_lifts=k) for k in (1, 3))
    assert len(one["lifts"]) == 1 and len(three["lifts"]) == 3
    assert one["lifts"][0] == three["lifts"][0] == one["lift_success"]
    assert one["lift_slip_mm"] == three["lift_slip_mm"]
    assert [g["pose_error_mm"] for g in one["grasps"]] == \
        [g["pose_error_mm"] for g in three["grasps"]]
    with pytest.raises(InputError, match="at least one lift"):
        grasp_case(box, ObjectCollider(box), n_lifts=0)


def _case(mesh, view, method, lifts):
    return {"mesh": mesh, "view": view, "method": method, "lifts": lifts,
            "lift_success": lifts[0], "grasps": [], "time_s": 0.1,
            "joint_error_best_deg": 1.0}


def test_paired_lifts_and_per_object_rows_on_a_known_table():
    # 4 views x 3 ranks = 12 trials; plus a view only cnn ran (unpaired) and an old case
    # of one lift without the "lifts" key
    T, F = True, False
    cnn = [[T, T, T], [T, T, T], [T, T, F], [T, T, T]]
    hull = [[F, F, F], [T, F, F], [F, T, T], [F, F, T]]
    cases = [_case("mug", v, "cnn", cnn[v]) for v in range(2)]
    cases += [_case("bowl", v, "cnn", cnn[v]) for v in range(2, 4)]
    cases += [_case("mug", v, "convex-hull", hull[v]) for v in range(2)]
    cases += [_case("bowl", v, "convex-hull", hull[v]) for v in range(2, 4)]
    cases.append(_case("bowl", 9, "cnn", [T, T, T]))
    old = _case("mug", 5, "convex-hull", [F])
    del old["lifts"]
    cases.append(old)
    paired = paired_lifts(cases, ["convex-hull", "cnn"])
    # discordant trials: cnn alone 8, the hull alone 1; exact p = 2 P(X <= 1), X ~ B(9, 1/2)
    assert paired == [{"method": "convex-hull", "baseline": "cnn", "trials": 12,
                       "only_method": 1, "only_baseline": 8,
                       "p_value": pytest.approx(2 * 10 / 512)}]
    rows = lifts_per_object(cases, ["cnn", "convex-hull"])
    assert rows == [{"object": "mug", "method": "cnn", "lifts": 6, "successes": 6},
                    {"object": "mug", "method": "convex-hull", "lifts": 7, "successes": 1},
                    {"object": "bowl", "method": "cnn", "lifts": 9, "successes": 8},
                    {"object": "bowl", "method": "convex-hull", "lifts": 6, "successes": 3}]
    summary = summarize_grasps(cases, ["cnn", "convex-hull"])
    assert (summary["convex-hull"]["lift_successes"], summary["convex-hull"]["lifts"]) == (4, 13)
    assert summary["cnn"]["lift_success"] == pytest.approx(14 / 15)
    assert summary["cnn"]["lift_success_best"] == 1.0


def test_cli_writes_json_and_markdown_and_resumes(tmp_path):
    pytest.importorskip("mujoco")
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    objects()[0][1].export(meshes / "box.stl")
    out = tmp_path / "res" / "grasps.json"
    argv = ["grasp", "evaluate", "--meshes", str(meshes), "--views", "1", "--methods",
            "convex-hull", "--directions", "2", "--grasps", "1", "--setup", "floating",
            "--out", str(out)]
    assert main(argv) == 0
    data = json.loads(out.read_text())
    assert set(data) >= {"config", "methods", "cases"}
    assert SUMMARY_KEYS <= set(data["methods"]["convex-hull"])
    assert out.with_suffix(".md").exists()
    assert not list(out.parent.glob(".*partial"))
    # an interrupted run left its finished cases behind: a re-run reuses them
    case = dict(data["cases"][0], pose_error_mm=123.0)
    config = {"views": 1, "seed": 0, "methods": ["convex-hull"], "n_execute": 1,
              "n_directions": 2, "lift": True, "meshes": str(meshes), "setup": "floating"}
    partial = out.parent / f".{out.name}.partial"
    partial.write_text(json.dumps({"config": config, "cases": [case]}))
    assert main(argv) == 0
    assert json.loads(out.read_text())["cases"][0]["pose_error_mm"] == 123.0


def test_cli_bad_method(tmp_path, capsys):
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    objects()[0][1].export(meshes / "box.stl")
    rc = main(["grasp", "evaluate", "--meshes", str(meshes), "--methods", "bogus", "--no-lift",
               "--out", str(tmp_path / "g.json")])
    assert rc == 2
    assert "unknown method" in capsys.readouterr().err


@pytest.mark.parametrize("lifts", ["0", "-2"])
def test_cli_bad_lifts_is_one_line_and_writes_nothing(tmp_path, capsys, lifts):
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    objects()[0][1].export(meshes / "box.stl")
    out = tmp_path / "res" / "g.json"
    rc = main(["grasp", "evaluate", "--meshes", str(meshes), "--methods", "partial",
               "--lifts", lifts, "--out", str(out)])
    assert rc == 2
    err = capsys.readouterr().err.strip()
    assert "--lifts must be at least 1" in err and len(err.splitlines()) == 1
    assert not out.parent.exists() or not list(out.parent.iterdir())


def test_truth_reference_plans_on_the_true_mesh_and_executes_as_planned():
    # grasps planned on the truth itself execute where they were planned: the reference
    # row is the bound a perfect completion gives the planner
    box = trimesh.creation.box((0.06, 0.08, 0.12))
    result = evaluate_grasps([("box", box)], views=1, seed=0, methods=["truth"],
                             n_execute=2, n_directions=3, setup="floating", lift=False)
    (case,) = result["cases"]
    assert case["method"] == "truth" and case["n_grasps"] == 2
    assert case["pose_error_mm"] < 0.5 and case["joint_error_deg"] < 0.5
    with pytest.raises(InputError, match="unknown method"):
        evaluate_grasps([("box", box)], views=1, methods=["truth", "oracle"], lift=False)


def test_tabletop_live_run_with_touches_above_the_table(tmp_path):
    """The live table-top protocol end to end, with guarded moves a hand on a table can make
    (a low box: few contacts, some of them off the view's grid)."""
    from visuotactile.grasping.table import plane_height

    meshes = tmp_path / "meshes"
    meshes.mkdir()
    trimesh.creation.box((0.07, 0.05, 0.04)).export(meshes / "low_box.stl")
    out = tmp_path / "live.json"
    assert main(["grasp", "evaluate", "--meshes", str(meshes), "--views", "1", "--methods",
                 "cnn", "--directions", "2", "--grasps", "1", "--no-lift", "--protocol", "live",
                 "--out", str(out)]) == 0
    case = json.loads(out.read_text())["cases"][0]
    assert case["method"] == "cnn" and np.isfinite(case["pose_error_mm"])
    # the same view, simulated again: its contacts lie on the box, above the table
    from visuotactile.grasping.evaluate import tabletop_views
    from visuotactile.simulation import protocol_sensing

    box = trimesh.load(meshes / "low_box.stl")
    view, cam = tabletop_views("low_box", box, 1, seed=[0, 0],
                               sensing=protocol_sensing("live"))[0]
    assert view.table is not None
    assert plane_height(view.table, view.observation.tactile).min() > -0.012
    # the hand's sweeps carve the cnn's surface on the table too, and the run says so
    assert len(view.observation.free_space()) == 6
    carved = tmp_path / "carved.json"
    assert main(["grasp", "evaluate", "--meshes", str(meshes), "--views", "1", "--methods",
                 "cnn", "--directions", "2", "--grasps", "1", "--no-lift", "--protocol", "live",
                 "--free-space", "--out", str(carved)]) == 0
    assert json.loads(carved.read_text())["config"]["free_space"] is True
    assert main(["grasp", "evaluate", "--meshes", str(meshes), "--free-space",
                 "--out", str(tmp_path / "x.json")]) == 2
    assert not (tmp_path / "x.json").exists()


def test_cli_plans_on_given_weights_mirror_averaged(tmp_path, capsys):
    """``--model cnn=FILE`` and ``--symmetric``: the run completes with those weights,
    averaged over the mirror images, and its record says so (config and provenance)."""
    import shutil

    from visuotactile.models.checkpoint import shipped_weights

    meshes = tmp_path / "meshes"
    meshes.mkdir()
    objects()[0][1].export(meshes / "box.stl")
    weights = tmp_path / "my_cnn.pt"
    shutil.copy(shipped_weights("cnn"), weights)
    base = ["grasp", "evaluate", "--meshes", str(meshes), "--views", "1", "--methods",
            "cnn,convex-hull", "--directions", "1", "--grasps", "1", "--no-lift", "--setup",
            "floating"]
    plain, mirrored = tmp_path / "plain.json", tmp_path / "mirrored.json"
    assert main(base + ["--out", str(plain)]) == 0
    assert main(base + ["--model", f"cnn={weights}", "--symmetric", "--out", str(mirrored)]) == 0
    a, b = (json.loads(p.read_text()) for p in (plain, mirrored))
    assert "symmetric" not in a["config"] and "models" not in a["config"]
    assert b["config"]["symmetric"] is True and b["config"]["models"] == {"cnn": str(weights)}
    assert b["provenance"]["weights"]["cnn"]["path"] == str(weights)
    assert b["provenance"]["weights"]["cnn"]["sha256"] == a["provenance"]["weights"]["cnn"]["sha256"]
    by = {(r["method"], tag): r for tag, d in (("a", a), ("b", b)) for r in d["cases"]}
    # the hull is no network: the same grasp; the mirror-averaged cnn grasps another shape
    assert by[("convex-hull", "a")]["pose_error_mm"] == by[("convex-hull", "b")]["pose_error_mm"]
    assert by[("cnn", "a")]["grasps"] != by[("cnn", "b")]["grasps"]
    # a --model that is not METHOD=FILE is one line, before any work
    capsys.readouterr()
    bad = tmp_path / "bad.json"
    assert main(base + ["--model", "cnn=missing.pt", "--out", str(bad)]) == 2
    err = capsys.readouterr().err.strip()
    assert "--model takes METHOD=MODEL.pt" in err and len(err.splitlines()) == 1
    assert not bad.exists()

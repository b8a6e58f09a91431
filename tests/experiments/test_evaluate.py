import json

import numpy as np
import pytest
import trimesh

from visuotactile.cli import main
from visuotactile.experiments.evaluate import evaluate_objects, simulate_views


def test_simulated_views_pass_the_papers_filter():
    box = trimesh.creation.box((0.06, 0.1, 0.04))
    views = simulate_views("box", box, 3, seed=1)
    assert len(views) == 3
    for v in views:
        occ = v.grid.voxelize(v.observation.depth)
        assert occ.sum() >= 100 and (occ & v.truth).sum() >= 0.8 * occ.sum()
        assert len(v.observation.tactile) > 0
    again = simulate_views("box", box, 3, seed=1)
    np.testing.assert_array_equal(views[0].observation.tactile, again[0].observation.tactile)


def test_convex_hull_of_a_box_scores_near_perfect_and_partial_does_not():
    box = trimesh.creation.box((0.06, 0.1, 0.04))
    r = evaluate_objects([("box", box)], views=2, seed=0, methods=["partial", "convex-hull"])
    hull, partial = r["methods"]["convex-hull"], r["methods"]["partial"]
    assert hull["n"] == partial["n"] == 2
    # Touches on the back plus the front view: the hull of a box is nearly the box.
    assert hull["jaccard_80"] > 0.75 and hull["hausdorff_mm"] < 4.0
    # A surface-only completion has almost no volume (paper Table I: 0.01).
    assert partial["jaccard_80"] < 0.3
    assert set(c["method"] for c in r["cases"]) == {"partial", "convex-hull"}


def test_evaluate_cli_writes_json_table_and_figures(tmp_path, capsys, read_page):
    d = tmp_path / "meshes"
    d.mkdir()
    trimesh.creation.icosphere(3, radius=0.04).export(d / "ball.stl")
    out = tmp_path / "res" / "r.json"
    rc = main(["evaluate", "--meshes", str(d), "--views", "1", "--methods", "partial,convex-hull",
               "--out", str(out), "--html", str(tmp_path / "pages")])
    assert rc == 0
    # the 3D page of the view: clouds, each method titled with its score, the truth
    traces, layout = read_page(tmp_path / "pages" / "ball.html")
    assert [t["type"] for t in traces] == ["scatter3d", "scatter3d", "mesh3d", "mesh3d", "mesh3d"]
    jaccard = {c["method"]: c["jaccard_80"] for c in json.loads(out.read_text())["cases"]}
    assert [a["text"] for a in layout["annotations"]] == [
        "depth + touch", f"partial (Jaccard@80 {jaccard['partial']:.3f})",
        f"convex-hull (Jaccard@80 {jaccard['convex-hull']:.3f})", "truth"]
    truth = np.stack([traces[4][a] for a in "xyz"], 1)       # the ball, 1 m in front
    assert abs(np.linalg.norm(truth - truth.mean(0), axis=1).max() - 0.04) < 1e-3
    res = json.loads(out.read_text())
    assert set(res["methods"]) == {"partial", "convex-hull"}
    for k in ("n", "jaccard_40", "jaccard_80", "hausdorff_mm", "chamfer_mm", "time_s_median"):
        assert k in res["methods"]["convex-hull"]
    assert res["cases"][0]["mesh"] == "ball"
    assert (tmp_path / "res" / "r.md").read_text().count("|") > 10
    assert (tmp_path / "res" / "r_jaccard.png").stat().st_size > 1000
    assert (tmp_path / "res" / "r_completions.png").stat().st_size > 1000
    assert "Table I" in capsys.readouterr().out


def test_evaluate_cli_refuses_pages_where_they_cannot_go(tmp_path, capsys):
    d = tmp_path / "m"
    d.mkdir()
    trimesh.creation.icosphere(2, radius=0.04).export(d / "ball.stl")
    (tmp_path / "afile").write_text("x")
    for html, fragment in ((d / "pages", "inside the input folder"),
                           (tmp_path / "afile", "which is a file")):
        assert main(["evaluate", "--meshes", str(d), "--methods", "partial", "--out",
                     str(tmp_path / "r.json"), "--html", str(html)]) == 2
        assert fragment in capsys.readouterr().err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["afile", "m"]


def test_evaluate_cli_rejects_unknown_method(tmp_path, capsys):
    d = tmp_path / "m"
    d.mkdir()
    trimesh.creation.icosphere(2, radius=0.04).export(d / "ball.stl")
    assert main(["evaluate", "--meshes", str(d), "--methods", "nope", "--out",
                 str(tmp_path / "r.json")]) == 2
    assert "unknown" in capsys.readouterr().err
    assert not (tmp_path / "r.json").exists()


def test_evaluate_cli_resumes_from_finished_cases(tmp_path):
    d = tmp_path / "meshes"
    d.mkdir()
    ball = trimesh.creation.icosphere(3, radius=0.04)
    ball.export(d / "ball.stl")
    out = tmp_path / "r.json"
    view = simulate_views("ball", ball, 1, seed=[0, 0])[0].view
    config = {"views": 1, "seed": 0, "methods": ["partial", "convex-hull"], "noise": "none",
              "touch": "algorithm1", "meshes": str(d)}
    marker = {"mesh": "ball", "view": view, "method": "partial", "split": "unseen_mesh",
              "jaccard_40": 0.123, "jaccard_80": 0.456, "hausdorff_mm": 7.0,
              "hausdorff_max_mm": 9.0, "chamfer_mm": 6.0, "time_s": 0.5}
    partial = tmp_path / ".r.json.partial"
    partial.write_text(json.dumps({"config": config, "cases": [marker]}))
    assert main(["evaluate", "--meshes", str(d), "--views", "1", "--methods", "partial,convex-hull",
                 "--out", str(out)]) == 0
    res = json.loads(out.read_text())
    reused = [c for c in res["cases"] if c["method"] == "partial"]
    assert reused == [marker]                       # taken from the resume file, not recomputed
    assert res["methods"]["convex-hull"]["n"] == 1  # the rest computed
    assert not partial.exists()


def test_live_protocol_touch_curve(tmp_path, capsys):
    d = tmp_path / "meshes"
    d.mkdir()
    trimesh.creation.box((0.08, 0.11, 0.06)).export(d / "box.stl")
    out = tmp_path / "curve.json"
    rc = main(["evaluate", "--meshes", str(d), "--views", "2", "--methods",
               "partial,convex-hull", "--protocol", "live", "--moves", "0,2,6",
               "--out", str(out)])
    assert rc == 0
    res = json.loads(out.read_text())
    assert res["config"]["protocol"] == "live" and res["config"]["noise"] == "kinect"
    assert res["config"]["touch"] == "hand" and res["config"]["moves"] == [0, 2, 6]
    assert sorted(res["touch_curve"]) == ["0", "2", "6"]
    assert {c["moves"] for c in res["cases"]} == {0, 2, 6}
    assert len(res["cases"]) == 2 * 2 * 3
    # the summary table is that of the most moves; touch makes the hull better, not worse
    curve = res["touch_curve"]
    assert res["methods"] == curve["6"]
    assert curve["6"]["convex-hull"]["jaccard_80"] > curve["0"]["convex-hull"]["jaccard_80"]
    assert (tmp_path / "curve_touch_curve.png").stat().st_size > 1000
    assert "against guarded moves" in (tmp_path / "curve.md").read_text()
    # moves count the hand's guarded moves: refused with Algorithm 1's touches
    assert main(["evaluate", "--meshes", str(d), "--protocol", "clean", "--moves", "2",
                 "--out", str(tmp_path / "x.json")]) == 2
    assert "guarded moves" in capsys.readouterr().err
    assert main(["evaluate", "--meshes", str(d), "--protocol", "hand", "--moves", "two",
                 "--out", str(tmp_path / "x.json")]) == 2
    assert not (tmp_path / "x.json").exists()


def test_free_space_carves_only_the_touch_network_and_is_recorded(tmp_path, capsys):
    d = tmp_path / "meshes"
    d.mkdir()
    trimesh.creation.box((0.05, 0.09, 0.03)).export(d / "box.stl")
    plain, carved = tmp_path / "plain.json", tmp_path / "carved.json"
    for out, extra in ((plain, []), (carved, ["--free-space"])):
        assert main(["evaluate", "--meshes", str(d), "--views", "1", "--protocol", "hand",
                     "--methods", "cnn,partial", "--out", str(out)] + extra) == 0
    a, b = (json.loads(p.read_text()) for p in (plain, carved))
    assert "free_space" not in a["config"] and b["config"]["free_space"] is True
    before = {row["method"]: row for row in a["cases"]}
    after = {row["method"]: row for row in b["cases"]}
    assert after["partial"]["jaccard_80"] == before["partial"]["jaccard_80"]
    assert after["cnn"]["jaccard_80"] != before["cnn"]["jaccard_80"]
    # the free space is the hand's: refused with Algorithm 1's touches, nothing written
    capsys.readouterr()
    assert main(["evaluate", "--meshes", str(d), "--protocol", "clean", "--free-space",
                 "--out", str(tmp_path / "x.json")]) == 2
    assert "--free-space carves where the hand swept" in capsys.readouterr().err
    assert not (tmp_path / "x.json").exists()


def test_protocols_share_the_views_and_differ_in_sensing():
    box = trimesh.creation.box((0.08, 0.11, 0.06))
    runs = {p: evaluate_objects([("box", box)], views=1, seed=3, methods=["convex-hull"],
                                protocol=p, moves=4) for p in ("clean", "noisy", "hand", "live")}
    views = {p: r["cases"][0]["view"] for p, r in runs.items()}
    assert len(set(views.values())) == 1
    assert runs["noisy"]["config"]["noise"] == "kinect" and runs["hand"]["config"]["touch"] == "hand"
    with pytest.raises(ValueError, match="protocol"):
        evaluate_objects([("box", box)], views=1, methods=["partial"], protocol="outdoor")


def test_evaluate_symmetric_averages_the_networks_mirror_images(tmp_path):
    from visuotactile.completion import complete
    from visuotactile.metrics import jaccard

    d = tmp_path / "meshes"
    d.mkdir()
    box = trimesh.creation.box((0.05, 0.09, 0.03))
    box.export(d / "box.stl")
    plain, mirrored = tmp_path / "plain.json", tmp_path / "mirrored.json"
    for out, extra in ((plain, []), (mirrored, ["--symmetric"])):
        assert main(["evaluate", "--meshes", str(d), "--views", "1", "--methods",
                     "cnn,convex-hull", "--out", str(out)] + extra) == 0
    a, b = (json.loads(p.read_text()) for p in (plain, mirrored))
    assert "symmetric" not in a["config"] and b["config"]["symmetric"] is True
    # the run's cnn case is the mirror-averaged completion of its view; the hull is untouched
    view = simulate_views("box", box, 1, seed=[0, 0])[0]
    c = complete(view.observation.depth, view.observation.tactile, method="cnn", symmetric=True)
    case = {row["method"]: row for row in b["cases"]}
    assert case["cnn"]["jaccard_40"] == pytest.approx(float(jaccard(c.occupancy, view.truth)))
    before = {row["method"]: row for row in a["cases"]}
    assert case["convex-hull"]["jaccard_80"] == before["convex-hull"]["jaccard_80"]
    assert case["cnn"]["jaccard_40"] != before["cnn"]["jaccard_40"]

"""``visuotactile grasp evaluate``: plan on completions, execute on the truth, report."""
import json

import numpy as np
import pytest
import trimesh

from visuotactile.cli import main
from visuotactile.grasping.evaluate import evaluate_grasps, grasp_markdown

SUMMARY_KEYS = {"n_grasps", "pose_error_mm", "joint_error_deg", "lift_success", "epsilon_mean",
                "time_s_median"}


def objects():
    box = trimesh.creation.box((0.06, 0.08, 0.12))
    can = trimesh.creation.cylinder(radius=0.035, height=0.1, sections=32)
    return [("box", box), ("can", can)]


@pytest.fixture(scope="module")
def result(tmp_path_factory):
    pytest.importorskip("mujoco")
    return evaluate_grasps(objects(), views=1, seed=0, methods=["convex-hull"], n_execute=2,
                           n_directions=3, cache_dir=tmp_path_factory.mktemp("coacd"))


def test_cases_and_summary(result):
    assert len(result["cases"]) == 2
    for case in result["cases"]:
        assert case["method"] == "convex-hull" and case["n_grasps"] == 2
        assert len(case["grasps"]) == 2
        assert np.isfinite(case["pose_error_mm"]) and case["pose_error_mm"] >= 0
        assert isinstance(case["lift_success"], bool)
        # the verdict follows the measured slip of the object in the hand (lift.py)
        assert np.isfinite(case["lift_slip_mm"]) and case["lift_slip_mm"] >= 0
        assert case["time_s"] > 0
        ranks = [g["energy"] for g in case["grasps"]]
        assert ranks == sorted(ranks)
    summary = result["methods"]["convex-hull"]
    assert SUMMARY_KEYS <= set(summary)
    assert summary["n_grasps"] == 4
    lifts = [c["lift_success"] for c in result["cases"]]
    assert summary["lift_success"] == pytest.approx(np.mean(lifts))
    errors = [g["pose_error_mm"] for c in result["cases"] for g in c["grasps"]]
    assert summary["pose_error_mm"] == pytest.approx(np.mean(errors))
    # the hull of a convex object's view is close to it: the hand ends near its plan
    assert summary["pose_error_mm"] < 40
    md = grasp_markdown(result["methods"])
    assert "| convex-hull | 4 |" in md and "Table III" in md


def test_cli_writes_json_and_markdown_and_resumes(tmp_path):
    pytest.importorskip("mujoco")
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    objects()[0][1].export(meshes / "box.stl")
    out = tmp_path / "res" / "grasps.json"
    argv = ["grasp", "evaluate", "--meshes", str(meshes), "--views", "1", "--methods",
            "convex-hull", "--directions", "2", "--grasps", "1", "--out", str(out)]
    assert main(argv) == 0
    data = json.loads(out.read_text())
    assert set(data) >= {"config", "methods", "cases"}
    assert SUMMARY_KEYS <= set(data["methods"]["convex-hull"])
    assert out.with_suffix(".md").exists()
    assert not list(out.parent.glob(".*partial"))
    # an interrupted run left its finished cases behind: a re-run reuses them
    case = dict(data["cases"][0], pose_error_mm=123.0)
    config = {"views": 1, "seed": 0, "methods": ["convex-hull"], "n_execute": 1,
              "n_directions": 2, "lift": True, "meshes": str(meshes)}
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

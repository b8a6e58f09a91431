"""The engines of the long commands (``--engine local|ray``): the same tasks give the same
results, byte for byte, wherever they run; a Ray worker that dies is rerun.

The Ray tests start one local Ray with 2 CPUs for the whole module and are skipped where
Ray is not installed (``pip install -e '.[cluster]'``, ``make test-cluster``).
"""
import hashlib
import json
import logging
import os
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
import trimesh

from visuotactile.cli import main
from visuotactile.dataset.build import BuildConfig, build_dataset, mesh_specs
from visuotactile.engine import RAY_MISSING, check_engine, map_objects, map_tasks
from visuotactile.errors import InputError
from visuotactile.experiments.evaluate import evaluate_objects


def _square(x):
    return x * x


def _fails_on_three(x):
    if x == 3:
        raise InputError("three is not allowed")
    return x


def _views_task(task):
    """An object of ``task["n"]`` views: one case a view, reported after each."""
    cases = []
    for v in range(task["n"]):
        cases.append((task["oi"], v))
        if task["on_view"] is not None:
            task["on_view"](list(cases))
    return cases


def _sha(path):
    return hashlib.sha1(Path(path).read_bytes()).hexdigest()


def _without_times(result):
    """An evaluation's cases and summaries less what depends on the clock."""
    def strip(d):
        return {k: v for k, v in d.items() if not k.startswith("time_s") and k != "plan_time_s"}
    return ([strip(c) for c in result["cases"]],
            {m: strip(e) for m, e in result["methods"].items()})


@pytest.fixture(scope="module")
def mesh_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("engine_meshes")
    trimesh.creation.box((0.08, 0.12, 0.05)).export(d / "box.stl")
    trimesh.creation.cylinder(radius=0.04, height=0.12).export(d / "can.stl")
    trimesh.creation.icosphere(3, radius=0.05).export(d / "ball.stl")
    (d / "corrupt.stl").write_bytes(b"solid nonsense\n this is not an stl\x00\x01")
    return d


def _config():
    return BuildConfig(source="engine test", views_per_mesh=4, holdout_meshes=0.34, seed=5)


@pytest.fixture(scope="module")
def local_build(mesh_dir, tmp_path_factory):
    """The reference: the mesh folder built here, in one process."""
    out = tmp_path_factory.mktemp("local") / "local.h5"
    build_dataset(mesh_specs(meshes=str(mesh_dir)), out, _config(), workers=1)
    return out


# ----------------------------------------------------------------------------- local
def test_local_engine_yields_every_task_with_its_index():
    assert list(map_tasks(_square, [3, 1, 2], workers=1)) == [(0, 9), (1, 1), (2, 4)]
    pooled = list(map_tasks(_square, range(7), workers=2))
    assert sorted(pooled) == [(i, i * i) for i in range(7)]
    with pytest.raises(InputError, match="three"):
        list(map_tasks(_fails_on_three, range(5), workers=2))


def test_objects_come_back_in_order_saved_after_every_view_here_and_every_object_elsewhere():
    expected = [[(0, 0), (0, 1)], [(1, 0), (1, 1), (1, 2)]]
    saved = []
    here = map_objects(_views_task, [dict(oi=0, n=2), dict(oi=1, n=3)], lambda r: r,
                       on_case=saved.append)
    assert here == expected
    # in this process the resume writer sees every case as soon as its view is done
    assert saved == [expected[0][:1], expected[0], expected[0] + expected[1][:1],
                     expected[0] + expected[1][:2], expected[0] + expected[1]]
    saved = []
    pooled = map_objects(_views_task, [dict(oi=0, n=2), dict(oi=1, n=3)], lambda r: r,
                         workers=2, on_case=saved.append)
    assert pooled == expected
    # in worker processes, once an object is back (in the order they finish)
    assert len(saved) == 2 and sorted(saved[-1]) == expected[0] + expected[1]


def test_engine_choices_are_checked_before_any_work(monkeypatch):
    with pytest.raises(InputError, match="unknown engine 'spark'"):
        check_engine("spark")
    with pytest.raises(InputError, match="--workers must be at least 1"):
        check_engine("local", workers=0)
    with pytest.raises(InputError, match="use it with --engine ray"):
        check_engine("local", address="10.0.0.1:6379")
    monkeypatch.setitem(sys.modules, "ray", None)     # as if Ray were not installed
    with pytest.raises(InputError) as e:
        check_engine("ray")
    assert str(e.value) == RAY_MISSING and "pip install 'visuotactile[cluster]'" in str(e.value)


def test_without_ray_every_command_says_how_to_install_it(mesh_dir, tmp_path, capsys,
                                                          monkeypatch):
    monkeypatch.setitem(sys.modules, "ray", None)
    for argv in (["dataset", "build", "--meshes", str(mesh_dir), "--out", str(tmp_path / "d.h5")],
                 ["evaluate", "--meshes", str(mesh_dir), "--methods", "partial",
                  "--out", str(tmp_path / "e.json")],
                 ["grasp", "evaluate", "--meshes", str(mesh_dir), "--methods", "partial",
                  "--out", str(tmp_path / "g.json")]):
        assert main(argv + ["--engine", "ray"]) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "pip install 'visuotactile[cluster]'" in err, err
    assert list(tmp_path.iterdir()) == []          # refused before anything was written
    monkeypatch.undo()
    for extra, message in ((["--address", "10.0.0.1:6379"], "use it with --engine ray"),
                           (["--workers", "0"], "--workers must be at least 1")):
        assert main(["dataset", "build", "--meshes", str(mesh_dir), "--out",
                     str(tmp_path / "d.h5")] + extra) == 2
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and message in err, err
    assert list(tmp_path.iterdir()) == []


def test_evaluate_on_local_workers_gives_the_same_cases():
    objects = [("box", trimesh.creation.box((0.06, 0.1, 0.04))),
               ("brick", trimesh.creation.box((0.09, 0.05, 0.05)))]
    kw = dict(views=1, seed=2, methods=["convex-hull"])
    one = evaluate_objects(objects, **kw)
    two = evaluate_objects(objects, workers=2, **kw)
    assert [c["mesh"] for c in two["cases"]] == ["box", "brick"]
    assert one["cases"][0]["jaccard_80"] != one["cases"][1]["jaccard_80"]
    assert _without_times(two) == _without_times(one)


# ----------------------------------------------------------------------------- ray
@pytest.fixture(scope="module")
def ray_local():
    ray = pytest.importorskip("ray")
    ray.init(num_cpus=2, include_dashboard=False, logging_level=logging.WARNING)
    yield ray
    ray.shutdown()


def test_ray_reruns_a_task_whose_worker_died(ray_local, tmp_path):
    def dies_once(task):
        # task 1 kills its worker process the first time it runs, as a lost node would
        i, marker = task
        if i == 1 and not os.path.exists(marker):
            open(marker, "w").close()
            os._exit(1)
        return i * i

    marker = str(tmp_path / "died")
    tasks = [(i, marker) for i in range(4)]
    assert dict(map_tasks(dies_once, tasks, engine="ray")) == {0: 0, 1: 1, 2: 4, 3: 9}
    assert os.path.exists(marker)      # it did die, and was rerun
    os.unlink(marker)
    # without retries the same death is an error, never a silently missing result
    with pytest.raises(ray_local.exceptions.WorkerCrashedError):
        list(map_tasks(dies_once, tasks, engine="ray", max_retries=0))
    # a task's own exception is its answer: raised as itself, not retried

    def refuses_three(x):
        if x == 3:
            raise InputError("three is not allowed")
        return x

    with pytest.raises(InputError, match="^three is not allowed$"):
        list(map_tasks(refuses_three, range(5), engine="ray"))


def test_ray_build_is_byte_identical_to_the_local_one(ray_local, mesh_dir, tmp_path, capsys):
    argv = ["dataset", "build", "--meshes", str(mesh_dir), "--views-per-mesh", "4",
            "--holdout-meshes", "0.34", "--seed", "5", "--workers", "2"]
    printed = {}
    for engine in ("local", "ray"):
        assert main(argv + ["--out", str(tmp_path / f"{engine}.h5"), "--engine", engine]) == 0
        printed[engine] = capsys.readouterr().out
    assert _sha(tmp_path / "ray.h5") == _sha(tmp_path / "local.h5")
    # the same report: views, meshes and the skipped mesh with its reason
    report = [line.split(" in ")[0].replace("ray.h5", "local.h5")
              for line in printed["ray"].splitlines()]
    assert report == [line.split(" in ")[0] for line in printed["local"].splitlines()]
    assert "skipped corrupt: " in printed["ray"] and "views/s" in printed["ray"]
    assert not (tmp_path / "ray.h5.parts").exists()


def test_interrupted_ray_build_resumes_building_only_the_rest(ray_local, mesh_dir, local_build,
                                                              tmp_path):
    specs = mesh_specs(meshes=str(mesh_dir))
    out = tmp_path / "resumed.h5"
    s = build_dataset(specs, out, _config(), workers=1, max_meshes=2)
    assert not s["complete"] and not out.exists()
    parts = tmp_path / "resumed.h5.parts"
    assert sorted(p.name for p in parts.glob("*.npz")) == ["000000.npz", "000001.npz"]
    # mark a finished part: if the resumed build redid that mesh, the mark would be gone
    with np.load(parts / "000001.npz") as z:
        arrays = {k: z[k] for k in z.files}
    meta = json.loads(str(arrays.pop("meta")))
    np.savez(parts / "000001.npz", meta=np.asarray(json.dumps({**meta, "n_rendered": 99})),
             **arrays)
    s = build_dataset(specs, out, _config(), engine="ray", workers=2)
    assert s["complete"] and s["n_rendered"] == 99 + 2 * 4     # ball, can: 4 views each
    with h5py.File(out, "r") as f, h5py.File(local_build, "r") as ref:
        assert list(f["meshes/n_rendered"]) == [4, 99, 4, 0]     # ball, box, can, corrupt
        for k in ref["views"]:
            np.testing.assert_array_equal(f["views"][k][()], ref["views"][k][()], err_msg=k)


@pytest.mark.slow
def test_evaluate_on_ray_gives_the_same_json_numbers(ray_local, tmp_path):
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    trimesh.creation.box((0.06, 0.1, 0.04)).export(meshes / "box.stl")
    trimesh.creation.icosphere(3, radius=0.045).export(meshes / "ball.stl")
    results = {}
    for engine in ("local", "ray"):
        out = tmp_path / engine / "r.json"
        assert main(["evaluate", "--meshes", str(meshes), "--views", "1", "--methods",
                     "partial,convex-hull", "--out", str(out), "--engine", engine]) == 0
        results[engine] = json.loads(out.read_text())
    assert len(results["ray"]["cases"]) == 4
    assert _without_times(results["ray"]) == _without_times(results["local"])


@pytest.mark.slow
def test_grasp_evaluate_on_ray_gives_the_same_json_numbers(ray_local, tmp_path):
    meshes = tmp_path / "meshes"
    meshes.mkdir()
    trimesh.creation.box((0.06, 0.08, 0.12)).export(meshes / "box.stl")
    trimesh.creation.cylinder(radius=0.035, height=0.1, sections=32).export(meshes / "can.stl")
    results = {}
    for engine in ("local", "ray"):
        out = tmp_path / engine / "g.json"
        assert main(["grasp", "evaluate", "--meshes", str(meshes), "--views", "1",
                     "--methods", "convex-hull", "--directions", "2", "--grasps", "1",
                     "--no-lift", "--out", str(out), "--engine", engine]) == 0
        results[engine] = json.loads(out.read_text())
    assert [c["mesh"] for c in results["ray"]["cases"]] == ["box", "can"]
    assert results["ray"]["cases"][0]["n_grasps"] == 1
    assert _without_times(results["ray"]) == _without_times(results["local"])

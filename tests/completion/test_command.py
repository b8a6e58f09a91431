"""``visuotactile complete``: files in, mesh and report out; bad input is one line, exit 2."""
import json

import numpy as np
import pytest
import trimesh

from conftest import DilateBehind
from visuotactile.cli import main
from visuotactile.errors import InputError


@pytest.fixture()
def clouds(tmp_path, sphere_view):
    depth, tactile = tmp_path / "depth.npy", tmp_path / "touch.xyz"
    np.save(depth, sphere_view.depth)
    np.savetxt(tactile, sphere_view.tactile)
    return depth, tactile


def run(capsys, *argv):
    rc = main(["complete", *map(str, argv)])
    out, err = capsys.readouterr()
    return rc, out, err


def test_complete_writes_a_mesh_and_a_report(tmp_path, clouds, capsys):
    depth, tactile = clouds
    out, rep = tmp_path / "m" / "mesh.ply", tmp_path / "report.json"
    rc, stdout, err = run(capsys, "--depth", depth, "--tactile", tactile, "--method", "convex-hull",
                          "--out", out, "--report", rep)
    assert rc == 0, err
    assert err == ""
    mesh = trimesh.load(out)
    assert len(mesh.faces) > 100 and mesh.is_watertight
    report = json.loads(rep.read_text())
    assert report["method"] == "convex-hull"
    assert report["mesh"]["faces"] == len(mesh.faces)
    assert report["timings_s"]["total"] > 0
    assert report["grid"]["dim"] == 40
    assert "wrote" in stdout


@pytest.mark.parametrize("symmetric", [False, True])
def test_complete_with_a_network(tmp_path, clouds, capsys, monkeypatch, symmetric):
    from visuotactile.completion import cnn

    net = DilateBehind()
    monkeypatch.setattr(cnn, "_load", lambda name, mtime: net)
    out, rep = tmp_path / "mesh.obj", tmp_path / "r.json"
    rc, _, err = run(capsys, "--depth", clouds[0], "--tactile", clouds[1], "--model", "stand-in",
                     "--out", out, "--report", rep, *(["--symmetric"] if symmetric else []))
    assert rc == 0, err
    assert len(trimesh.load(out, force="mesh").faces) > 0
    (x,) = net.inputs
    assert len(x) == (8 if symmetric else 1)          # eight mirror images in one call
    assert json.loads(rep.read_text())["symmetric"] is symmetric


def test_complete_with_several_networks_uses_their_mean(tmp_path, clouds, capsys, monkeypatch):
    from visuotactile.completion import cnn

    nets = {"a.pt": DilateBehind(depth=12), "b.pt": DilateBehind(depth=2)}
    monkeypatch.setattr(cnn, "_load", lambda name, mtime: nets[name])
    out, rep = tmp_path / "mesh.ply", tmp_path / "r.json"
    rc, _, err = run(capsys, "--depth", clouds[0], "--tactile", clouds[1], "--model", "a.pt",
                     "--model", "b.pt", "--out", out, "--report", rep)
    assert rc == 0, err
    assert [len(n.inputs) for n in nets.values()] == [1, 1]   # each member ran once
    assert json.loads(rep.read_text())["model"] == ["a.pt", "b.pt"]
    # the mean is 0.95 where both fill and 0.5, on the fence, where only the deeper one
    # does: the completion lies between the members'
    from visuotactile import io
    from visuotactile.completion import complete

    deep, shallow = (complete(io.read_cloud(clouds[0]), io.read_cloud(clouds[1]), method="cnn",
                              model=nets[m]).mesh for m in ("a.pt", "b.pt"))
    got = trimesh.load(out)
    assert 1.2 * shallow.volume < got.volume < 0.8 * deep.volume
    # weighted 0.8 / 0.2, the deeper network's fill alone passes 0.5: about its completion
    heavy = tmp_path / "heavy.ply"
    rc, _, err = run(capsys, "--depth", clouds[0], "--tactile", clouds[1], "--model", "a.pt@0.8",
                     "--model", "b.pt@0.2", "--out", heavy)
    assert rc == 0, err
    assert trimesh.load(heavy).volume == pytest.approx(deep.volume, rel=0.05)
    assert abs(trimesh.load(heavy).volume - deep.volume) < abs(got.volume - deep.volume) / 5


def test_warnings_go_to_stderr(tmp_path, sphere_view, capsys):
    depth = np.vstack([sphere_view.depth, np.full((3, 3), np.nan)])
    np.save(tmp_path / "d.npy", depth)
    rc, _, err = run(capsys, "--depth", tmp_path / "d.npy", "--method", "partial",
                     "--out", tmp_path / "m.stl")
    assert rc == 0
    assert err.strip() == (f"visuotactile complete: warning: dropped 3 of {len(depth)} depth "
                           "points that are not finite")


def _bad_inputs(tmp_path, sphere_view):
    """case -> (command-line arguments, a fragment the error message must contain)."""
    d = tmp_path
    np.save(d / "empty.npy", np.zeros((0, 3)))
    np.save(d / "nan.npy", np.full((100, 3), np.nan))
    np.save(d / "one.npy", sphere_view.depth[:1])
    np.save(d / "mm.npy", sphere_view.depth * 1000.0)
    np.save(d / "ok.npy", sphere_view.depth)
    np.save(d / "far.npy", sphere_view.tactile + [0.0, 0.0, 1.0])
    (d / "junk.ply").write_bytes(b"\x00\x01 not a ply file")
    return {
        "empty": (["--depth", d / "empty.npy"], "0 finite points"),
        "all-nan": (["--depth", d / "nan.npy"], "0 finite points"),
        "one point": (["--depth", d / "one.npy"], "1 finite points; need at least 10"),
        "millimetres": (["--depth", d / "mm.npy"], "millimetres"),
        "touch outside": (["--depth", d / "ok.npy", "--tactile", d / "far.npy"], "outside"),
        "unreadable": (["--depth", d / "junk.ply"], "junk.ply"),
        "missing": (["--depth", d / "nowhere.npy"], "nowhere.npy"),
        "bad method": (["--depth", d / "ok.npy", "--method", "magic"], "magic"),
        "model for a baseline": (["--depth", d / "ok.npy", "--method", "gpis", "--model", "x.pt"],
                                 "--model"),
        "mirrors for a baseline": (["--depth", d / "ok.npy", "--method", "gpis", "--symmetric"],
                                   "--symmetric applies to the network methods"),
        "bf16 for a baseline": (["--depth", d / "ok.npy", "--method", "partial", "--precision",
                                 "bf16"], "--precision applies to the network methods"),
    }


@pytest.mark.parametrize("case", ["empty", "all-nan", "one point", "millimetres", "touch outside",
                                  "unreadable", "missing", "bad method", "model for a baseline",
                                  "mirrors for a baseline", "bf16 for a baseline"])
def test_bad_input_is_one_line_exit_2_and_no_file(tmp_path, sphere_view, capsys, case):
    argv, fragment = _bad_inputs(tmp_path, sphere_view)[case]
    out, rep = tmp_path / "out" / "mesh.ply", tmp_path / "out" / "report.json"
    if "--method" not in argv:
        argv = argv + ["--method", "partial"]
    rc, stdout, err = run(capsys, *argv, "--out", out, "--report", rep)
    assert rc == 2
    lines = err.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("visuotactile complete: error: ")
    assert fragment in lines[0]
    assert "Traceback" not in err
    assert not out.exists() and not rep.exists()
    assert not (tmp_path / "out").exists() or not any((tmp_path / "out").iterdir())


def test_unknown_output_format_is_refused_before_any_work(tmp_path, clouds, capsys):
    rc, _, err = run(capsys, "--depth", clouds[0], "--method", "partial", "--out", tmp_path / "m.gltf")
    assert rc == 2 and "unknown mesh extension '.gltf'" in err
    assert not (tmp_path / "m.gltf").exists()


def test_complete_writes_a_3d_page_of_the_clouds_and_the_mesh(tmp_path, clouds, capsys,
                                                                read_page):
    depth, tactile = clouds
    page, out = tmp_path / "pages" / "view.html", tmp_path / "m.ply"
    rc, _, err = run(capsys, "--depth", depth, "--tactile", tactile, "--method", "convex-hull",
                     "--out", out, "--html", page)
    assert rc == 0, err
    traces, layout = read_page(page)
    assert [t["type"] for t in traces] == ["scatter3d", "scatter3d", "mesh3d"]
    assert [a["text"] for a in layout["annotations"]] == ["depth + touch", "convex-hull"]
    touches = np.stack([traces[1][a] for a in "xyz"], 1)
    np.testing.assert_allclose(touches, np.loadtxt(tactile), atol=1e-6)
    # the 36,000-face hull is drawn decimated, on the written mesh's surface
    mesh = trimesh.load(out)
    assert 2500 < len(traces[2]["i"]) <= 5000 < len(mesh.faces)
    drawn = np.stack([traces[2][a] for a in "xyz"], 1)
    assert trimesh.proximity.closest_point(mesh, drawn)[1].max() < 2e-3     # < a voxel
    # in the world frame the page shows what the mesh file holds, z up
    pose = np.eye(4)
    pose[:3, :3] = trimesh.transformations.euler_matrix(-np.pi / 2, 0, 0)[:3, :3]
    pose[:3, 3] = [0.5, 0.0, 0.8]
    np.savetxt(tmp_path / "pose.txt", pose)
    world = tmp_path / "world.html"
    rc, _, err = run(capsys, "--depth", depth, "--tactile", tactile, "--method", "convex-hull",
                     "--out", tmp_path / "w.ply", "--camera-pose", tmp_path / "pose.txt",
                     "--frame", "world", "--html", world)
    assert rc == 0, err
    traces, layout = read_page(world)
    np.testing.assert_allclose(np.stack([traces[1][a] for a in "xyz"], 1),
                               trimesh.transform_points(np.loadtxt(tactile), pose), atol=1e-6)
    assert layout["scene"]["camera"]["up"] == {"x": 0, "y": 0, "z": 1}


def test_a_bad_page_name_is_refused_before_any_work(tmp_path, clouds, capsys):
    base = ["--depth", clouds[0], "--method", "partial", "--out", tmp_path / "m.ply"]
    rc, _, err = run(capsys, *base, "--html", tmp_path / "page.png")
    assert rc == 2 and "expected a page name ending in .html" in err
    rc, _, err = run(capsys, *base, "--report", tmp_path / "p.html", "--html", tmp_path / "p.html")
    assert rc == 2 and "--html" in err and "is also --report" in err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["depth.npy", "touch.xyz"]


def test_several_model_files_for_one_method_are_its_weighted_ensemble(tmp_path):
    from visuotactile.completion.command import network_config, network_options

    a, b = tmp_path / "a.pt", tmp_path / "b@home.pt"     # an @ without a number is the path's
    a.write_bytes(b"x")
    b.write_bytes(b"y")
    assert network_options([f"cnn={a}"]) == {"cnn": {"model": str(a)}}
    both = network_options([f"cnn={a}@0.7", f"cnn={b}@0.3", f"depth-cnn={b}"])
    assert both == {"cnn": {"model": [[str(a), 0.7], [str(b), 0.3]]},
                    "depth-cnn": {"model": str(b)}}
    assert network_config(both)["models"]["cnn"] == [[str(a), 0.7], [str(b), 0.3]]
    assert network_options([f"cnn={a}", f"cnn={b}"])["cnn"]["model"] == [[str(a), 1.0],
                                                                          [str(b), 1.0]]
    with pytest.raises(InputError, match="weight must be a non-negative number"):
        network_options([f"cnn={a}@-1"])

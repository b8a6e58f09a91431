"""Regression tests, one per class of bad input that once ended badly (README, "What happens
on bad input"): each now ends in a one-line error or a warned, valid result."""
import shutil
import subprocess
import sys
from pathlib import Path

import h5py
import numpy as np
import pytest
import trimesh

from visuotactile.cli import main
from visuotactile.completion import complete
from visuotactile.errors import InputError
from visuotactile.io import read_cloud, read_mesh

RNG = np.random.default_rng(1)


def _ball_cloud(n=800, center=(0.0, 0.0, 1.0)):
    v = RNG.normal(size=(n, 3))
    v /= np.linalg.norm(v, axis=1, keepdims=True)
    v[:, 2] = -np.abs(v[:, 2])
    return v * 0.05 + np.asarray(center)


def _one_line_error(capsys):
    err = capsys.readouterr().err
    assert err.count("\n") == 1 and " error: " in err, err
    return err


@pytest.fixture(scope="module")
def small_file(small_triplet_file):
    return small_triplet_file


# 1. outputs that destroy inputs
def test_an_output_on_its_own_input_is_refused_and_the_input_kept(tmp_path, capsys):
    cloud = tmp_path / "a.ply"
    trimesh.PointCloud(_ball_cloud()).export(cloud)
    before = cloud.read_bytes()
    assert main(["complete", "--depth", str(cloud), "--out", str(cloud)]) == 2
    assert "is also the input --depth" in _one_line_error(capsys)
    assert main(["complete", "--depth", str(cloud), "--out", str(tmp_path / "m.ply"),
                 "--report", str(tmp_path / "m.ply")]) == 2
    _one_line_error(capsys)
    assert cloud.read_bytes() == before and sorted(p.name for p in tmp_path.iterdir()) == ["a.ply"]


# 3. damaged and foreign files
@pytest.mark.parametrize("damage", ["bytes", "no config", "config not json", "no split",
                                    "foreign"])
def test_damaged_triplet_files_are_named_as_such(small_file, tmp_path, damage, capsys):
    path = tmp_path / "t.h5"
    shutil.copy(small_file, path)
    if damage == "bytes":
        data = bytearray(path.read_bytes())
        with h5py.File(path, "r") as f:     # overwrite bytes inside the depth grids' chunks
            offset = f["views/depth"].id.get_chunk_info(0).byte_offset
        data[offset + 10:offset + 40] = b"\xff" * 30
        path.write_bytes(bytes(data))
    elif damage == "foreign":
        with h5py.File(path, "w") as f:
            f["something"] = np.arange(3)
    else:
        with h5py.File(path, "a") as f:
            if damage == "no config":
                del f.attrs["config"]
            elif damage == "config not json":
                f.attrs["config"] = "{not json"
            else:
                del f["views/split"]
    for argv in (["dataset", "info", str(path)],
                 ["train", "--data", str(path), "--out", str(tmp_path / "n.pt"), "--steps", "1"],
                 ["dataset", "merge", str(path), str(small_file), "--out", str(tmp_path / "m.h5")]):
        assert main(argv) == 2, argv
        err = _one_line_error(capsys)
        assert ("damaged" in err or "not a triplet file" in err or "not a readable" in err), err
    assert sorted(p.name for p in tmp_path.iterdir()) == ["t.h5"]


# 4. inputs the code got silently wrong
def test_wrong_kinds_and_shapes_are_refused_at_complete():
    cloud = _ball_cloud()
    with pytest.raises(InputError, match="True or False"):
        complete(cloud, None, method="cnn", symmetric="no")
    with pytest.raises(InputError, match=r"\(N, 3\)"):
        complete(cloud.T, None, method="partial", camera_pose=np.eye(4))
    with pytest.raises(InputError, match="rigid"):
        complete(cloud, None, method="partial", camera_pose=np.zeros((4, 4)))
    with pytest.raises(InputError, match="rigid"):
        complete(cloud, None, method="partial", camera_pose=np.diag([1.0, 2.0, 1.0, 1.0]))
    two = np.vstack([cloud, cloud + [1.5, 0.0, 0.0]])
    c = complete(two, None, method="convex-hull")
    assert any("more than one object" in w for w in c.warnings)
    assert not any("more than one object" in w
                   for w in complete(cloud, None, method="convex-hull").warnings)


# 5. resource blow-ups
def test_gpis_keeps_a_bounded_number_of_touches():
    cloud = _ball_cloud(400)
    touches = _ball_cloud(20000) * [1, 1, -1] + [0, 0, 2.0]     # the back of the ball
    c = complete(cloud, touches, method="gpis", n=24)
    assert any("kept 300 of the" in w for w in c.warnings)


def test_a_two_million_point_cloud_is_subsampled_and_completes():
    from visuotactile.completion.base import MAX_DEPTH_POINTS, check_inputs

    big = _ball_cloud(2_000_000)
    depth, _, grid, warnings = check_inputs(big)
    assert len(depth) == MAX_DEPTH_POINTS and any("of the 2,000,000" in w for w in warnings)
    # the grid is placed on every point, not only on the subset
    np.testing.assert_allclose(grid.center, (big.min(0) + big.max(0)) / 2)
    c = complete(big, None, method="cnn")
    assert len(c.mesh.faces) > 100


# 6. runs that "succeed" with nothing
def test_runs_with_nothing_to_show_exit_2_and_write_nothing(tmp_path, capsys):
    d = tmp_path / "tiny"
    d.mkdir()
    trimesh.creation.icosphere(1, radius=0.002).export(d / "speck.stl")   # too small to see
    out = tmp_path / "d.h5"
    assert main(["dataset", "build", "--meshes", str(d), "--out", str(out), "--workers", "1",
                 "--views-per-mesh", "2"]) == 2
    assert "no view" in _one_line_error(capsys)
    assert not out.exists() and not (tmp_path / "d.h5.parts").exists()
    assert main(["evaluate", "--meshes", str(d), "--views", "1", "--methods", "partial",
                 "--out", str(tmp_path / "r.json")]) == 2
    assert "no view" in _one_line_error(capsys)
    assert sorted(p.name for p in tmp_path.iterdir()) == ["tiny"]


# 7. leftovers from refused arguments
def test_a_refused_argument_leaves_nothing_that_blocks_the_corrected_command(tmp_path, capsys):
    d = tmp_path / "m"
    d.mkdir()
    trimesh.creation.icosphere(3, radius=0.05).export(d / "ball.stl")
    out = tmp_path / "d.h5"
    base = ["dataset", "build", "--meshes", str(d), "--out", str(out), "--workers", "1",
            "--views-per-mesh", "2", "--holdout-meshes", "0"]
    for bad in (["--touches", "-3"], ["--moves", "5:2"], ["--distance", "0.1:9"],
                ["--contact-error", "-1"]):
        assert main(base + bad) == 2, bad
        _one_line_error(capsys)
        assert sorted(p.name for p in tmp_path.iterdir()) == ["m"]
    assert main(base) == 0 and out.is_file()


# 8. a text mesh that is not UTF-8
def test_a_latin1_ascii_stl_is_read(tmp_path):
    box = trimesh.creation.box((0.05, 0.05, 0.05))
    text = trimesh.exchange.stl.export_stl_ascii(box).replace("solid", "solid caf\xe9", 1)
    path = tmp_path / "latin1.stl"
    path.write_bytes(text.encode("latin-1"))
    assert len(read_mesh(path).faces) == 12


# 9. noise
def test_an_empty_pcd_is_one_line(tmp_path):
    path = tmp_path / "empty.pcd"
    path.write_text("# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\nSIZE 4 4 4\nTYPE F F F\n"
                    "COUNT 1 1 1\nWIDTH 0\nHEIGHT 1\nPOINTS 0\nDATA ascii\n")
    try:
        pts = read_cloud(path)
        assert pts.shape == (0, 3)
    except InputError as exc:
        assert "\n" not in str(exc)
    header_only = tmp_path / "header.pcd"
    header_only.write_text("# .PCD v0.7\nVERSION 0.7\nFIELDS x y z\n")
    with pytest.raises(InputError) as info:
        read_cloud(header_only)
    assert "\n" not in str(info.value)


def test_a_closed_pipe_is_quiet(small_file):
    exe = Path(sys.executable).parent / "visuotactile"
    run = subprocess.run(f"'{exe}' dataset info '{small_file}' | head -c 10", shell=True,
                         capture_output=True, text=True)
    assert run.stderr == "" and len(run.stdout) == 10


def test_an_interrupt_says_whether_a_rerun_resumes(tmp_path, monkeypatch, capsys):
    import visuotactile.completion.command as command

    def interrupted(*args, **kwargs):
        raise KeyboardInterrupt

    monkeypatch.setattr(command, "complete", interrupted)
    cloud = tmp_path / "c.npy"
    np.save(cloud, _ball_cloud())
    assert main(["complete", "--depth", str(cloud), "--out", str(tmp_path / "m.ply")]) == 130
    err = capsys.readouterr().err
    assert "interrupted; nothing was written" in err and "resume" not in err

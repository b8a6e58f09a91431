"""Point clouds and meshes in and out (visuotactile.io)."""
import gzip
import os
import stat

import numpy as np
import pytest
import trimesh
from pypcd4 import Encoding, PointCloud

from visuotactile.errors import InputError
from visuotactile.io import (CLOUD_FORMATS, MESH_FORMATS, atomic_write, read_cloud, read_json,
                             read_mesh, write_cloud, write_mesh)


@pytest.fixture
def points():
    rng = np.random.default_rng(3)
    return rng.normal(size=(257, 3)) * [0.1, 0.1, 0.05] + [0.0, 0.0, 1.0]


# ---------------------------------------------------------------------------- clouds

@pytest.mark.parametrize("ext", CLOUD_FORMATS)
def test_cloud_round_trip(tmp_path, points, ext):
    path = write_cloud(tmp_path / f"cloud{ext}", points)
    back = read_cloud(path)
    assert back.shape == (257, 3) and back.dtype == np.float64
    if ext in (".ply", ".pcd"):
        # 4-byte floats: about 1e-7 relative
        np.testing.assert_allclose(back, points, rtol=0, atol=2e-7)
    else:
        np.testing.assert_array_equal(back, points)
    # nothing but the file itself is left in the folder (no temporary files)
    assert sorted(p.name for p in tmp_path.iterdir()) == [f"cloud{ext}"]


@pytest.mark.parametrize("ext", [".npy", ".xyz", ".ply", ".pcd"])
def test_cloud_keeps_non_finite_rows(tmp_path, ext):
    pts = np.array([[0.0, 0.0, 1.0], [np.nan, np.nan, np.nan], [0.1, 0.2, 0.9]])
    back = read_cloud(write_cloud(tmp_path / f"c{ext}", pts))
    assert back.shape == (3, 3)
    assert np.isnan(back[1]).all() and np.isfinite(back[[0, 2]]).all()


def test_empty_cloud_round_trip(tmp_path):
    for ext in CLOUD_FORMATS:
        assert read_cloud(write_cloud(tmp_path / f"e{ext}", np.zeros((0, 3)))).shape == (0, 3)


@pytest.mark.parametrize("encoding", [Encoding.BINARY, Encoding.ASCII, Encoding.BINARY_COMPRESSED])
def test_reads_pcd_written_by_pypcd4_with_extra_fields(tmp_path, points, encoding):
    intensity = np.arange(len(points), dtype=np.float32)
    cloud = PointCloud.from_points(
        [points[:, 0].astype(np.float32), points[:, 1].astype(np.float32),
         points[:, 2].astype(np.float32), intensity],
        ("x", "y", "z", "intensity"), (np.float32,) * 4)
    path = tmp_path / "scan.pcd"
    cloud.save(path, encoding=encoding)
    back = read_cloud(path)
    np.testing.assert_allclose(back, points, atol=2e-7)


def test_pcd_without_z_is_rejected(tmp_path):
    path = tmp_path / "flat.pcd"
    PointCloud.from_points(np.zeros((4, 2), np.float32), ("x", "y"), (np.float32,) * 2).save(path)
    with pytest.raises(InputError, match="missing z"):
        read_cloud(path)


def test_text_cloud_with_header_comments_commas_and_extra_columns(tmp_path):
    path = tmp_path / "scan.csv"
    path.write_text("# exported by a scanner\nx,y,z,intensity\n"
                    "0.1,0.2,0.9,17\n0.3, -0.2, 1.1 ,4  # a comment\n\n-0.5,0,1e-3,0\n")
    np.testing.assert_array_equal(read_cloud(path),
                                  [[0.1, 0.2, 0.9], [0.3, -0.2, 1.1], [-0.5, 0.0, 1e-3]])


def test_single_point_text_file(tmp_path):
    path = tmp_path / "one.xyz"
    path.write_text("1 2 3\n")
    assert read_cloud(path).tolist() == [[1.0, 2.0, 3.0]]


def test_text_file_with_two_columns_is_rejected(tmp_path):
    path = tmp_path / "xy.txt"
    path.write_text("0.1 0.2\n0.3 0.4\n")
    with pytest.raises(InputError, match=r"xy\.txt.*at least 3 columns.*found 2"):
        read_cloud(path)


def test_ragged_text_file_is_rejected(tmp_path):
    path = tmp_path / "ragged.xyz"
    path.write_text("0 0 1\n0 0 1 5\n")
    with pytest.raises(InputError, match="ragged.xyz"):
        read_cloud(path)


def test_npy_variants(tmp_path, points):
    wide = np.hstack([points, np.ones((len(points), 2))])
    np.save(tmp_path / "wide.npy", wide)
    np.testing.assert_array_equal(read_cloud(tmp_path / "wide.npy"), points)

    structured = np.zeros(5, dtype=[("x", "f4"), ("y", "f4"), ("z", "f4"), ("rgb", "u4")])
    structured["z"] = np.arange(5)
    np.save(tmp_path / "rec.npy", structured)
    assert read_cloud(tmp_path / "rec.npy")[:, 2].tolist() == [0, 1, 2, 3, 4]

    np.save(tmp_path / "xy.npy", points[:, :2])
    with pytest.raises(InputError, match=r"shape \(257, 2\).*expected \(N, 3\)"):
        read_cloud(tmp_path / "xy.npy")
    np.save(tmp_path / "flat.npy", points.ravel())
    with pytest.raises(InputError, match="expected"):
        read_cloud(tmp_path / "flat.npy")


@pytest.mark.parametrize("ext", [".ply", ".pcd", ".npy", ".xyz"])
def test_corrupt_cloud_files(tmp_path, ext):
    path = tmp_path / f"broken{ext}"
    path.write_bytes(b"\x00\xff garbage \x13\x37" * 7)
    with pytest.raises(InputError, match=f"broken\\{ext}"):
        read_cloud(path)


def test_truncated_ply(tmp_path, points):
    path = write_cloud(tmp_path / "c.ply", points)
    path.write_bytes(path.read_bytes()[:-100])
    with pytest.raises(InputError, match=r"c\.ply"):
        read_cloud(path)


def test_unknown_extension_and_missing_file(tmp_path, points):
    with pytest.raises(InputError, match=r"\.las.*expected one of"):
        write_cloud(tmp_path / "cloud.las", points)
    (tmp_path / "cloud.las").write_text("1 2 3")
    with pytest.raises(InputError, match=r"\.las"):
        read_cloud(tmp_path / "cloud.las")
    with pytest.raises(InputError, match="no such file"):
        read_cloud(tmp_path / "absent.ply")


def test_write_rejects_wrong_shape(tmp_path):
    with pytest.raises(InputError, match=r"\(N, 3\).*\(10, 2\)"):
        write_cloud(tmp_path / "c.npy", np.zeros((10, 2)))
    assert not any(tmp_path.iterdir())


# ---------------------------------------------------------------------------- atomicity

def test_failed_write_leaves_no_file_and_keeps_the_old_one(tmp_path):
    path = tmp_path / "out.bin"
    with pytest.raises(RuntimeError):
        with atomic_write(path) as f:
            f.write(b"half")
            raise RuntimeError("interrupted")
    assert not any(tmp_path.iterdir())

    path.write_bytes(b"old")
    with pytest.raises(RuntimeError):
        with atomic_write(path) as f:
            f.write(b"new but incomplete")
            raise RuntimeError("interrupted")
    assert path.read_bytes() == b"old"
    assert [p.name for p in tmp_path.iterdir()] == ["out.bin"]


def test_written_file_has_default_permissions_and_parents_are_created(tmp_path, points):
    path = write_cloud(tmp_path / "new" / "dir" / "c.npy", points)
    umask = os.umask(0)
    os.umask(umask)
    assert stat.S_IMODE(path.stat().st_mode) == 0o666 & ~umask


# ---------------------------------------------------------------------------- meshes

@pytest.mark.parametrize("ext", MESH_FORMATS)
def test_mesh_round_trip(tmp_path, ext):
    mesh = trimesh.creation.cylinder(radius=0.04, height=0.1, sections=24)
    mesh.apply_translation([0.01, -0.02, 1.0])
    back = read_mesh(write_mesh(tmp_path / f"m{ext}", mesh))
    assert back.is_watertight  # duplicate vertices of STL were merged
    assert len(back.faces) == len(mesh.faces)
    np.testing.assert_allclose(back.bounds, mesh.bounds, atol=1e-6)
    assert back.volume == pytest.approx(mesh.volume, rel=1e-5)


def test_multi_part_obj_is_concatenated_in_its_frame(tmp_path):
    a = trimesh.creation.box((0.1, 0.1, 0.1))
    b = trimesh.creation.icosphere(radius=0.05)
    b.apply_translation((0.3, 0, 0))
    path = tmp_path / "scene.obj"
    trimesh.Scene([a, b]).export(path)
    mesh = read_mesh(path)
    assert len(mesh.faces) == len(a.faces) + len(b.faces)
    np.testing.assert_allclose(mesh.bounds, [[-0.05, -0.05, -0.05], [0.35, 0.05, 0.05]], atol=1e-6)


def test_mesh_errors(tmp_path, points):
    cloud = write_cloud(tmp_path / "points.ply", points)
    with pytest.raises(InputError, match="no triangles"):
        read_mesh(cloud)
    (tmp_path / "junk.stl").write_bytes(b"not an stl at all")
    with pytest.raises(InputError, match=r"junk\.stl"):
        read_mesh(tmp_path / "junk.stl")
    (tmp_path / "nan.obj").write_text("v 0 0 0\nv 1 0 0\nv 0 nan 0\nv 0 0 1\n"
                                      "f 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
    with pytest.raises(InputError, match="1 of 4 vertices have non-finite"):
        read_mesh(tmp_path / "nan.obj")
    # one bit flipped in a float of a binary STL: finite, but no object is that large
    box = trimesh.creation.box((0.05, 0.05, 0.05))
    box.vertices[2, 1] = 3e37
    box.export(tmp_path / "huge.stl")
    with pytest.raises(InputError, match=r"vertex coordinate is 3e\+37, beyond 1e\+06"):
        read_mesh(tmp_path / "huge.stl")
    with pytest.raises(InputError, match=r"\.glb"):
        write_mesh(tmp_path / "m.glb", trimesh.creation.box())
    with pytest.raises(InputError, match="trimesh.Trimesh"):
        write_mesh(tmp_path / "m.ply", points)


# ----------------------------------------------------------------------------- output guard
def test_check_outputs_refuses_inputs_folders_files_and_twins(tmp_path):
    from visuotactile.io import check_outputs

    cloud = tmp_path / "a.ply"
    cloud.write_bytes(b"x")
    link = tmp_path / "b.ply"
    link.symlink_to(cloud)
    (tmp_path / "dir").mkdir()
    cases = {
        "also the input --depth": ({"--out": cloud}, {"--depth": cloud}),
        "also the input --depth ": ({"--out": link}, {"--depth": cloud}),   # another name
        "is a folder": ({"--out": tmp_path / "dir"}, {}),
        "which is a file": ({"--out": cloud / "mesh.ply"}, {}),
        "give each output its own name": ({"--out": tmp_path / "m.ply",
                                            "--report": tmp_path / "m.ply"}, {}),
        "inside the input folder": ({"--out": tmp_path / "dir" / "x.h5"},
                                    {"--meshes": tmp_path / "dir"}),
    }
    for message, (outputs, inputs) in cases.items():
        with pytest.raises(InputError, match=message.strip()):
            check_outputs(outputs, inputs)
    check_outputs({"--out": tmp_path / "new" / "m.ply", "--report": None}, {"--depth": cloud})


def test_commands_refuse_an_output_that_would_destroy_an_input(tmp_path, capsys):
    from visuotactile.cli import main

    cloud = tmp_path / "cloud.npy"
    rng = np.random.default_rng(0)
    np.save(cloud, rng.normal([0, 0, 1], 0.03, size=(500, 3)))
    before = cloud.read_bytes()
    data = tmp_path / "d.h5"
    data.write_bytes(b"not really a dataset")
    runs = [
        ["complete", "--depth", str(cloud), "--out", str(cloud.with_suffix(".ply")),
         "--report", str(cloud)],
        ["train", "--data", str(data), "--out", str(data)],
        ["train", "--data", str(data), "--out", str(tmp_path)],
        ["dataset", "merge", str(data), str(data), "--out", str(data)],
        ["evaluate", "--meshes", str(tmp_path), "--out", str(tmp_path / "r.json")],
    ]
    for argv in runs:
        assert main(argv) == 2, argv
        err = capsys.readouterr().err
        assert err.count("\n") == 1 and "error:" in err, err
    assert cloud.read_bytes() == before and data.read_bytes() == b"not really a dataset"
    assert sorted(p.name for p in tmp_path.iterdir()) == ["cloud.npy", "d.h5"]


def test_read_json_reads_plain_and_compressed_files_and_rejects_others(tmp_path):
    plain = tmp_path / "a.json"
    plain.write_text('{"x": NaN, "n": [1, 2]}')
    assert read_json(plain)["n"] == [1, 2]
    packed = tmp_path / "b.json.gz"
    packed.write_bytes(gzip.compress(plain.read_bytes()))
    assert read_json(packed)["n"] == [1, 2]
    bad = tmp_path / "c.json"
    bad.write_text("not json")
    with pytest.raises(InputError, match="not a JSON file"):
        read_json(bad)
    with pytest.raises(InputError, match="no such file"):
        read_json(tmp_path / "missing.json")
    cut = tmp_path / "d.json.gz"
    cut.write_bytes(packed.read_bytes()[:-8])
    with pytest.raises(InputError, match="not a JSON file"):
        read_json(cut)

"""Meshes from folders: flat files, the YCB layout, bad files (visuotactile.objects.folder)."""
import numpy as np
import pytest
import trimesh

from visuotactile.errors import InputError
from visuotactile.objects.folder import (MeshSource, iter_meshes, list_meshes, load_mesh,
                                         load_mesh_folder)


def _box(path, extents=(0.1, 0.06, 0.04), offset=(0.3, -0.2, 0.5)):
    mesh = trimesh.creation.box(extents)
    mesh.apply_translation(offset)
    path.parent.mkdir(parents=True, exist_ok=True)
    mesh.export(path)
    return mesh


# ---------------------------------------------------------------------------- YCB

def test_ycb_folder_lists_64_meshes_by_name(ycb_dir):
    sources = list_meshes(ycb_dir)
    assert len(sources) == 64
    names = [s.name for s in sources]
    assert names == sorted(names) and len(set(names)) == 64
    assert names[0] == "002_master_chef_can" and "065-j_cups" in names
    assert all(s.path.suffix == ".stl" and s.path.stem == s.name for s in sources)


def test_ycb_meshes_load_centred_in_metres(ycb_dir):
    meshes = load_mesh_folder(ycb_dir)
    assert len(meshes) == 64
    for name, mesh in meshes:
        np.testing.assert_allclose(mesh.bounds.mean(axis=0), 0.0, atol=1e-9, err_msg=name)
        assert 0.015 < mesh.extents.max() < 0.32, name
        assert np.isfinite(mesh.vertices).all()
    by_name = dict(meshes)
    # extents from the YCB README table, in mm
    np.testing.assert_allclose(1000 * by_name["002_master_chef_can"].extents, [103, 102, 140],
                               atol=1)
    np.testing.assert_allclose(1000 * by_name["029_plate"].extents, [260, 261, 27], atol=1)
    can = by_name["002_master_chef_can"]
    assert can.metadata["name"] == "002_master_chef_can"
    # the removed offset maps the mesh back to the file's frame
    raw = trimesh.load_mesh(ycb_dir / "002_master_chef_can.stl")
    np.testing.assert_allclose(can.bounds + can.metadata["center_offset"], raw.bounds, atol=1e-9)


# ---------------------------------------------------------------------------- layouts

def test_ycb_layout_and_flat_files(tmp_path):
    _box(tmp_path / "025_mug" / "google_16k" / "nontextured.stl")
    # alternatives of the same object that must not be listed as objects of their own
    _box(tmp_path / "025_mug" / "google_16k" / "textured.obj")
    _box(tmp_path / "025_mug" / "poisson" / "nontextured.ply")
    _box(tmp_path / "035_power_drill" / "google_16k" / "nontextured.stl", extents=(0.2, 0.1, 0.05))
    _box(tmp_path / "flat_block.ply")
    _box(tmp_path / "nested" / "wedge.off")
    (tmp_path / "notes.txt").write_text("not a mesh")
    sources = list_meshes(tmp_path)
    assert [s.name for s in sources] == ["025_mug", "035_power_drill", "flat_block", "wedge"]
    assert sources[0].path == (tmp_path / "025_mug" / "google_16k" / "nontextured.stl").resolve()
    meshes = dict(load_mesh_folder(tmp_path))
    # STL stores 4-byte floats
    np.testing.assert_allclose(meshes["035_power_drill"].extents, [0.2, 0.1, 0.05], atol=1e-7)
    # not recursive: only the flat file at the top
    assert [s.name for s in list_meshes(tmp_path, recursive=False)] == ["flat_block"]


def test_pointing_inside_a_ycb_object_folder(tmp_path):
    _box(tmp_path / "025_mug" / "google_16k" / "nontextured.stl")
    _box(tmp_path / "025_mug" / "google_16k" / "nontextured.ply")
    for where in (tmp_path / "025_mug", tmp_path / "025_mug" / "google_16k"):
        assert [s.name for s in list_meshes(where)] == ["025_mug"]
    single = list_meshes(tmp_path / "025_mug" / "google_16k" / "nontextured.stl")
    assert [s.name for s in single] == ["025_mug"]
    mesh = load_mesh(str(tmp_path / "025_mug" / "google_16k" / "nontextured.stl"))
    assert mesh.metadata["name"] == "025_mug"


def test_equal_stems_are_told_apart_by_folder(tmp_path):
    _box(tmp_path / "a" / "model.obj")
    _box(tmp_path / "b" / "model.obj")
    assert [s.name for s in list_meshes(tmp_path)] == ["a_model", "b_model"]
    _box(tmp_path / "c" / "thing.stl")
    _box(tmp_path / "c" / "thing.ply")
    with pytest.raises(InputError, match="thing"):
        list_meshes(tmp_path)


def test_multi_geometry_file_is_concatenated_and_centred(tmp_path):
    a = trimesh.creation.box((0.1, 0.1, 0.1))
    b = trimesh.creation.icosphere(radius=0.05)
    b.apply_translation((0.3, 0.0, 0.0))
    trimesh.Scene([a, b]).export(tmp_path / "pair.obj")
    mesh = load_mesh(tmp_path / "pair.obj")
    assert len(mesh.faces) == len(a.faces) + len(b.faces)
    np.testing.assert_allclose(mesh.bounds, [[-0.2, -0.05, -0.05], [0.2, 0.05, 0.05]], atol=1e-9)


def test_load_mesh_from_source_keeps_name(tmp_path):
    original = _box(tmp_path / "x.stl", offset=(1.0, 2.0, 3.0))
    mesh = load_mesh(MeshSource("renamed", tmp_path / "x.stl"))
    assert mesh.metadata["name"] == "renamed"
    np.testing.assert_allclose(mesh.metadata["center_offset"], [1.0, 2.0, 3.0], atol=1e-6)
    np.testing.assert_allclose(mesh.bounds.mean(axis=0), 0.0, atol=1e-12)
    assert mesh.volume == pytest.approx(original.volume, rel=1e-5)


# ---------------------------------------------------------------------------- bad input

def test_empty_and_missing_folders(tmp_path):
    with pytest.raises(InputError, match="no mesh files"):
        list_meshes(tmp_path)
    (tmp_path / "readme.md").write_text("nothing here")
    with pytest.raises(InputError, match="no mesh files"):
        load_mesh_folder(tmp_path)
    with pytest.raises(InputError, match="no such folder"):
        list_meshes(tmp_path / "absent")


def test_corrupt_file_in_folder(tmp_path):
    _box(tmp_path / "good.stl")
    (tmp_path / "worse.ply").write_bytes(b"ply\nformat ascii 1.0\nelement vertex 3\n"
                                         b"property float x\nend_header\n1 2\n")
    with pytest.raises(InputError, match=r"worse\.ply"):
        load_mesh_folder(tmp_path)
    with pytest.warns(UserWarning, match="skipping mesh 'worse'"):
        meshes = load_mesh_folder(tmp_path, skip_invalid=True)
    assert [name for name, _ in meshes] == ["good"]
    # iter_meshes loads lazily, in name order: "good" comes out before "worse" is read
    meshes = iter_meshes(tmp_path)
    assert next(meshes)[0] == "good"
    with pytest.raises(InputError, match=r"worse\.ply"):
        next(meshes)


def test_every_mesh_skipped_is_an_error(tmp_path):
    (tmp_path / "junk.stl").write_bytes(b"junk")
    with pytest.warns(UserWarning):
        with pytest.raises(InputError, match="none of the mesh files"):
            load_mesh_folder(tmp_path, skip_invalid=True)


def test_millimetre_mesh_is_rejected_with_a_hint(tmp_path):
    _box(tmp_path / "mm.stl", extents=(100.0, 60.0, 40.0), offset=(0, 0, 0))
    with pytest.raises(InputError, match=r"millimetres.*scale=0\.001"):
        load_mesh(tmp_path / "mm.stl")
    mesh = load_mesh(tmp_path / "mm.stl", scale=0.001)
    np.testing.assert_allclose(mesh.extents, [0.1, 0.06, 0.04], atol=1e-12)


def test_degenerate_meshes(tmp_path):
    plane = trimesh.Trimesh([[0, 0, 0], [0.1, 0, 0], [0.1, 0.1, 0], [0, 0.1, 0], [0.05, 0.05, 0]],
                            [[0, 1, 4], [1, 2, 4], [2, 3, 4], [3, 0, 4]])
    plane.export(tmp_path / "plane.ply")
    with pytest.raises(InputError, match="degenerate.*flat along axis z"):
        load_mesh(tmp_path / "plane.ply")
    tri = trimesh.Trimesh([[0, 0, 0], [0.1, 0, 0], [0, 0.1, 0.1]], [[0, 1, 2]])
    tri.export(tmp_path / "tri.stl")
    with pytest.raises(InputError, match="1 triangles.*at least 4"):
        load_mesh(tmp_path / "tri.stl")
    (tmp_path / "nan.obj").write_text("v 0 0 0\nv 0.1 0 0\nv 0 inf 0\nv 0 0 0.1\n"
                                      "f 1 2 3\nf 1 2 4\nf 1 3 4\nf 2 3 4\n")
    with pytest.raises(InputError, match="non-finite"):
        load_mesh(tmp_path / "nan.obj")
    (tmp_path / "empty.obj").write_text("")
    with pytest.raises(InputError, match="no triangles"):
        load_mesh(tmp_path / "empty.obj")
    with pytest.raises(InputError, match="scale"):
        load_mesh(tmp_path / "plane.ply", scale=-1.0)

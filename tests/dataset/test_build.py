import hashlib
import shutil
from pathlib import Path

import h5py
import numpy as np
import pytest
import trimesh

from visuotactile.cli import main
from visuotactile.errors import InputError
from visuotactile.dataset.build import BuildConfig, assign_mesh_splits, build_dataset, mesh_specs
from visuotactile.dataset.format import SPLIT_CODES
from visuotactile.dataset.info import dataset_info
from visuotactile.training_set import TripletDataset
from visuotactile.models.symmetry import SYMMETRIES, apply_symmetry
from visuotactile.grid import VoxelGrid, unpack


@pytest.fixture(scope="module")
def mesh_dir(tmp_path_factory):
    d = tmp_path_factory.mktemp("meshes")
    trimesh.creation.box((0.08, 0.12, 0.05)).export(d / "box.stl")
    trimesh.creation.cylinder(radius=0.04, height=0.12).export(d / "can.stl")
    trimesh.creation.icosphere(3, radius=0.05).export(d / "ball.stl")
    trimesh.creation.capsule(height=0.1, radius=0.02).export(d / "capsule.stl")
    (d / "corrupt.stl").write_bytes(b"solid nonsense\n this is not an stl\x00\x01")
    return d


def _config(**kw):
    return BuildConfig(source="test", views_per_mesh=6, holdout_meshes=0.25, seed=3, **kw)


def _contents(path):
    out = {}
    with h5py.File(path, "r") as f:
        f.visititems(lambda name, obj: out.__setitem__(name, obj[()]) if isinstance(obj, h5py.Dataset) else None)
        out["attrs"] = dict(f.attrs)
    return out


def _sha(path):
    return hashlib.sha1(open(path, "rb").read()).hexdigest()


def test_build_contents_filter_and_corrupt_mesh(mesh_dir, tmp_path):
    specs = mesh_specs(meshes=str(mesh_dir))
    assert [s.name for s in specs] == sorted(s.name for s in specs) and len(specs) == 5
    out = tmp_path / "d.h5"
    s = build_dataset(specs, out, _config(), workers=1)
    assert s["complete"] and s["n_rendered"] == 4 * 6
    assert list(s["skipped"]) == ["corrupt"]
    assert "skipped" in s["skipped"]["corrupt"] or "unreadable" in s["skipped"]["corrupt"]
    assert not (tmp_path / "d.h5.parts").exists()
    with h5py.File(out, "r") as f:
        n = len(f["views/split"])
        assert n == s["n_views"] > 12
        for row in range(n):
            depth, truth = unpack(f["views/depth"][row]), unpack(f["views/truth"][row])
            # The paper's filter: >= 100 depth voxels, >= 80 % of them inside the truth.
            assert depth.sum() >= 100 and (depth & truth).sum() >= 0.8 * depth.sum()
            # The grid is the depth cloud's: its anchor voxel is occupied by truth or near it.
            g = VoxelGrid(f["views/grid_center"][row], f["views/voxel_size"][row])
            tact = f["views/touch_points"][row]
            tact = tact[np.isfinite(tact[:, 0])]
            idx = g.points_to_indices(tact)
            assert truth[idx[:, 0], idx[:, 1], idx[:, 2]].all()   # touches lie on the truth
        # Exactly one of the four good meshes is held out, and its views are all holdout_mesh.
        mesh_split = f["meshes/split"][:]
        assert (mesh_split == SPLIT_CODES["holdout_mesh"]).sum() == 1
        held = np.flatnonzero(mesh_split == SPLIT_CODES["holdout_mesh"])[0]
        rows = f["views/mesh_index"][:] == held
        assert np.all(f["views/split"][:][rows] == SPLIT_CODES["holdout_mesh"])
        assert (f["views/split"][:] == SPLIT_CODES["holdout_view"]).sum() >= 3


def test_interrupted_build_resumes_to_the_same_file(mesh_dir, tmp_path):
    specs = mesh_specs(meshes=str(mesh_dir))
    whole = tmp_path / "whole.h5"
    build_dataset(specs, whole, _config(), workers=1)
    part = tmp_path / "resumed.h5"
    s = build_dataset(specs, part, _config(), workers=1, max_meshes=2)
    assert not s["complete"] and not part.exists()     # no half-written file
    assert len(list((tmp_path / "resumed.h5.parts").glob("*.npz"))) == 2
    s = build_dataset(specs, part, _config(), workers=2)
    assert s["complete"]
    a, b = _contents(whole), _contents(part)
    assert a.keys() == b.keys()
    for k in a:
        if k != "attrs":
            np.testing.assert_array_equal(a[k], b[k], err_msg=k)
    assert _sha(whole) == _sha(part)


def test_changed_config_does_not_mix_with_unfinished_build(mesh_dir, tmp_path):
    specs = mesh_specs(meshes=str(mesh_dir))
    out = tmp_path / "x.h5"
    build_dataset(specs, out, _config(), workers=1, max_meshes=1)
    with pytest.raises(ValueError, match="another configuration"):
        build_dataset(specs, out, _config(touches=10), workers=1)


def test_mesh_splits_are_seeded_and_sized():
    names = [f"m{i}" for i in range(64)]
    a = assign_mesh_splits(names, 0.2, seed=0)
    assert (a == 2).sum() == 13
    np.testing.assert_array_equal(a, assign_mesh_splits(list(reversed(names)), 0.2, 0)[::-1])
    assert not np.array_equal(a, assign_mesh_splits(names, 0.2, seed=1))


def test_cli_build_info_and_torch_dataset(mesh_dir, tmp_path, capsys):
    out = tmp_path / "cli.h5"
    rc = main(["dataset", "build", "--meshes", str(mesh_dir), "--views-per-mesh", "4",
               "--holdout-meshes", "0.25", "--out", str(out), "--workers", "1"])
    assert rc == 0
    assert "skipped corrupt" in capsys.readouterr().out
    info = dataset_info(out)
    assert info["meshes"] == {"total": 5, "ok": 4, "skipped": {"corrupt": info["meshes"]["skipped"]["corrupt"]}}
    assert sum(e["n_views"] for e in info["splits"].values()) == info["n_views"]
    assert main(["dataset", "info", str(out)]) == 0
    printed = capsys.readouterr().out
    assert "holdout_mesh" in printed and "truth vox" in printed
    assert info["depth_offsets"] and "depth offsets: recorded" in printed

    train = TripletDataset(out, "train", inputs="depth+tactile")
    x, y = train[0]
    assert tuple(x.shape) == (1, 40, 40, 40) and tuple(y.shape) == (40, 40, 40)
    d_only = TripletDataset(out, "train", inputs="depth")[0][0]
    t_only = TripletDataset(out, "train", inputs="tactile")[0][0]
    np.testing.assert_array_equal(x.numpy() > 0, (d_only.numpy() > 0) | (t_only.numpy() > 0))
    two = TripletDataset(out, "train", inputs="depth+tactile", channels="separate")[0][0]
    assert tuple(two.shape) == (2, 40, 40, 40)
    # Touch augmentation: fresh touches at each access, reproducible by seed, on the truth.
    aug = TripletDataset(out, "train", inputs="tactile", touch_augment=True, seed=1)
    first, second = aug[0][0].numpy(), aug[0][0].numpy()
    assert not np.array_equal(first, second)
    assert np.all(y.numpy()[first[0] > 0] == 1)
    again = TripletDataset(out, "train", inputs="tactile", touch_augment=True, seed=1)
    np.testing.assert_array_equal(again[0][0].numpy(), first)
    # Mirror augmentation: each access is one of the 8 mirror images of the stored view,
    # input and truth mapped together, reproducible by seed.
    mirrored = TripletDataset(out, "train", inputs="depth+tactile", mirror_augment=True, seed=2)
    images = {s: (apply_symmetry(x.numpy(), s).tobytes(), apply_symmetry(y.numpy(), s).tobytes())
              for s in SYMMETRIES}
    seen = set()
    for _ in range(12):
        mx, my = mirrored[0]
        match = [s for s, im in images.items() if im == (mx.numpy().tobytes(), my.numpy().tobytes())]
        assert match, "an augmented item is not a mirror image of the stored view"
        seen.update(match)
    assert len(seen) >= 4
    again = TripletDataset(out, "train", inputs="depth+tactile", mirror_augment=True, seed=2)
    mirrored = TripletDataset(out, "train", inputs="depth+tactile", mirror_augment=True, seed=2)
    np.testing.assert_array_equal(again[0][0].numpy(), mirrored[0][0].numpy())


def test_procedural_categories_are_built_and_recorded(tmp_path, capsys):
    out = tmp_path / "p.h5"
    assert main(["dataset", "build", "--procedural", "2", "--categories", "can,box",
                 "--views-per-mesh", "2", "--holdout-meshes", "0", "--workers", "1",
                 "--out", str(out)]) == 0
    info = dataset_info(out)
    assert info["config"]["source"] == "procedural:2:box+can"
    specs = mesh_specs(procedural=2, categories=["can", "box"])
    assert [s.ref for s in specs] == ["0:0:box+can", "1:0:box+can"]
    from visuotactile.dataset.build import load_spec
    from visuotactile.objects.procedural import procedural_object
    for i, spec in enumerate(specs):   # the file's meshes are the subset's objects
        np.testing.assert_array_equal(load_spec(spec)[0].vertices,
                                      procedural_object(i, 0, ["box", "can"])[1].vertices)
    capsys.readouterr()
    assert main(["dataset", "build", "--shapes", "2", "--categories", "can",
                 "--out", str(tmp_path / "s.h5")]) == 2
    assert "use it with --procedural" in capsys.readouterr().err
    assert not (tmp_path / "s.h5").exists()


def test_cli_refuses_bad_input(tmp_path, capsys):
    empty = tmp_path / "empty"
    empty.mkdir()
    assert main(["dataset", "build", "--meshes", str(empty), "--out", str(tmp_path / "a.h5")]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and "error" in err[0]
    notes = tmp_path / "notes.txt"
    notes.write_text("hello")
    assert main(["dataset", "info", str(notes)]) == 2
    assert "not" in capsys.readouterr().err


def test_a_bad_holdout_fraction_leaves_nothing_behind(mesh_dir, tmp_path, capsys):
    out = tmp_path / "a.h5"
    args = ["dataset", "build", "--meshes", str(mesh_dir), "--views-per-mesh", "2",
            "--out", str(out)]
    assert main(args + ["--holdout-meshes", "1.0"]) == 2
    assert "--holdout-meshes must be in [0, 1)" in capsys.readouterr().err
    assert list(tmp_path.iterdir()) == []     # no unfinished build to block the next run


@pytest.fixture(scope="module")
def merge_sources(mesh_dir, tmp_path_factory):
    """Two triplet files of different meshes: the mesh folder's and procedural objects."""
    d = tmp_path_factory.mktemp("sources")
    a, b = d / "a.h5", d / "b.h5"
    build_dataset(mesh_specs(meshes=str(mesh_dir)), a, _config(), workers=1)
    build_dataset(mesh_specs(procedural=3), b,
                  BuildConfig(source="p", views_per_mesh=3, holdout_meshes=0.0), workers=1)
    return a, b


def test_merge_keeps_each_sources_splits(merge_sources, tmp_path):
    a, b = merge_sources
    out = tmp_path / "ab.h5"
    assert main(["dataset", "merge", str(a), str(b), "--out", str(out)]) == 0
    ia, ib, iab = dataset_info(a), dataset_info(b), dataset_info(out)
    assert iab["n_views"] == ia["n_views"] + ib["n_views"]
    for split in ("train", "holdout_view", "holdout_mesh"):
        assert (iab["splits"][split]["n_views"]
                == ia["splits"][split]["n_views"] + ib["splits"][split]["n_views"])
    with h5py.File(out, "r") as f, h5py.File(b, "r") as fb:
        n_a = len(h5py.File(a, "r")["meshes/name"])
        np.testing.assert_array_equal(f["views/mesh_index"][-len(fb["views/split"]):],
                                      fb["views/mesh_index"][:] + n_a)
    assert len(TripletDataset(out, "train")) == ia["splits"]["train"]["n_views"] + ib["splits"]["train"]["n_views"]
    assert main(["dataset", "merge", str(a), str(a), "--out", str(tmp_path / "aa.h5")]) == 2


def test_depth_offsets_are_recorded_read_back_and_mirrored(mesh_dir, tmp_path):
    from visuotactile.models.symmetry import apply_symmetry_to_input
    from visuotactile.sensing.camera import Camera, render_depth

    out = tmp_path / "o.h5"
    build_dataset(mesh_specs(meshes=str(mesh_dir)), out, _config(), workers=1)
    with h5py.File(out, "r") as f:
        off = f["views/depth_offsets"][()]
        depth = f["views/depth"][()]
        assert off.dtype == np.float16 and off.shape[0] == len(depth)
        for row in range(len(depth)):          # one offset per depth voxel, NaN after
            k = int(unpack(depth[row]).sum())
            assert np.isfinite(off[row, :k]).all() and np.isnan(off[row, k:]).all()
        assert np.abs(off[np.isfinite(off)]).max() <= 0.5
    # they are the rendered cloud's: re-render the first training view and compare
    ds = TripletDataset(out, "train", inputs="depth+tactile", channels="offsets")
    row = int(ds.rows[0])
    with h5py.File(out, "r") as f:
        name = f["meshes/name"][f["views/mesh_index"][row]].decode()
        pose = f["views/object_to_camera"][row]
        grid = VoxelGrid(f["views/grid_center"][row], f["views/voxel_size"][row])
    pts = render_depth(trimesh.load(mesh_dir / f"{name}.stl"), Camera(), pose=pose)
    x = ds[0][0].numpy()
    assert x.shape == (4, 40, 40, 40)
    assert (x[0][grid.voxelize(pts)] == 1).all()
    np.testing.assert_allclose(x[1:], grid.point_offsets(pts), atol=1e-3)   # float16 storage

    # and complete() feeds a network the input it was trained on, from the clouds alone
    class Recorder:
        input_mode, channels, inputs = "depth+tactile", "offsets", []

        def predict_proba(self, batch):
            self.inputs.append(np.array(batch))
            return np.full((len(batch), 40, 40, 40), 0.9, np.float32)

    with h5py.File(out, "r") as f:
        touches = f["views/touch_points"][row]
    from visuotactile.completion import complete
    net = Recorder()
    complete(pts, touches[np.isfinite(touches[:, 0])], method="cnn", model=net)
    np.testing.assert_allclose(net.inputs[0][0], x, atol=1e-3)
    # mirror augmentation maps the offsets as vectors, with the grids
    x, y = (a.numpy() for a in ds[0])
    mirrored = TripletDataset(out, "train", channels="offsets", mirror_augment=True, seed=2)
    images = [apply_symmetry_to_input(x[None], s, "offsets")[0] for s in SYMMETRIES]
    for _ in range(6):
        mx = mirrored[0][0].numpy()
        assert any(np.array_equal(mx, im) for im in images)


def test_offsets_survive_a_merge_and_their_absence_is_reported(merge_sources, tmp_path):
    a, b = merge_sources
    ab = tmp_path / "ab.h5"
    assert main(["dataset", "merge", str(a), str(b), "--out", str(ab)]) == 0
    with h5py.File(a, "r") as fa, h5py.File(b, "r") as fb, h5py.File(ab, "r") as f:
        merged = f["views/depth_offsets"][()]
        for part, rows in ((fa, slice(0, len(fa["views/split"]))),
                           (fb, slice(len(fa["views/split"]), None))):
            own = part["views/depth_offsets"][()]
            np.testing.assert_array_equal(merged[rows][:, :own.shape[1]], own)
            assert np.isnan(merged[rows][:, own.shape[1]:]).all()
    b = Path(shutil.copy(b, tmp_path / "b_old.h5"))   # the shared file stays as built
    with h5py.File(b, "a") as f:             # a file from before the offsets were recorded
        del f["views/depth_offsets"]
    with pytest.raises(InputError, match="rebuild it"):
        TripletDataset(b, "train", channels="offsets")
    assert len(TripletDataset(b, "train")) > 0     # the other layouts still read it
    old = tmp_path / "old.h5"
    assert main(["dataset", "merge", str(a), str(b), "--out", str(old)]) == 0
    with h5py.File(old, "r") as f:
        assert "depth_offsets" not in f["views"]


def test_truth_voxeliser_is_recorded_and_files_voxelised_differently_do_not_mix(
        merge_sources, tmp_path, capsys):
    import json

    from visuotactile.dataset.format import open_dataset, read_config

    a, b = merge_sources
    with open_dataset(a) as f:
        assert read_config(f)["truth"] == "exact"
    old = Path(shutil.copy(b, tmp_path / "b_lattice.h5"))
    with h5py.File(old, "a") as f:           # a file from before the exact voxeliser
        config = json.loads(f.attrs["config"])
        del config["truth"]
        f.attrs["config"] = json.dumps(config)
    with open_dataset(old) as f:
        assert read_config(f)["truth"] == "lattice"
    assert main(["dataset", "merge", str(a), str(old), "--out", str(tmp_path / "mixed.h5")]) == 2
    assert "voxelised differently ['exact', 'lattice']" in capsys.readouterr().err
    assert not (tmp_path / "mixed.h5").exists()
    ab = tmp_path / "ab.h5"
    assert main(["dataset", "merge", str(a), str(b), "--out", str(ab)]) == 0
    with open_dataset(ab) as f:
        merged = read_config(f)
    assert merged["truth"] == "exact" and {c["truth"] for c in merged["sources"]} == {"exact"}

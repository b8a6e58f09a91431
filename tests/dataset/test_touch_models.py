"""Touch models in the data pipeline: recorded, resumed, merged, augmented, and 0 touches."""
import h5py
import numpy as np
import pytest
import trimesh

from visuotactile.cli import main
from visuotactile.dataset.build import BuildConfig, build_dataset, mesh_specs
from visuotactile.dataset.format import read_config, read_touch_model
from visuotactile.dataset.info import dataset_info
from visuotactile.dataset.merge import merge_datasets
from visuotactile.training_set import TripletDataset
from visuotactile.grid import VoxelGrid, unpack


@pytest.fixture(scope="module")
def two_meshes(tmp_path_factory):
    d = tmp_path_factory.mktemp("two")
    trimesh.creation.box((0.10, 0.14, 0.06)).export(d / "box.stl")
    trimesh.creation.icosphere(3, radius=0.06).export(d / "ball.stl")
    return d


def _build(meshes, out, **kw):
    config = BuildConfig(source="test", views_per_mesh=5, holdout_meshes=0.0, holdout_views=0.0,
                         seed=2, **kw)
    s = build_dataset(mesh_specs(meshes=str(meshes)), out, config, workers=1)
    assert s["complete"] and s["n_views"] > 0
    return out


@pytest.fixture(scope="module")
def hand_file(two_meshes, tmp_path_factory):
    out = tmp_path_factory.mktemp("hand") / "hand.h5"
    return _build(two_meshes, out, touch_model="hand", moves=[3, 6], contact_error=0.0)


def test_each_touch_model_is_recorded_and_read_back(two_meshes, hand_file, tmp_path):
    a1 = _build(two_meshes, tmp_path / "a1.h5")
    mixed = _build(two_meshes, tmp_path / "mixed.h5", touch_model="mixed", moves=[1, 2])
    expected = {a1: {0}, hand_file: {1}, mixed: {0, 1}}
    for path, codes in expected.items():
        with h5py.File(path, "r") as f:
            got, moves = read_touch_model(f)
            pts = f["views/touch_points"][()]
            assert set(np.unique(got).tolist()) == codes, path
            # every stored contact has its move, and only stored contacts have one
            np.testing.assert_array_equal(moves >= 0, ~np.isnan(pts[..., 0]))
            # the tactile grid is the voxelised contacts
            for row in range(len(got)):
                grid = VoxelGrid(center=f["views/grid_center"][row],
                                 voxel_size=float(f["views/voxel_size"][row]))
                p = pts[row][~np.isnan(pts[row, :, 0])]
                np.testing.assert_array_equal(unpack(f["views/tactile"][row]), grid.voxelize(p))
    with h5py.File(hand_file, "r") as f:
        assert read_config(f)["touch_model"] == "hand"
        _, moves = read_touch_model(f)
        assert moves.max() <= 5 and (moves.max(axis=1) >= 2).mean() > 0.5
    info = dataset_info(mixed)
    assert set(info["touch"]) == {"algorithm1", "hand"}
    assert main(["dataset", "info", str(hand_file)]) == 0


def test_a_resumed_hand_touch_build_equals_an_uninterrupted_one(two_meshes, hand_file, tmp_path):
    specs = mesh_specs(meshes=str(two_meshes))
    config = BuildConfig(source="test", views_per_mesh=5, holdout_meshes=0.0, holdout_views=0.0,
                         seed=2, touch_model="hand", moves=[3, 6], contact_error=0.0)
    out = tmp_path / "resumed.h5"
    assert not build_dataset(specs, out, config, workers=1, max_meshes=1)["complete"]
    assert build_dataset(specs, out, config, workers=2)["complete"]
    with h5py.File(hand_file, "r") as a, h5py.File(out, "r") as b:
        for k in a["views"]:
            np.testing.assert_array_equal(a[f"views/{k}"][()], b[f"views/{k}"][()], err_msg=k)


def test_merge_keeps_each_sources_touch_model(two_meshes, hand_file, tmp_path):
    # a file of other meshes, touched by Algorithm 1
    d = tmp_path / "other"
    d.mkdir()
    trimesh.creation.cylinder(radius=0.04, height=0.12).export(d / "can.stl")
    a1 = _build(d, tmp_path / "a1.h5")
    merged = tmp_path / "merged.h5"
    merge_datasets([a1, hand_file], merged)
    with h5py.File(a1, "r") as f:
        n_a1 = len(f["views/split"])
    with h5py.File(merged, "r") as f:
        codes, moves = read_touch_model(f)
        assert read_config(f)["touch_model"] == "mixed"
        assert (codes[:n_a1] == 0).all() and (codes[n_a1:] == 1).all()
    with h5py.File(hand_file, "r") as f:
        width = f["views/touch_points"].shape[1]
        np.testing.assert_array_equal(moves[n_a1:, :width], f["views/touch_move"][()])


def test_files_from_before_touch_models_read_as_algorithm1(two_meshes, tmp_path):
    old = _build(two_meshes, tmp_path / "old.h5")
    with h5py.File(old, "a") as f:
        for k in ("touch_model", "touch_move", "distance"):
            del f[f"views/{k}"]
        f.attrs["config"] = f.attrs["config"].replace('"touch_model": "algorithm1", ', "")
    with h5py.File(old, "r") as f:
        codes, moves = read_touch_model(f)
        assert read_config(f)["touch_model"] == "algorithm1" and (codes == 0).all()
        np.testing.assert_array_equal(moves >= 0, ~np.isnan(f["views/touch_points"][()][..., 0]))
    assert dataset_info(old)["touch"]["algorithm1"]["n_views"] == len(codes)


def test_augmentation_redraws_subsets_of_the_guarded_moves(hand_file):
    ds = TripletDataset(hand_file, "train", inputs="tactile", channels="separate",
                        touch_augment=True, seed=3)
    with h5py.File(hand_file, "r") as f:
        pts, moves = f["views/touch_points"][()], f["views/touch_move"][()]
        centers, sizes = f["views/grid_center"][()], f["views/voxel_size"][()]
    row = int(np.argmax(moves.max(axis=1)))
    grid = VoxelGrid(center=centers[row], voxel_size=float(sizes[row]))
    made = np.unique(moves[row][moves[row] >= 0])
    subsets = {}
    for slot in range(40):
        touch = ds[(row, 7, 0, slot)][0][1].numpy() > 0
        # the touch of an item is exactly the contacts of some subset of the view's moves
        match = [k for k in range(1 << len(made))
                 if np.array_equal(touch, grid.voxelize(pts[row][np.isin(
                     moves[row], made[[b for b in range(len(made)) if k >> b & 1]])]))]
        assert match, "an augmented touch is not a subset of the recorded moves"
        subsets[slot] = touch
    counts = {int(t.sum()) for t in subsets.values()}
    assert 0 in counts and len(counts) >= 3
    # keyed draws are reproducible, whatever was drawn before
    again = TripletDataset(hand_file, "train", inputs="tactile", channels="separate",
                           touch_augment=True, seed=3)
    np.testing.assert_array_equal(again[(row, 7, 0, 5)][0].numpy(), ds[(row, 7, 0, 5)][0].numpy())
    dropped = TripletDataset(hand_file, "train", inputs="depth+tactile", channels="separate",
                             touch_augment=True, touch_drop=1.0, seed=3)
    x = dropped[(row, 1, 0, 0)][0].numpy()
    assert x[1].sum() == 0 and x[0].sum() > 0
    with pytest.raises(ValueError, match="touch_drop"):
        TripletDataset(hand_file, "train", touch_drop=1.5)


def test_zero_touches_are_a_valid_input_end_to_end(two_meshes, tmp_path):
    from visuotactile.completion import complete
    from visuotactile.train import train

    none = _build(two_meshes, tmp_path / "none.h5", touch_model="hand", moves=[0, 0])
    with h5py.File(none, "r") as f:
        assert np.isnan(f["views/touch_points"][()]).all()
        assert sum(unpack(t).sum() for t in f["views/tactile"][()]) == 0
        depth_points = f["views/object_to_camera"][0]
    r = train(none, tmp_path / "n.pt", inputs="depth+tactile", channels="separate+offsets",
              steps=2, eval_every=2, touch_augment=True, touch_drop=0.5, threads=1,
              progress=False, log=lambda *_: None)
    assert r.out.is_file()
    ball = trimesh.creation.icosphere(3, radius=0.06)
    ball.apply_translation(depth_points[:3, 3])
    depth = ball.vertices[ball.vertices[:, 2] < depth_points[2, 3]]
    c = complete(depth, np.zeros((0, 3)), method="cnn", model=r.out)
    assert len(c.mesh.faces) > 0

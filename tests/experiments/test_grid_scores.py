"""Scoring networks and ensembles over the splits of a triplet file."""
import json

import h5py
import numpy as np
import pytest

from visuotactile.cli import main
from visuotactile.dataset.build import BuildConfig, build_dataset, mesh_specs
from visuotactile.experiments.grid_scores import ensemble_view_jaccards, view_jaccards
from visuotactile.grid import unpack
from visuotactile.models import build_model, save_checkpoint


class SeenPlusCorner:
    """Predicts the seen (depth or touched) voxels at 0.9 and, wrongly, a 4^3 block in one
    corner of the grid, where no object reaches, at 0.8."""
    input_mode, channels, in_channels = "depth+tactile", "merged", 1

    def __init__(self, corner):
        self.block = np.zeros((40, 40, 40), bool)
        self.block[tuple(slice(0, 4) if c == 0 else slice(36, 40) for c in corner)] = True

    def predict_proba(self, x, batch_size=32, precision="fp32"):
        seen = x[:, 0] > 0.5       # the merged channel: depth or touch
        return np.where(seen, 0.9, np.where(self.block, 0.8, 0.0)).astype(np.float32)


@pytest.fixture(scope="module")
def small_set(tmp_path_factory):
    data = tmp_path_factory.mktemp("scores") / "s.h5"
    build_dataset(mesh_specs(shapes=4), data,
                  BuildConfig(source="s", views_per_mesh=3, holdout_meshes=0.25), workers=1)
    return data


def _iou(pred, truth):
    return (pred & truth).sum() / (pred | truth).sum()


def test_members_whose_errors_differ_cancel_in_the_ensemble(small_set):
    a, b = SeenPlusCorner((0, 0, 0)), SeenPlusCorner((1, 1, 1))
    sa, sb, se = ensemble_view_jaccards([a, b], small_set, "train")
    with h5py.File(small_set, "r") as f:
        rows = np.flatnonzero(f["views/split"][:] == 0)
        grids = [(unpack(f["views/depth"][r]) | unpack(f["views/tactile"][r]),
                  unpack(f["views/truth"][r])) for r in rows]
    # the mean is 0.9 on the seen voxels and 0.4 on either block: below the 0.5 threshold,
    # so the ensemble predicts the seen voxels alone, each member them and its block
    assert not any((t & (a.block | b.block)).any() for _, t in grids)
    assert sa == pytest.approx([_iou(s | a.block, t) for s, t in grids])
    assert sb == pytest.approx([_iou(s | b.block, t) for s, t in grids])
    assert se == pytest.approx([_iou(s, t) for s, t in grids])
    assert np.all(se > np.maximum(sa, sb))
    assert view_jaccards(a, small_set, "train") == pytest.approx(sa)


def test_score_command_prints_members_and_ensemble_and_writes_json(small_set, tmp_path, capsys):
    paths = []
    for seed in (0, 1):
        import torch
        torch.manual_seed(seed)
        net = build_model("vtnet", 1, width=0.125)
        net.set_input_spec("depth+tactile", "merged")
        paths.append(str(save_checkpoint(tmp_path / f"n{seed}.pt", net)))
    out = tmp_path / "scores.json"
    args = ["score", "--model", paths[0], "--model", paths[1], "--data", str(small_set),
            "--splits", "train", "holdout_mesh", "--out", str(out)]
    assert main(args) == 0
    text = capsys.readouterr().out
    assert "| ensemble (mean) |" in text and "holdout_mesh (3)" in text
    res = json.loads(out.read_text())
    want = ensemble_view_jaccards(paths, small_set, "holdout_mesh")
    with h5py.File(small_set, "r") as f:
        n_train = int((f["views/split"][:] == 0).sum())
    for name, s in zip([*paths, "ensemble (mean)"], want):
        assert res["scores"][name]["holdout_mesh"]["jaccard"] == pytest.approx(s.mean())
        assert res["scores"][name]["train"]["n"] == n_train


def test_score_command_refuses_bad_input_without_writing(small_set, tmp_path, capsys):
    out = tmp_path / "scores.json"
    assert main(["score", "--model", "cnn", "--data", str(small_set), "--splits", "test",
                 "--out", str(out)]) == 2
    assert "unknown split(s) ['test']" in capsys.readouterr().err
    assert main(["score", "--model", "cnn", "--model", "cnn", "--data", str(small_set)]) == 2
    assert "names a network twice" in capsys.readouterr().err
    assert not out.exists()


def test_the_touch_and_depth_networks_are_scored_with_their_ensemble(small_set, tmp_path):
    # the depth-only network reads its own layout out of the touch network's input
    out = tmp_path / "both.json"
    assert main(["score", "--model", "cnn", "--model", "depth-cnn", "--data", str(small_set),
                 "--splits", "train", "--out", str(out)]) == 0
    scores = json.loads(out.read_text())["scores"]
    text = json.dumps(scores)
    assert "ensemble (mean)" in text and "depth-cnn" in text
    # each member scores as it does alone, on inputs in its own layout
    alone = view_jaccards("depth-cnn", small_set, "train")
    _, mixed_depth, _ = ensemble_view_jaccards(["cnn", "depth-cnn"], small_set, "train")
    np.testing.assert_allclose(mixed_depth, alone, atol=1e-6)


def test_a_shipped_name_is_hashed_by_its_file(small_set, tmp_path):
    from visuotactile.models.checkpoint import shipped_weights
    from visuotactile.provenance import file_hash

    out = tmp_path / "shipped.json"
    assert main(["score", "--model", "cnn", "--data", str(small_set), "--splits", "train",
                 "--out", str(out)]) == 0
    prov = json.loads(out.read_text())["provenance"]
    assert prov["weights"]["cnn"]["sha256"] == file_hash(shipped_weights("cnn"))

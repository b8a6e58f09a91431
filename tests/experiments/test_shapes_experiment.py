import json

import h5py
import numpy as np
import pytest
import torch

from visuotactile.cli import main
from visuotactile.dataset.build import BuildConfig, build_dataset, mesh_specs
from visuotactile.experiments.grid_scores import split_jaccard
from visuotactile.grid import unpack
from visuotactile.models.checkpoint import load_checkpoint
from visuotactile.models.precision import bf16_supported


class DepthIsTheAnswer:
    """A stand-in network that predicts exactly the observed depth voxels."""
    input_mode, channels = "depth", "merged"

    def predict_proba(self, x):
        return x[:, 0]


def test_split_jaccard_matches_a_direct_computation(tmp_path):
    data = tmp_path / "s.h5"
    build_dataset(mesh_specs(shapes=4), data,
                  BuildConfig(source="s", views_per_mesh=3, holdout_meshes=0.25), workers=1)
    got = split_jaccard(DepthIsTheAnswer(), data, "train")
    with h5py.File(data, "r") as f:
        rows = np.flatnonzero(f["views/split"][:] == 0)
        want = []
        for r in rows:
            d, t = unpack(f["views/depth"][r]), unpack(f["views/truth"][r])
            want.append((d & t).sum() / (d | t).sum())
    assert got["n"] == len(rows)
    assert got["jaccard"] == pytest.approx(np.mean(want))
    assert 0.02 < got["jaccard"] < 0.5       # the visible surface is a small part of a solid


def test_shapes_experiment_command_runs_end_to_end(tmp_path, capsys):
    out = tmp_path / "shapes"
    args = ["experiment", "shapes", "--out", str(out), "--shapes", "5", "--views-per-mesh", "2",
            "--steps", "3", "--single-steps", "2", "--width", "0.25", "--single-width", "0.125",
            "--workers", "1", "--threads", "1"]
    assert main(args) == 0
    res = json.loads((out / "hypotheses_results.json").read_text())
    assert res["config"]["variant"] == "hypotheses" and res["config"]["schedule"] == "cosine"
    assert set(res["results"]) == {"tactile", "depth", "depth+tactile"}
    assert set(res["results_symmetric"]) == set(res["results"])
    for mode, per_split in res["results"].items():
        # three steps learn little, but the output prior alone already scores above zero,
        # and a mirror-averaged score is a score of the same network
        assert 0.0 < per_split["holdout_mesh"]["jaccard"] < 1.0
        assert per_split["holdout_mesh"]["n"] == res["results_symmetric"][mode]["holdout_mesh"]["n"]
    table = (out / "hypotheses_results.md").read_text()
    assert "| depth+tactile |" in table and "| depth+tactile, mirror-averaged |" in table
    assert "width 0.25 for depth+tactile, 0.125 for one modality" in table
    assert "merged occupancy input (the paper's)" in table
    widths = {m: load_checkpoint(out / f"hypotheses_{m}.pt")["hparams"]["width"]
              for m in ("depth", "tactile", "depth_tactile")}
    assert widths == {"depth": 0.125, "tactile": 0.125, "depth_tactile": 0.25}
    assert "holdout_mesh" in capsys.readouterr().out
    assert (out / "hypotheses_depth_tactile.pt").is_file()
    steps = {m: max(int(r.split(",")[0]) for r in
                    (out / f"hypotheses_{m}.log.csv").read_text().splitlines()[1:])
             for m in ("depth", "tactile", "depth_tactile")}
    assert steps == {"depth": 2, "tactile": 2, "depth_tactile": 3}
    # the same folder, another set size: refused, nothing overwritten
    before = (out / "shapes_hypotheses.h5").read_bytes()
    assert main(args[:5] + ["6"] + args[6:]) == 2
    assert "was built with" in capsys.readouterr().err
    assert (out / "shapes_hypotheses.h5").read_bytes() == before


def test_shapes_experiment_trains_on_the_chosen_channel_layout_precision_hparams_and_loss(
        tmp_path):
    out = tmp_path / "offsets"
    # bfloat16 where this CPU has it (the table says so), float32 elsewhere
    precision = "bf16" if bf16_supported(torch.device("cpu")) else "fp32"
    assert main(["experiment", "shapes", "--out", str(out), "--shapes", "5",
                 "--views-per-mesh", "2", "--modes", "depth", "--single-steps", "2",
                 "--single-width", "0.125", "--channels", "offsets", "--workers", "1",
                 "--threads", "1", "--precision", precision, "--hparam", "refine=1",
                 "--loss", "bce+lovasz"]) == 0
    ckpt = load_checkpoint(out / "hypotheses_depth.pt")
    assert (ckpt["channels"], ckpt["in_channels"]) == ("offsets", 4)
    assert ckpt["hparams"]["refine"] == 1 and ckpt["hparams"]["width"] == 0.125
    assert ckpt["meta"]["config"].get("precision", "fp32") == precision
    assert ckpt["meta"]["config"]["loss"] == "bce+lovasz"
    res = json.loads((out / "hypotheses_results.json").read_text())
    assert res["config"]["channels"] == "offsets" and set(res["results"]) == {"depth"}
    assert res["config"]["precision"] == precision and res["config"]["hparams"] == {"refine": 1}
    table = (out / "hypotheses_results.md").read_text()
    assert "sub-voxel offsets" in table and "refine 1" in table and "loss bce+lovasz" in table
    assert ("bfloat16" in table) == (precision == "bf16")

"""The shipped networks: they load by name, and touch helps on meshes they never saw."""
import pytest

from visuotactile.dataset.build import BuildConfig, build_dataset, mesh_specs
from visuotactile.experiments.grid_scores import split_jaccard
from visuotactile.models import load_model
from visuotactile.models.checkpoint import load_checkpoint, shipped_weights


def test_shipped_models_load_and_record_their_training():
    for name, mode in (("cnn", "depth+tactile"), ("depth-cnn", "depth")):
        path = shipped_weights(name)
        assert path.stat().st_size < 20 * 2**20            # at most 20 MB in the package
        net = load_model(name)
        assert net.input_mode == mode
        meta = load_checkpoint(path)["meta"]
        assert set(meta["mesh_splits"]) == {"train_mesh", "holdout_mesh"}
        assert len(meta["mesh_splits"]["holdout_mesh"]) >= 10


@pytest.fixture(scope="module")
def holdout_set(ycb_dir, tmp_path_factory):
    """Fresh views (a seed no training view used) of the YCB meshes both models held out."""
    held = set(load_checkpoint(shipped_weights("cnn"))["meta"]["mesh_splits"]["holdout_mesh"])
    specs = [s for s in mesh_specs(meshes=str(ycb_dir)) if s.name in held]
    assert len(specs) == len(held)
    out = tmp_path_factory.mktemp("holdout") / "fresh.h5"
    # holdout_meshes=0: every view lands in "train" of this small file, which is only a container
    cfg = BuildConfig(source="fresh holdout views", views_per_mesh=8, holdout_meshes=0.0,
                      holdout_views=0.0, seed=20261213)
    build_dataset(specs, out, cfg, workers=2)
    return out


def test_shipped_cnn_beats_depth_cnn_on_holdout_meshes(holdout_set):
    touch = split_jaccard("cnn", holdout_set, "train")
    depth = split_jaccard("depth-cnn", holdout_set, "train")
    assert touch["n"] == depth["n"] >= 80
    # the standard error of the difference of two means over ~90 views is about 0.02
    print(f"fresh holdout views: cnn {touch}, depth-cnn {depth}")
    assert touch["jaccard"] > depth["jaccard"] + 0.02, (touch, depth)
    assert touch["jaccard"] > 0.5


def test_averaging_over_mirror_images_helps_the_shipped_cnn(holdout_set):
    # paired on the same views, so the gain (about 0.01) stands far above its noise even on
    # 32 of them (the paired difference's standard error is about 0.002); averaging costs
    # eight passes per view, so the test scores a subset
    once = split_jaccard("cnn", holdout_set, "train", max_views=32)
    mirrored = split_jaccard("cnn", holdout_set, "train", max_views=32, symmetric=True)
    print(f"fresh holdout views: cnn {once['jaccard']:.3f}, averaged over mirrors "
          f"{mirrored['jaccard']:.3f}")
    assert mirrored["jaccard"] > once["jaccard"] + 0.005, (once, mirrored)

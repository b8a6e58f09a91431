"""Training: it learns, resumes exactly, runs data-parallel, and its CLI keeps the contract."""
import csv
import json
import os
import subprocess
import sys
import textwrap
from pathlib import Path

import numpy as np
import pytest
import torch
from torch.utils.data import Dataset, TensorDataset

from visuotactile.cli import main as cli_main
from visuotactile.errors import InputError
from visuotactile.grid import pack
from visuotactile.models import build_model, load_model, make_input
from visuotactile.models.precision import bf16_supported
from visuotactile.train import run_paths, train

SMALL = {"width": 0.25}  # a fast VTNet for tests


def box_views(n, seed):
    """Solid boxes seen from the camera (-z side) and touched from behind (Algorithm 1-like)."""
    rng = np.random.default_rng(seed)
    depth = np.zeros((n, 40, 40, 40), bool)
    touch = np.zeros_like(depth)
    truth = np.zeros_like(depth)
    for i in range(n):
        lo = rng.integers(8, 16, 3)
        hi = lo + rng.integers(6, 18, 3)
        truth[i, lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]] = True
        depth[i, lo[0]:hi[0], lo[1]:hi[1], lo[2]] = True  # the visible front face
        xs, ys = rng.integers(lo[0], hi[0], 5), rng.integers(lo[1], hi[1], 5)
        touch[i, xs, ys, hi[2] - 1] = True  # contacts on the hidden back face
    return depth, touch, truth


def box_dataset(n, seed, inputs="depth+tactile", channels="merged"):
    depth, touch, truth = box_views(n, seed)
    x = np.stack([make_input(d, t, inputs, channels) for d, t in zip(depth, touch)])
    return TensorDataset(torch.from_numpy(x), torch.from_numpy(truth.astype(np.float32)))


@pytest.fixture(scope="module")
def splits():
    return {"train": box_dataset(24, 0), "holdout_view": box_dataset(8, 1),
            "holdout_mesh": box_dataset(8, 2)}


def read_log(path):
    with open(path, newline="") as fh:
        return list(csv.DictReader(fh))


def mean_bce(net, ds):
    x, y = ds.tensors
    with torch.no_grad():
        p = torch.from_numpy(net.predict_proba(x.numpy())).clamp(1e-7, 1 - 1e-7)
    return float(-(y * p.log() + (1 - y) * (1 - p).log()).mean())


def untrained_bce(splits, seed=0):
    """The loss of the network the trainer starts from: initialised as it does, with its
    output prior set to the mean occupancy, and trained zero steps.  The prior alone lowers
    the loss a great deal (0.17 to 0.07 here), so only a loss below this one shows that the
    optimizer steps learned anything."""
    from visuotactile.train import _mean_occupancy

    torch.manual_seed(seed)
    net = build_model("vtnet", 1, **SMALL)
    net.init_output_prior(_mean_occupancy(splits["train"], seed))
    return mean_bce(net, splits["train"])


def test_a_few_steps_lower_the_loss(splits, tmp_path):
    before = untrained_bce(splits)
    res = train(splits, tmp_path / "m.pt", hparams=SMALL, steps=30, batch_size=8, lr=3e-3,
                eval_every=10, eval_batches=1, seed=0, threads=1)
    after = mean_bce(res.model, splits["train"])
    assert after < 0.85 * before
    rows = read_log(res.log)
    assert [r["step"] for r in rows if r["split"] == "holdout_mesh"] == ["10", "20", "30"]
    assert {r["split"] for r in rows} == {"train_batches", "train", "holdout_view", "holdout_mesh"}
    assert list(rows[0]) == ["step", "split", "loss", "jaccard", "wall_s", "lr"]
    # the best holdout-mesh Jaccard is what was kept at --out
    hm = {int(r["step"]): float(r["jaccard"]) for r in rows if r["split"] == "holdout_mesh"}
    best = load_model(res.out)
    assert best.checkpoint_meta["step"] == res.best_step == max(hm, key=hm.get)
    assert best.checkpoint_meta["holdout"] == "holdout_mesh"
    assert (best.arch, best.input_mode, best.channels) == ("vtnet", "depth+tactile", "merged")


def learns_and_is_not_resumed_without(splits, tmp_path, **setting):
    """Train 60 steps with ``setting`` (it must lower the loss), then check that the same run
    without it refuses to resume; returns the trained run's best checkpoint."""
    before = untrained_bce(splits)
    kw = dict(hparams=SMALL, batch_size=8, lr=3e-3, eval_every=10, eval_batches=1, seed=0,
              threads=1)
    res = train(splits, tmp_path / "m.pt", steps=60, **setting, **kw)
    assert mean_bce(res.model, splits["train"]) < 0.85 * before
    with pytest.raises(InputError, match="another configuration"):
        train(splits, tmp_path / "m.pt", steps=70, **kw)
    return load_model(res.out)


@pytest.mark.skipif(not bf16_supported(torch.device("cpu")),
                    reason="this CPU has no AVX512-BF16/AMX")
def test_bf16_training_learns_and_keeps_float32_weights(splits, tmp_path):
    # a float32 run must not resume a bfloat16 one as if it were its own
    best = learns_and_is_not_resumed_without(splits, tmp_path, precision="bf16")
    assert all(p.dtype == torch.float32 for p in best.parameters())
    assert best.checkpoint_meta["config"]["precision"] == "bf16"


def test_lovasz_loss_learns_is_recorded_and_is_not_resumed_as_cross_entropy(splits, tmp_path):
    best = learns_and_is_not_resumed_without(splits, tmp_path, loss="bce+lovasz")
    assert best.checkpoint_meta["config"]["loss"] == "bce+lovasz"
    with pytest.raises(InputError, match="unknown loss"):
        train(splits, tmp_path / "n.pt", hparams=SMALL, steps=1, loss="dice")


class Interrupting(Dataset):
    """A dataset that raises KeyboardInterrupt (Ctrl-C) at its n-th item access."""

    def __init__(self, ds, at):
        self.ds, self.at, self.count = ds, at, 0

    def __len__(self):
        return len(self.ds)

    def __getitem__(self, i):
        self.count += 1
        if self.count == self.at:
            raise KeyboardInterrupt
        return self.ds[i]


def test_resume_continues_the_step_count_and_the_log(splits, tmp_path):
    kw = dict(hparams=SMALL, batch_size=4, lr=1e-3, eval_every=2, eval_batches=1, seed=3,
              threads=1)
    straight = train(splits, tmp_path / "a" / "m.pt", steps=6, **kw)

    out = tmp_path / "b" / "m.pt"
    # items read: all 24 to initialise the output prior, 4 per step, and 4 for the evaluation
    # of the training split at steps 2 and 4, so the 24 + 4 * 4 + 2 * 4 + 2nd falls in step 5
    broken = dict(splits, train=Interrupting(splits["train"], at=24 + 4 * 4 + 2 * 4 + 2))
    with pytest.raises(KeyboardInterrupt):
        train(broken, out, steps=6, **kw)
    _, last, log = run_paths(out)
    assert torch.load(last, weights_only=True)["training"]["step"] == 4
    assert max(int(r["step"]) for r in read_log(log)) == 4

    resumed = train(splits, out, steps=6, **kw)
    assert resumed.step == 6
    steps = [(r["step"], r["split"]) for r in read_log(log)]
    assert steps == [(r["step"], r["split"]) for r in read_log(straight.log)]
    assert len(steps) == len(set(steps)) == 3 * 4
    walls = [float(r["wall_s"]) for r in read_log(log)]
    assert walls == sorted(walls)
    for a, b in zip(straight.model.state_dict().values(), resumed.model.state_dict().values()):
        torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)

    # --steps may grow; anything else that changes the run is refused
    assert train(splits, out, steps=8, **kw).step == 8
    with pytest.raises(InputError, match="another configuration"):
        train(splits, out, steps=10, **dict(kw, lr=1e-4))


def test_a_run_recorded_before_a_hyper_parameter_existed_resumes(splits, tmp_path):
    # VTNet gained ``skip`` after runs were written; a run without the key trained the
    # network without it (VTNet.added_hparams) and resumes as such, not under the new default
    kw = dict(batch_size=4, lr=1e-3, eval_every=2, eval_batches=1, seed=3, threads=1)
    out = tmp_path / "m.pt"
    train(splits, out, steps=2, hparams=dict(SMALL, skip=False), **kw)
    last = run_paths(out)[1]
    rec = torch.load(last, weights_only=False)
    del rec["meta"]["config"]["hparams"]["skip"]
    torch.save(rec, last)
    assert train(splits, out, steps=4, hparams=dict(SMALL, skip=False), **kw).step == 4
    with pytest.raises(InputError, match="another configuration"):
        train(splits, out, steps=6, hparams=SMALL, **kw)       # skip=True is another network


def test_cosine_schedule_decays_to_zero_and_resumes_on_the_same_curve(splits, tmp_path):
    from visuotactile.train import _lr_at

    assert _lr_at(1, 10, 1e-3, "cosine") == pytest.approx(1e-3)
    assert _lr_at(6, 10, 1e-3, "cosine") == pytest.approx(0.5e-3)
    assert 0 < _lr_at(10, 10, 1e-3, "cosine") < 0.03e-3
    assert _lr_at(7, 10, 1e-3, "constant") == 1e-3
    kw = dict(hparams=SMALL, batch_size=4, lr=1e-3, eval_every=2, eval_batches=1, seed=3,
              threads=1, schedule="cosine")
    res = train(splits, tmp_path / "m.pt", steps=8, **kw)
    lrs = [float(r["lr"]) for r in read_log(res.log) if r["split"] == "train"]
    assert lrs == pytest.approx([_lr_at(s, 8, 1e-3, "cosine") for s in (2, 4, 6, 8)], rel=1e-3)
    assert lrs == sorted(lrs, reverse=True)
    # a constant-rate run is another configuration
    with pytest.raises(InputError, match="another configuration"):
        train(splits, tmp_path / "m.pt", steps=10, **dict(kw, schedule="constant"))
    with pytest.raises(InputError, match="schedule"):
        train(splits, tmp_path / "n.pt", steps=2, **dict(kw, schedule="step"))


def test_warmup_ramps_the_rate_up_and_is_part_of_the_run(splits, tmp_path):
    from visuotactile.train import _lr_at

    assert _lr_at(1, 100, 1e-3, "constant", warmup=10) == pytest.approx(1e-4)
    assert _lr_at(5, 100, 1e-3, "constant", warmup=10) == pytest.approx(5e-4)
    assert _lr_at(10, 100, 1e-3, "constant", warmup=10) == pytest.approx(1e-3)
    assert _lr_at(50, 100, 1e-3, "cosine", warmup=10) == pytest.approx(_lr_at(50, 100, 1e-3, "cosine"))
    assert _lr_at(2, 100, 1e-3, "cosine", warmup=4) == pytest.approx(0.5 * _lr_at(2, 100, 1e-3, "cosine"))
    kw = dict(hparams=SMALL, batch_size=4, lr=1e-3, eval_every=2, eval_batches=1, seed=3,
              threads=1)
    res = train(splits, tmp_path / "m.pt", steps=6, warmup=4, **kw)
    lrs = [float(r["lr"]) for r in read_log(res.log) if r["split"] == "train"]
    assert lrs == pytest.approx([0.5e-3, 1e-3, 1e-3])
    assert load_model(res.out).checkpoint_meta["config"]["warmup"] == 4
    with pytest.raises(InputError, match="another configuration"):
        train(splits, tmp_path / "m.pt", steps=8, **kw)
    for bad in (-1, 6):
        with pytest.raises(InputError, match="warmup"):
            train(splits, tmp_path / "n.pt", steps=6, warmup=bad, **kw)


@pytest.fixture(scope="module")
def first_run(splits, tmp_path_factory):
    """A short run of the small network, to start other runs from (shared: 5 s)."""
    return train(splits, tmp_path_factory.mktemp("first") / "a.pt", steps=20, lr=5e-3,
                 hparams=SMALL, batch_size=8, eval_every=20, eval_batches=1, seed=0, threads=1)


def test_init_starts_from_the_given_weights_and_is_part_of_the_run(splits, first_run, tmp_path):
    kw = dict(hparams=SMALL, batch_size=8, eval_every=2, eval_batches=1, seed=0, threads=1)
    first = first_run
    trained = mean_bce(load_model(first.out), splits["train"])
    # a vanishing learning rate keeps the initial weights (the two steps move only the
    # normalisation statistics): the loss is the first run's (to 3 %), below a fresh
    # start's (by 16 % here)
    tuned = train(splits, tmp_path / "b.pt", steps=2, lr=1e-9, init=first.out, **kw)
    assert mean_bce(tuned.model, splits["train"]) == pytest.approx(trained, rel=0.03)
    fresh = train(splits, tmp_path / "c.pt", steps=2, lr=1e-9, **kw)
    assert mean_bce(fresh.model, splits["train"]) > 1.1 * trained
    assert load_model(tuned.out).checkpoint_meta["config"]["init"] == str(first.out)
    # the same --out without --init is another run
    with pytest.raises(InputError, match="another configuration"):
        train(splits, tmp_path / "b.pt", steps=4, lr=1e-9, **kw)
    # weights of another network are refused, saying what differs
    with pytest.raises(InputError, match="hyper-parameters"):
        train(splits, tmp_path / "d.pt", steps=2, lr=1e-9, init=first.out,
              **{**kw, "hparams": {"width": 0.5}})


def test_init_grows_a_network_with_more_attention_layers_from_smaller_weights(splits, first_run,
                                                                             tmp_path):
    kw = dict(batch_size=8, eval_every=2, eval_batches=1, seed=0, threads=1)
    first = first_run
    trained = mean_bce(load_model(first.out), splits["train"])
    grown = train(splits, tmp_path / "g.pt", steps=2, lr=1e-9, init=first.out,
                  hparams={**SMALL, "layers": 3}, **kw)
    # it starts where the smaller network ended (a vanishing rate keeps the weights)
    assert mean_bce(grown.model, splits["train"]) == pytest.approx(trained, rel=0.03)
    net = load_model(grown.out)
    assert net.hparams["layers"] == 3 and len(net.context.layers) == 3
    assert net.checkpoint_meta["config"]["init"] == str(first.out)
    # the hyper-parameters that cannot grow must still match
    with pytest.raises(InputError, match="hyper-parameters"):
        train(splits, tmp_path / "h.pt", steps=2, lr=1e-9, init=first.out,
              hparams={"width": 0.5, "layers": 3}, **kw)


def test_init_refuses_weights_that_saw_a_holdout_mesh(tmp_path):
    pytest.importorskip("visuotactile.training_set")
    import h5py

    data = tmp_path / "d.h5"
    write_triplet_file(data)
    kw = dict(inputs="depth", channels="separate", hparams=SMALL, steps=2, batch_size=4,
              eval_every=2, eval_batches=1, threads=1)
    first = train(data, tmp_path / "a.pt", **kw)
    assert "box0" in load_model(first.out).checkpoint_meta["mesh_splits"]["train_mesh"]
    # the same views, but box0 held out now
    other = tmp_path / "e.h5"
    write_triplet_file(other)
    with h5py.File(other, "r+") as f:
        f["meshes/split"][0] = 2
    with pytest.raises(InputError, match="holds out .*box0"):
        train(other, tmp_path / "b.pt", init=first.out, **kw)
    assert not (tmp_path / "b.pt").exists()
    # a fine-tune on other meshes records both its own and its starting weights' meshes
    renamed = tmp_path / "r.h5"
    write_triplet_file(renamed)
    with h5py.File(renamed, "r+") as f:
        f["meshes/name"][0] = b"crate9"
    tuned = train(renamed, tmp_path / "t.pt", init=first.out, **kw)
    seen = load_model(tuned.out).checkpoint_meta["mesh_splits"]["train_mesh"]
    assert {"box0", "crate9"} <= set(seen)


def test_bad_settings_are_refused(splits, tmp_path):
    with pytest.raises(InputError, match="unknown architecture"):
        train(splits, tmp_path / "m.pt", arch="unet9", steps=1)
    with pytest.raises(InputError, match="channel"):
        train(splits, tmp_path / "m.pt", channels="separate", hparams=SMALL, steps=1, batch_size=2)
    with pytest.raises(InputError, match="no training views"):
        train({"holdout_view": splits["holdout_view"]}, tmp_path / "m.pt", steps=1)
    with pytest.raises(InputError, match="does not exist"):
        train(tmp_path / "none.h5", tmp_path / "m.pt", steps=1)


DDP_SCRIPT = textwrap.dedent("""
    import os, sys, torch
    sys.path.insert(0, {tests!r})
    from test_train import box_dataset, SMALL
    from visuotactile.train import train
    out = {out!r}
    sets = {{"train": box_dataset(16, 0), "holdout_mesh": box_dataset(4, 2)}}
    res = train(sets, out + "/m.pt", hparams=SMALL, steps=3, batch_size=8, lr=1e-3,
                eval_every=2, eval_batches=1, seed=0, threads=1)
    rank = os.environ["RANK"]
    torch.save({{k: v for k, v in res.model.named_parameters()}}, out + f"/rank{{rank}}.pt")
""")


def test_ddp_two_cpu_processes_keep_identical_replicas(tmp_path):
    script = tmp_path / "ddp.py"
    script.write_text(DDP_SCRIPT.format(tests=str(Path(__file__).parent), out=str(tmp_path)))
    env = dict(os.environ, OMP_NUM_THREADS="1")
    proc = subprocess.run([sys.executable, "-m", "torch.distributed.run", "--standalone",
                           "--nproc_per_node", "2", str(script)], env=env, capture_output=True,
                          text=True, timeout=240)
    assert proc.returncode == 0, proc.stderr[-3000:]
    r0 = torch.load(tmp_path / "rank0.pt")
    r1 = torch.load(tmp_path / "rank1.pt")
    init = dict(build_model("vtnet", 1, **SMALL).named_parameters())
    moved = 0
    for name in r0:
        torch.testing.assert_close(r0[name], r1[name], rtol=0, atol=0)
        moved += not torch.equal(r0[name], init[name])
    assert moved > len(r0) // 2  # they trained, in step
    rows = read_log(tmp_path / "m.log.csv")  # written once, by rank 0
    assert [(r["step"], r["split"]) for r in rows] == [
        ("2", "train_batches"), ("2", "train"), ("2", "holdout_mesh"),
        ("3", "train_batches"), ("3", "train"), ("3", "holdout_mesh")]


def write_triplet_file(path, n_per_split=(12, 4, 4), offsets=False):
    """A minimal triplet file in the dataset format (visuotactile.dataset.format)."""
    h5py = pytest.importorskip("h5py")
    depth, touch, truth, split = [], [], [], []
    for code, n in enumerate(n_per_split):
        d, t, g = box_views(n, 10 + code)
        depth += [pack(a) for a in d]
        touch += [pack(a) for a in t]
        truth += [pack(a) for a in g]
        split += [code] * n
    with h5py.File(path, "w") as f:
        f.attrs["format_version"] = 1
        f.attrs["config"] = json.dumps({"touches": 5, "grid": {"dim": 40, "anchor": [20, 20, 18],
                                                                "fill": 0.8}})
        v = f.create_group("views")
        for name, arr in (("depth", depth), ("tactile", touch), ("truth", truth)):
            v[name] = np.stack(arr)
        v["split"] = np.asarray(split, np.uint8)
        v["mesh_index"] = np.arange(len(split), dtype=np.int32)  # a mesh per view
        if offsets:   # the depth points' sub-voxel offsets, as the builder records them
            from visuotactile.dataset.format import write_offsets
            from visuotactile.grid import unpack
            rng = np.random.default_rng(0)
            write_offsets(v, [rng.uniform(-0.5, 0.5, (int(unpack(d).sum()), 3)) for d in depth])
        m = f.create_group("meshes")
        m["name"] = np.array([f"box{i}" for i in range(len(split))], dtype=h5py.string_dtype())
        m["split"] = np.where(np.asarray(split) == 2, 2, 0).astype(np.uint8)


def test_cli_trains_from_a_triplet_file(tmp_path, capsys):
    pytest.importorskip("visuotactile.training_set")
    data = tmp_path / "d.h5"
    write_triplet_file(data)
    out = tmp_path / "depth.pt"
    rc = cli_main(["train", "--data", str(data), "--inputs", "depth", "--channels", "separate",
                   "--out", str(out), "--width", "0.25", "--steps", "4", "--batch-size", "4",
                   "--eval-every", "2", "--threads", "1"])
    assert rc == 0
    assert "best weights" in capsys.readouterr().out
    net = load_model(out)
    assert (net.input_mode, net.channels, net.in_channels) == ("depth", "separate", 2)
    held = net.checkpoint_meta["mesh_splits"]["holdout_mesh"]
    assert held == [f"box{i}" for i in range(16, 20)]  # the last 4 views' meshes
    assert len(read_log(run_paths(out)[2])) == 2 * 4
    rc = cli_main(["train", "--data", str(tmp_path / "nothing.h5"), "--out", str(out)])
    assert rc == 2 and "does not exist" in capsys.readouterr().err
    # mirror augmentation is part of the run's configuration: recorded, and not mixed
    mirrored = tmp_path / "mirrored.pt"
    base = ["train", "--data", str(data), "--inputs", "depth", "--width", "0.25",
            "--batch-size", "4", "--eval-every", "2", "--threads", "1", "--out", str(mirrored)]
    assert cli_main(base + ["--steps", "2", "--mirror-augment"]) == 0
    assert load_model(mirrored).checkpoint_meta["config"]["mirror_augment"] is True
    capsys.readouterr()
    assert cli_main(base + ["--steps", "4"]) == 2
    assert "another configuration" in capsys.readouterr().err
    # so is the loss
    lovasz = base[:-1] + [str(tmp_path / "lovasz.pt"), "--steps", "2", "--loss", "bce+lovasz"]
    assert cli_main(lovasz) == 0
    assert load_model(tmp_path / "lovasz.pt").checkpoint_meta["config"]["loss"] == "bce+lovasz"
    capsys.readouterr()
    # the sub-voxel offsets layout needs a file that records them
    offsets = ["train", "--inputs", "depth+tactile", "--channels", "offsets", "--width", "0.25",
               "--steps", "2", "--batch-size", "4", "--eval-every", "2", "--threads", "1"]
    assert cli_main(offsets + ["--data", str(data), "--out", str(tmp_path / "o.pt")]) == 2
    assert "rebuild it" in capsys.readouterr().err
    data_o = tmp_path / "o.h5"
    write_triplet_file(data_o, offsets=True)
    assert cli_main(offsets + ["--data", str(data_o), "--out", str(tmp_path / "o.pt")]) == 0
    net = load_model(tmp_path / "o.pt")
    assert (net.channels, net.in_channels) == ("offsets", 4)


def test_cli_hparam_reaches_the_architecture_and_bad_ones_are_refused(tmp_path, capsys):
    pytest.importorskip("visuotactile.training_set")
    data = tmp_path / "d.h5"
    write_triplet_file(data)
    base = ["train", "--data", str(data), "--inputs", "depth", "--width", "0.25", "--steps", "2",
            "--batch-size", "4", "--eval-every", "2", "--threads", "1"]
    out = tmp_path / "refined.pt"
    assert cli_main(base + ["--out", str(out), "--hparam", "refine=1", "--hparam", "heads=2"]) == 0
    hp = load_model(out).hparams
    assert (hp["refine"], hp["heads"], hp["width"]) == (1, 2, 0.25)
    capsys.readouterr()
    assert cli_main(base + ["--out", str(tmp_path / "x.pt"), "--hparam", "depth=3"]) == 2
    assert "bad hyper-parameters" in capsys.readouterr().err
    with pytest.raises(SystemExit) as exc:
        cli_main(base + ["--out", str(tmp_path / "x.pt"), "--hparam", "refine"])
    assert exc.value.code == 2 and "expected KEY=VALUE" in capsys.readouterr().err
    assert not (tmp_path / "x.pt").exists()


def test_augmented_runs_resume_and_use_workers_without_changing_the_draws(tmp_path,
                                                                         make_box_and_ball):
    # touch and mirror augmentation draw from (seed, item, step, slot): a resumed run, and a
    # run whose items are loaded by worker processes, see exactly the same training views
    data = make_box_and_ball(tmp_path, views_per_mesh=4, touch_model="mixed", moves=[2, 4])
    kw = dict(inputs="depth+tactile", channels="separate+offsets", hparams=SMALL, batch_size=4,
              lr=1e-3, eval_every=2, eval_batches=1, seed=5, threads=1, touch_augment=True,
              mirror_augment=True, touch_drop=0.3, progress=False, log=lambda *_: None)
    straight = train(data, tmp_path / "a" / "m.pt", steps=6, **kw)
    out = tmp_path / "b" / "m.pt"
    train(data, out, steps=4, **kw)
    resumed = train(data, out, steps=6, **kw)
    workers = train(data, tmp_path / "c" / "m.pt", steps=6, workers=2, **kw)
    for other in (resumed, workers):
        for a, b in zip(straight.model.state_dict().values(), other.model.state_dict().values()):
            torch.testing.assert_close(a, b, rtol=1e-5, atol=1e-6)
    # and the draws matter: the same batches with other augmentation train another network
    other = train(data, tmp_path / "d" / "m.pt", steps=6, **dict(kw, touch_drop=0.9))
    assert any(not torch.allclose(a, b) for a, b in zip(straight.model.state_dict().values(),
                                                        other.model.state_dict().values()))

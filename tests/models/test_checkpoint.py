"""Checkpoints record what a network needs and refuse what does not fit."""
import numpy as np
import pytest
import torch

from visuotactile import __version__
from visuotactile.errors import InputError
from visuotactile.models import build_model, checkpoint, load_model, save_checkpoint
from visuotactile.models.checkpoint import load_checkpoint


def _x(c=1, seed=0):
    rng = np.random.default_rng(seed)
    return (rng.random((2, c, 40, 40, 40)) < 0.05).astype(np.float32)


def _trained_like(arch="vtnet", c=2, **hp):
    torch.manual_seed(1)
    net = build_model(arch, c, **hp)
    net.set_input_spec("depth", "separate" if c == 2 else "merged")
    # non-trivial batch-norm statistics, as after training
    net.train()
    with torch.no_grad():
        net(torch.from_numpy(_x(c, 3)))
    return net.eval()


def test_round_trip_records_everything(tmp_path):
    net = _trained_like(c=2, width=0.25)
    meta = {"step": 120, "metrics": {"train": {"jaccard": 0.5}}}
    path = save_checkpoint(tmp_path / "m.pt", net, meta)
    assert path.stat().st_mode & 0o044  # readable by others, as a shipped file must be
    rec = load_checkpoint(path)
    assert rec["arch"] == "vtnet" and rec["hparams"]["width"] == 0.25
    assert rec["input_mode"] == "depth" and rec["channels"] == "separate"
    assert rec["grid"] == {"dim": 40, "anchor": [20, 20, 18], "fill": 0.8}
    assert rec["version"] == __version__ and rec["meta"]["step"] == 120
    back = load_model(path)
    assert (back.input_mode, back.channels, back.in_channels) == ("depth", "separate", 2)
    assert back.checkpoint_meta["metrics"]["train"]["jaccard"] == 0.5
    np.testing.assert_array_equal(back.predict_proba(_x(2)), net.predict_proba(_x(2)))


def test_half_precision_file_is_smaller_and_loads_as_float32(tmp_path):
    net = _trained_like("varley2017", c=1, width=0.05)
    full = save_checkpoint(tmp_path / "full.pt", net)
    half = save_checkpoint(tmp_path / "half.pt", net, half=True)
    assert half.stat().st_size < 0.55 * full.stat().st_size
    back = load_model(half)
    assert all(p.dtype == torch.float32 for p in back.parameters())
    np.testing.assert_allclose(back.predict_proba(_x()), net.predict_proba(_x()), atol=5e-3)


def test_a_checkpoint_that_does_not_fit_is_refused(tmp_path):
    path = save_checkpoint(tmp_path / "m.pt", _trained_like("varley2017", c=1, width=0.02))
    rec = torch.load(path, weights_only=True)

    bad = dict(rec, hparams={"width": 0.03})  # weights of another width
    torch.save(bad, tmp_path / "width.pt")
    with pytest.raises(InputError, match="do not fit a varley2017 network.*wrong shape"):
        load_model(tmp_path / "width.pt")

    bad = dict(rec, grid={"dim": 32, "anchor": [16, 16, 16], "fill": 0.8})
    torch.save(bad, tmp_path / "grid.pt")
    with pytest.raises(InputError, match="grid convention"):
        load_model(tmp_path / "grid.pt")

    torch.save(dict(rec, arch="conv4_dense3"), tmp_path / "arch.pt")
    with pytest.raises(InputError, match="architecture 'conv4_dense3'"):
        load_model(tmp_path / "arch.pt")

    torch.save(rec["state_dict"], tmp_path / "bare.pt")  # a bare state_dict
    with pytest.raises(InputError, match="not a visuotactile model checkpoint"):
        load_model(tmp_path / "bare.pt")

    (tmp_path / "junk.pt").write_bytes(b"\x00 not a torch file")
    with pytest.raises(InputError, match="not a readable model checkpoint"):
        load_model(tmp_path / "junk.pt")

    with pytest.raises(InputError, match="does not exist"):
        load_model(tmp_path / "missing.pt")


def test_missing_shipped_weights_name_the_file_and_the_command(tmp_path, monkeypatch):
    monkeypatch.setattr(checkpoint, "WEIGHTS_DIR", tmp_path)
    with pytest.raises(InputError, match=r"depth-cnn\.pt does not exist.*--inputs depth "):
        load_model("depth-cnn")
    net = _trained_like(c=1, width=0.25)
    net.set_input_spec("depth+tactile", "merged")
    save_checkpoint(tmp_path / "cnn.pt", net, half=True)
    assert load_model("cnn").input_mode == "depth+tactile"


@pytest.mark.parametrize("key, c, absent", [
    ("prior", 1, lambda net: net.prior is None),   # VTNet gained a learned prior offset
    ("skip", 2, lambda net: net.skip is False),    # and later the input skip
])
def test_checkpoints_from_before_an_added_hyper_parameter_still_load(tmp_path, key, c, absent):
    # a checkpoint written before records no such key and no weights for it
    old = _trained_like(c=c, width=0.25, **{key: False})
    path = save_checkpoint(tmp_path / "old.pt", old)
    rec = torch.load(path, weights_only=True)
    del rec["hparams"][key]
    torch.save(rec, path)
    back = load_model(path)
    assert absent(back) and back.hparams[key] is False
    np.testing.assert_array_equal(back.predict_proba(_x(c=c)), old.predict_proba(_x(c=c)))

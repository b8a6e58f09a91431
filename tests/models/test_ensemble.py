"""Ensembles: the mean of their members, refused when the members read different inputs."""
import numpy as np
import pytest

from visuotactile.errors import InputError
from visuotactile.models import Ensemble, build_model, load_ensemble, save_checkpoint


class Constant:
    """A stand-in network that predicts one probability everywhere."""

    def __init__(self, p, input_mode="depth+tactile", channels="merged"):
        self.p, self.input_mode, self.channels, self.in_channels = p, input_mode, channels, 1

    def predict_proba(self, x, batch_size=32, precision="fp32"):
        return np.full((len(x), 40, 40, 40), self.p, np.float32)


def test_the_ensemble_is_the_mean_of_its_members():
    x = np.zeros((3, 1, 40, 40, 40), np.float32)
    p = Ensemble([Constant(0.2), Constant(0.5), Constant(0.95)]).predict_proba(x)
    assert p.shape == (3, 40, 40, 40) and p.dtype == np.float32
    assert np.allclose(p, 0.55)


def test_members_that_read_different_inputs_are_refused():
    with pytest.raises(InputError, match="same inputs with the same channel layout"):
        Ensemble([Constant(0.5), Constant(0.5, input_mode="depth")])
    with pytest.raises(InputError, match="same inputs"):
        Ensemble([Constant(0.5), Constant(0.5, channels="offsets")])
    with pytest.raises(InputError, match="at least two networks; got 1"):
        Ensemble([Constant(0.5)])


def test_load_ensemble_reads_checkpoints(tmp_path):
    paths = []
    for seed in (0, 1):
        import torch
        torch.manual_seed(seed)
        net = build_model("vtnet", 1, width=0.25)
        net.set_input_spec("depth+tactile", "merged")
        paths.append(save_checkpoint(tmp_path / f"n{seed}.pt", net))
    ens = load_ensemble(paths)
    assert len(ens) == 2 and (ens.input_mode, ens.channels) == ("depth+tactile", "merged")
    x = np.random.default_rng(0).random((2, 1, 40, 40, 40)).astype(np.float32) > 0.9
    x = x.astype(np.float32)
    a, b = (m.predict_proba(x) for m in ens.members)
    assert not np.allclose(a, b)                       # two different networks
    assert np.allclose(ens.predict_proba(x), (a + b) / 2, atol=1e-6)

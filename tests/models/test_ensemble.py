"""Ensembles: the mean of their members, each given its own input; refused when no member's
input serves the others."""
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


class Reader(Constant):
    """A stand-in network that remembers the input it was given."""

    def predict_proba(self, x, batch_size=32, precision="fp32"):
        self.seen = np.array(x)
        return super().predict_proba(x)


def test_a_depth_network_beside_a_touch_network_gets_its_own_input():
    from visuotactile.models.inputs import make_input

    depth = np.zeros((40, 40, 40), bool)
    depth[20, 20, 10] = True
    touch = np.zeros((40, 40, 40), bool)
    touch[20, 20, 30] = True
    off = np.zeros((3, 40, 40, 40), np.float32)
    off[:, 20, 20, 10] = (0.1, -0.2, 0.3)
    both = Reader(0.2, "depth+tactile", "separate+offsets")
    alone = Reader(0.6, "depth", "offsets")
    ens = Ensemble([alone, both])         # the order does not matter: both's input serves
    assert (ens.input_mode, ens.channels, ens.in_channels) == ("depth+tactile",
                                                               "separate+offsets", 5)
    x = make_input(depth, touch, "depth+tactile", "separate+offsets", off)[None]
    assert np.allclose(ens.predict_proba(x), 0.4)
    assert np.array_equal(both.seen, x)
    assert np.array_equal(alone.seen[0], make_input(depth, None, "depth", "offsets", off))
    assert alone.seen[0, 0, 20, 20, 30] == 0           # the depth network never sees touches


def test_members_whose_inputs_serve_no_other_are_refused():
    with pytest.raises(InputError, match="no member's input carries"):
        # a merged channel cannot be split back into depth and touch
        Ensemble([Constant(0.5), Constant(0.5, input_mode="depth")])
    with pytest.raises(InputError, match="no member's input carries"):
        # one lacks the offsets, the other depth and touch apart
        Ensemble([Constant(0.5, channels="separate"), Constant(0.5, channels="offsets")])
    with pytest.raises(InputError, match="no member's input carries"):
        Ensemble([Constant(0.5, input_mode="depth"), Constant(0.5, input_mode="tactile")])
    with pytest.raises(InputError, match="at least two networks; got 1"):
        Ensemble([Constant(0.5)])
    # the offsets layout holds the merged grid: a merged network is served by it
    ens = Ensemble([Constant(0.5), Constant(0.5, channels="offsets")])
    assert ens.channels == "offsets"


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

"""Varley et al. 2017's network, checked against the layer table of docs/architecture.md, section 4."""
import numpy as np
import pytest
import torch

from visuotactile.models import build_model
from visuotactile.models.varley2017 import Varley2017, varley2017_num_parameters


def _table_count(in_ch, f, u):
    # straight from the table: three 4^3 convolutions, dense 64*7^3 -> 5000 -> 40^3
    conv1 = in_ch * 4 ** 3 * f + f
    conv = f * 4 ** 3 * f + f
    dense1 = f * 7 ** 3 * u + u
    dense2 = u * 40 ** 3 + 40 ** 3
    return conv1 + 2 * conv + dense1 + dense2


def test_full_size_parameter_count_matches_the_table():
    # Built on the meta device: the shapes are real, but no 1.7 GB is allocated.
    with torch.device("meta"):
        net = Varley2017(in_channels=1)
    n = net.num_parameters()
    assert n == _table_count(1, 64, 5000) == varley2017_num_parameters(1, 1.0)
    assert abs(n - 430e6) / 430e6 < 0.01  # "about 430 M parameters"
    assert net.hidden.in_features == 21952 and net.hidden.out_features == 5000
    assert net.out.out_features == 64000
    with torch.device("meta"):
        two = Varley2017(in_channels=2)
    assert two.num_parameters() - n == 64 * 4 ** 3


@pytest.mark.parametrize("in_ch", [1, 2])
def test_small_width_shapes_and_count(in_ch):
    net = build_model("varley2017", in_ch, width=0.05)
    f, u = 3, 250  # round(64 * 0.05), round(5000 * 0.05)
    n = net.num_parameters()
    assert n == _table_count(in_ch, f, u) == varley2017_num_parameters(in_ch, 0.05)
    x = torch.zeros(2, in_ch, 40, 40, 40)
    assert net.features(x).shape == (2, f * 7 ** 3)
    assert net(x).shape == (2, 40, 40, 40)


def test_output_unit_i_is_voxel_unravel_index_i():
    net = build_model("varley2017", 1, width=0.02)
    with torch.no_grad():
        net.out.weight.zero_()
        net.out.bias.copy_(torch.arange(64000, dtype=torch.float32))
        y = net(torch.zeros(1, 1, 40, 40, 40))[0]
    for i in (0, 1, 39, 40, 1600, 12345, 63999):
        assert y[np.unravel_index(i, (40, 40, 40))] == i


def test_he_and_glorot_initialisation():
    torch.manual_seed(0)
    net = build_model("varley2017", 1, width=0.5)  # 32 filters, 2500 units
    conv2 = net.features[2]
    fan_in = 32 * 4 ** 3
    assert conv2.weight.std().item() == pytest.approx(np.sqrt(2 / fan_in), rel=0.03)
    assert net.hidden.weight.std().item() == pytest.approx(np.sqrt(2 / (32 * 343)), rel=0.03)
    assert net.out.weight.std().item() == pytest.approx(np.sqrt(2 / (2500 + 64000)), rel=0.03)
    for m in (conv2, net.hidden, net.out):
        assert torch.count_nonzero(m.bias) == 0


@pytest.mark.slow
def test_full_size_forward():
    # 1.7 GB of weights and about 23 GFLOP: run with -m slow
    net = build_model("varley2017", 1)
    with torch.no_grad():
        y = net(torch.zeros(1, 1, 40, 40, 40))
    assert y.shape == (1, 40, 40, 40) and torch.isfinite(y).all()

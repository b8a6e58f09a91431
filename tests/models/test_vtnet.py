"""The project's own network: shapes, budget, global context, the sub-voxel output."""
import numpy as np
import pytest
import torch

from visuotactile.errors import InputError
from visuotactile.models import DEFAULT_ARCH, build_model
from visuotactile.models.vtnet import VTNet, _fold, _shuffle_up


def test_default_architecture_is_vtnet_within_its_parameter_budget():
    assert DEFAULT_ARCH == "vtnet"
    full = build_model("vtnet", 1)
    n = full.num_parameters()
    assert 1e5 < n <= 10e6
    half = build_model("vtnet", 1, width=0.5)
    # convolution weights scale with width squared
    assert 0.2 * n < half.num_parameters() < 0.35 * n


@pytest.mark.parametrize("in_ch", [1, 2])
def test_output_shape(in_ch):
    net = build_model("vtnet", in_ch, width=0.25)
    assert net(torch.zeros(3, in_ch, 40, 40, 40)).shape == (3, 40, 40, 40)
    p = net.predict_proba(np.zeros((2, in_ch, 40, 40, 40), np.float32))
    assert p.shape == (2, 40, 40, 40) and p.dtype == np.float32
    assert 0 < p.min() and p.max() < 1


def test_shuffle_channel_4i_2j_k_is_child_ijk():
    h = torch.arange(8.0).view(1, 8, 1, 1, 1).repeat(1, 1, 2, 2, 2)
    h[:, :, 1, 0, 1] += 100  # the cell (1, 0, 1)
    y = _shuffle_up(h)[0]
    assert y.shape == (4, 4, 4)
    for i in range(2):
        for j in range(2):
            for k in range(2):
                assert y[i, j, k] == 4 * i + 2 * j + k
                assert y[2 + i, j, 2 + k] == 100 + 4 * i + 2 * j + k


def test_fold_is_the_inverse_of_the_sub_voxel_layer():
    x = torch.randn(2, 2, 8, 8, 8)
    f = _fold(x)
    assert f.shape == (2, 16, 4, 4, 4)
    for c in range(2):
        torch.testing.assert_close(_shuffle_up(f[:, 8 * c:8 * c + 8]), x[:, c])


def test_the_input_skip_reaches_only_the_voxel_and_its_neighbours_without_context():
    # With the transformer off and the encoder's path cut at the stem, an observed voxel
    # changes the output through the skip only: its own 2^3 cell and the cells next to it.
    x = torch.zeros(1, 1, 40, 40, 40)
    x2 = x.clone()
    x2[0, 0, 20, 20, 20] = 1
    torch.manual_seed(0)
    net = VTNet(1, width=0.25, layers=0, skip=True).eval()
    with torch.no_grad():
        net.stem[0].weight.zero_()
        d = (net(x2) - net(x)).abs()[0]
    changed = np.argwhere(d.numpy() > 0)
    assert len(changed) and changed.min() >= 16 and changed.max() <= 23
    torch.manual_seed(0)
    plain = VTNet(1, width=0.25, layers=0, skip=False).eval()
    with torch.no_grad():
        plain.stem[0].weight.zero_()
        assert torch.equal(plain(x2), plain(x))


def test_a_touch_far_away_changes_the_completion_only_through_global_context():
    # A voxel at one corner must be able to change the logit at the opposite corner: the
    # attention at 5^3 provides that; the convolutions alone reach only a few cells.
    x = torch.zeros(1, 1, 40, 40, 40)
    x[0, 0, 15:25, 15:25, 12] = 1
    x2 = x.clone()
    x2[0, 0, 1, 1, 1] = 1
    for layers, reaches in ((2, True), (0, False)):
        torch.manual_seed(0)
        net = VTNet(1, width=0.25, layers=layers).eval()
        with torch.no_grad():
            d = (net(x2) - net(x)).abs()[0]
        assert d[1, 1, 1] > 0
        assert (d[36:, 36:, 36:].max() > 1e-6) == reaches


def test_bad_hyper_parameters_are_refused():
    with pytest.raises(InputError, match="hyper-parameters"):
        build_model("vtnet", 1, depth=3)
    with pytest.raises(InputError, match="unknown architecture"):
        build_model("resnet", 1)
    with pytest.raises(InputError, match="no channel layout has 3 input channels"):
        build_model("vtnet", 3)
    assert build_model("vtnet", 4, width=0.25).channels == "offsets"
    net = build_model("vtnet", 1, width=0.25)
    with pytest.raises(InputError, match="shape"):
        net.predict_proba(np.zeros((1, 2, 40, 40, 40), np.float32))


def test_a_zeroed_refinement_block_adds_nothing_and_refine_zero_is_the_old_network():
    torch.manual_seed(0)
    plain = VTNet(4, width=0.25).eval()
    refined = VTNet(4, width=0.25, refine=1).eval()
    new = set(refined.state_dict()) - set(plain.state_dict())
    assert new and all(k.startswith(("refine1.", "refine2.")) for k in new)
    assert set(plain.state_dict()) <= set(refined.state_dict())
    # one 3^3 convolution (no bias) and its batch norm at 10^3 (16 channels at width 0.25)
    # and at 20^3 (8 channels, plus the 8 x 4 folded input channels)
    extra = (16 * 16 * 27 + 2 * 16) + ((8 + 32) * 8 * 27 + 2 * 8)
    assert refined.num_parameters() - plain.num_parameters() == extra
    # the blocks are residual: with their convolutions zeroed they add exactly nothing
    refined.load_state_dict(plain.state_dict(), strict=False)
    with torch.no_grad():
        for block in (*refined.refine1, *refined.refine2):
            block[0].weight.zero_()
        x = torch.rand(2, 4, 40, 40, 40)
        torch.testing.assert_close(refined(x), plain(x))


def test_refinement_widens_what_the_input_skip_reaches_by_one_cell():
    x = torch.zeros(1, 1, 40, 40, 40)
    x2 = x.clone()
    x2[0, 0, 20, 20, 20] = 1
    # voxel 20 lies in cell 10; a 3^3 convolution at 20^3 reaches the cells 9 to 11, two
    # reach 8 to 12 (voxels 16 to 25)
    for refine, (lo, hi) in ((0, (18, 23)), (1, (16, 25))):
        torch.manual_seed(0)
        net = VTNet(1, width=0.25, layers=0, refine=refine).eval()
        with torch.no_grad():
            net.stem[0].weight.zero_()
            d = (net(x2) - net(x)).abs()[0].numpy()
        changed = np.argwhere(d > 0)
        assert changed.min() == lo and changed.max() == hi


@pytest.mark.parametrize("refine", [-1, 1.5])
def test_a_bad_refinement_count_is_refused(refine):
    with pytest.raises(InputError, match="refine must be a whole number"):
        VTNet(1, width=0.25, refine=refine)


def _trained_like(net, seed):
    """Every weight and normalisation statistic away from its initial value, as after
    training (an untrained network's zero-mean statistics would hide a wrong copy)."""
    g = torch.Generator().manual_seed(seed)
    with torch.no_grad():
        for p in net.state_dict().values():
            if p.is_floating_point():
                p.add_(0.05 * torch.randn(p.shape, generator=g))
                if p.ndim == 1 and (p > 0).all():        # running variances stay positive
                    p.abs_()
    return net.eval()


@pytest.mark.parametrize("grown", [{"layers": 3}, {"layers": 4}])
def test_a_grown_network_computes_what_the_smaller_one_did(grown):
    small = _trained_like(VTNet(in_channels=5, width=0.25), seed=1)
    big = VTNet(in_channels=5, width=0.25, **grown)
    done = big.grow_from(small)
    assert done == [f"{k} {small.hparams[k]} -> {v}" for k, v in grown.items()]
    x = (torch.rand(2, 5, 40, 40, 40, generator=torch.Generator().manual_seed(2)) > 0.9).float()
    big.eval()
    with torch.no_grad():
        out_small, out_big = small(x), big(x)
    assert torch.allclose(out_big, out_small, atol=1e-4)
    # ... and the new parts learn: a step of gradient reaches them
    big.train()
    big(x).mean().backward()
    new = [(n, p) for n, p in big.named_parameters()
           if n.startswith("context.layers.") and int(n.split(".")[2]) >= 2
           and ("out_proj" in n or "linear2" in n)]
    assert new and all(p.grad is not None and p.grad.abs().sum() > 0 for _, p in new)


def test_growing_refuses_other_networks_and_shrinking():
    small = VTNet(in_channels=5, width=0.25)
    with pytest.raises(InputError, match="width"):
        VTNet(in_channels=5, width=0.5, layers=4).grow_from(small)
    with pytest.raises(InputError, match="shrink"):
        VTNet(in_channels=5, width=0.25, layers=1).grow_from(small)
    with pytest.raises(InputError, match="input channels"):
        VTNet(in_channels=2, width=0.25, layers=4).grow_from(small)
    with pytest.raises(InputError, match="refine"):      # a refine block cannot grow
        VTNet(in_channels=5, width=0.25, refine=1).grow_from(small)

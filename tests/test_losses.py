"""Training losses: the Lovász hinge is the Lovász extension of 1 - Jaccard (Berman et al.
2018), and the named losses are what ``train --loss`` trains with."""
import numpy as np
import pytest
import torch
import torch.nn.functional as F

from visuotactile.errors import InputError
from visuotactile.losses import LOSSES, check_loss, lovasz_hinge, training_loss


def jaccard_loss(pred, truth):
    return 1.0 - (pred & truth).sum() / (pred | truth).sum()


def test_at_unit_errors_the_hinge_is_one_minus_the_jaccard_of_the_prediction():
    # margins of 2 (error 0) except on a random set M of voxels with logit 0 (error 1): the
    # extension at an indicator vector is the set function, 1 - Jaccard of the prediction
    # that gets exactly M wrong
    rng = np.random.default_rng(0)
    truth = rng.random((4, 300)) < 0.3
    wrong = rng.random((4, 300)) < 0.2
    logits = np.where(truth, 2.0, -2.0)
    logits[wrong] = 0.0
    got = float(lovasz_hinge(torch.tensor(logits), torch.tensor(truth, dtype=torch.float64)))
    want = np.mean([jaccard_loss(t ^ w, t) for t, w in zip(truth, wrong)])
    assert got == pytest.approx(want, rel=1e-12)
    assert 0.1 < want < 0.9  # a real mix of hits and misses


def test_grids_that_clear_every_margin_cost_nothing_and_pass_no_gradient():
    t = torch.zeros(2, 5, 5, 5)
    t[:, 1:4, 1:4, 1:4] = 1
    x = ((2 * t - 1) * 1.5).requires_grad_(True)
    loss = lovasz_hinge(x, t)
    loss.backward()
    assert loss.item() == 0.0 and x.grad.abs().max().item() == 0.0


def test_the_gradient_falls_only_on_voxels_inside_the_margin():
    t = torch.zeros(1, 40, 40, 40)
    t[0, 10:30, 10:30, 10:25] = 1
    x = (2 * t - 1) * 4.0
    x[0, 10:30, 10:30, 24] = 0.3   # the back layer barely full
    x[0, 10:30, 10:30, 25] = -0.2  # and the layer behind it barely empty
    x.requires_grad_(True)
    lovasz_hinge(x, t).backward()
    touched = x.grad[0].abs() > 0
    assert touched[10:30, 10:30, 24:26].all() and touched.sum() == 2 * 20 * 20
    # pushing a full voxel's logit up, an empty one's down, lowers the loss
    assert (x.grad[0, 10:30, 10:30, 24] < 0).all() and (x.grad[0, 10:30, 10:30, 25] > 0).all()


def test_named_losses():
    x, t = torch.randn(3, 4, 4, 4), (torch.rand(3, 4, 4, 4) < 0.4).float()
    bce = F.binary_cross_entropy_with_logits(x, t)
    assert LOSSES == ("bce", "bce+lovasz")
    assert torch.equal(training_loss("bce", x, t), bce)
    assert float(training_loss("bce+lovasz", x, t)) == pytest.approx(
        float(bce + lovasz_hinge(x, t)))
    with pytest.raises(InputError, match="unknown loss 'dice'; expected one of bce, bce\\+lovasz"):
        check_loss("dice")
    with pytest.raises(InputError, match="same"):
        lovasz_hinge(x, t[:, :2])

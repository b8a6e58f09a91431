"""Training losses of the completion networks, chosen by name.

``"bce"`` is the paper's: voxel-wise binary cross-entropy on the 40^3 logits.

``"bce+lovasz"`` adds the Lovász hinge of Berman, Rannen Triki and Blaschko, "The
Lovász-Softmax loss: a tractable surrogate for the optimization of the
intersection-over-union measure in neural networks" (CVPR 2018).  The score the
project is judged by is the per-view Jaccard at 0.5, and cross-entropy weighs every voxel
alike; the Lovász hinge is the tight convex extension of ``1 - Jaccard`` to real-valued
margins, so its gradient falls on the voxels whose sign decides the score, which for
these grids are the last voxel or two of a column on the occluded back.  Cross-entropy is
kept beside it (the authors' advice) so the probabilities stay calibrated for the
surface extraction.

Written here rather than taken from a library: the authors' reference code is not on the
package index, and the binary case is a sort and a cumulative sum.
"""
from __future__ import annotations

import torch
import torch.nn.functional as F

from .errors import InputError

__all__ = ["LOSSES", "check_loss", "lovasz_hinge", "training_loss"]

#: loss names accepted by :func:`training_loss` (module docstring)
LOSSES = ("bce", "bce+lovasz")


def check_loss(name: str) -> str:
    """Return ``name`` if it is one of :data:`LOSSES`, else raise InputError."""
    if name not in LOSSES:
        raise InputError(f"unknown loss {name!r}; expected one of {', '.join(LOSSES)}")
    return name


def lovasz_hinge(logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """Mean over the batch of each grid's Lovász hinge (Berman et al. 2018, eq. 10-12).

    Parameters
    ----------
    logits : torch.Tensor
        ``[B, ...]`` real-valued scores; a voxel is predicted full where its logit is > 0.
    target : torch.Tensor
        ``[B, ...]`` the truth, 0 or 1, the same shape.

    Returns
    -------
    torch.Tensor
        A scalar.  For each grid: the hinge errors ``1 - logit * sign`` sorted in
        decreasing order, dotted with the increments of the Jaccard loss of the sorted
        truth; that is the Lovász extension of ``1 - Jaccard`` at the clamped errors.
        A grid with no full voxel costs its largest hinge error.

    Examples
    --------
    >>> import torch
    >>> t = torch.tensor([[1.0, 1.0, 0.0, 0.0]])
    >>> float(lovasz_hinge(torch.tensor([[5.0, 5.0, -5.0, -5.0]]), t))  # margins >= 1: no loss
    0.0
    >>> float(lovasz_hinge(torch.zeros(1, 4), t))  # every margin 1: the extension at 1 is 1
    1.0
    """
    if logits.shape != target.shape or logits.dim() < 2:
        raise InputError(f"logits {tuple(logits.shape)} and target {tuple(target.shape)} must "
                         "have the same [batch, ...] shape")
    logits, target = logits.flatten(1), target.flatten(1).to(logits.dtype)
    errors = 1.0 - logits * (2.0 * target - 1.0)
    # Only the voxels with a positive error add to the sum, and they sort first, so only
    # they are sorted: in a trained network most voxels clear the margin, and a partial
    # sort of the few that do not is much cheaper than sorting all 64,000 of each grid.
    k = int((errors > 0).sum(1).max())
    if k == 0:
        return (errors * 0.0).sum()  # every margin met: zero, still on the graph
    errors, order = torch.topk(errors, k, dim=1, sorted=True)
    truth = torch.gather(target, 1, order)
    # Jaccard loss of the first j voxels of the sorted order predicted wrongly, j = 1..k;
    # its increments weigh each sorted error (the gradient of the extension); they depend
    # on the truth alone, so no gradient flows through them
    total = target.sum(1, keepdim=True)
    intersection = total - truth.cumsum(1)
    union = total + (1.0 - truth).cumsum(1)
    jaccard = 1.0 - intersection / union
    weights = torch.cat([jaccard[:, :1], jaccard[:, 1:] - jaccard[:, :-1]], dim=1)
    return (F.relu(errors) * weights).sum(1).mean()


def training_loss(name: str, logits: torch.Tensor, target: torch.Tensor) -> torch.Tensor:
    """The loss ``name`` of :data:`LOSSES` on a batch of logits and their truth.

    Parameters
    ----------
    name : {"bce", "bce+lovasz"}
    logits, target : torch.Tensor
        ``[B, 40, 40, 40]``, float32.

    Returns
    -------
    torch.Tensor
        A scalar to minimise.
    """
    bce = F.binary_cross_entropy_with_logits(logits, target)
    if check_loss(name) == "bce":
        return bce
    return bce + lovasz_hinge(logits, target)

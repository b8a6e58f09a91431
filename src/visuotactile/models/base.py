"""What every completion network shares: the 40^3 logits contract and ``predict_proba``.

A completion network maps an input of shape ``[B, C, 40, 40, 40]`` (built by
:func:`visuotactile.models.inputs.make_input`) to voxel-wise occupancy *logits* of shape
``[B, 40, 40, 40]`` indexed ``[x, y, z]``. The sigmoid is left to the loss
(``BCEWithLogitsLoss``, numerically safer than a sigmoid followed by a log) and to
:meth:`CompletionNet.predict_proba`, the one call the completion pipeline makes.
"""
from __future__ import annotations

import numpy as np
import torch
from torch import nn

from ..errors import InputError
from ..grid import GRID_DIM
from .inputs import check_input_spec, in_channels, layout_of
from .precision import autocast, check_precision

__all__ = ["CompletionNet"]


class CompletionNet(nn.Module):
    """Base class of the architectures in :data:`visuotactile.models.ARCHITECTURES`.

    Subclasses set ``arch`` (their registry name), fill ``self.hparams`` with the keyword
    arguments that rebuild them, and implement ``forward(x) -> logits``.

    Attributes
    ----------
    in_channels : int
        Input channels (1 merged, 2 separate, 4 offsets;
        :data:`~visuotactile.models.inputs.CHANNEL_COUNTS`).
    input_mode : str
        The sensors the network was trained on (``"depth"``, ``"tactile"``,
        ``"depth+tactile"``); set by the trainer and by
        :func:`visuotactile.models.checkpoint.load_model`.
    channels : str
        ``"merged"``, ``"separate"`` or ``"offsets"``; likewise.
    hparams : dict
        Keyword arguments (besides ``in_channels``) that rebuild the architecture.
    """

    arch: str = ""
    #: training steps the trainer runs when none are asked for
    default_steps: int = 10_000
    #: Adam's learning rate when none is asked for (the paper's)
    default_lr: float = 1e-4
    #: hyper-parameters added after checkpoints were first written -> the value that
    #: rebuilds those older networks (see :func:`.registry.rebuild_model`)
    added_hparams: dict = {}

    def __init__(self, in_channels: int = 1):
        super().__init__()
        self.channels = layout_of(in_channels)   # refuses a count no layout has
        self.in_channels = int(in_channels)
        self.hparams: dict = {}
        self.input_mode = "depth+tactile"

    def set_input_spec(self, input_mode: str, channels: str) -> None:
        """Record which sensors and channel layout the network reads."""
        check_input_spec(input_mode, channels)
        want = in_channels(channels)
        if want != self.in_channels:
            raise InputError(f"channel layout {channels!r} needs {want} input channel(s); "
                             f"this {self.arch} network has {self.in_channels}")
        self.input_mode, self.channels = input_mode, channels

    def init_output_prior(self, occupancy: torch.Tensor) -> None:
        """Adapt the initial output to the training data's mean occupancy per voxel.

        Parameters
        ----------
        occupancy : (40, 40, 40) float tensor
            Fraction of training grids in which each voxel is occupied.

        The trainer calls it once, before the first step of a fresh run. The default does
        nothing: an architecture with a published initialisation keeps it.
        """

    #: hyper-parameters whose larger values :meth:`grow_from` can start from a smaller
    #: network's weights (empty: this architecture cannot be grown)
    growable_hparams: tuple = ()

    def grow_from(self, smaller: "CompletionNet") -> list:
        """Start this network from a trained smaller one of the same architecture.

        Every weight the two share is copied; the parts only this network has start as
        identities, so that it computes exactly what ``smaller`` does until training moves
        them (function-preserving growth: Chen, Goodfellow and Shlens 2016, "Net2Net:
        accelerating learning via knowledge transfer").

        Parameters
        ----------
        smaller : CompletionNet
            Trained weights whose hyper-parameters differ from this network's only in
            :attr:`growable_hparams`, each no larger than this network's.

        Returns
        -------
        list of str
            The hyper-parameters that grew, as ``"name a -> b"``.
        """
        raise InputError(f"a {self.arch} network cannot be grown from smaller weights; "
                         "give the same hyper-parameters as the weights")

    def num_parameters(self) -> int:
        """Number of trainable parameters."""
        return sum(p.numel() for p in self.parameters() if p.requires_grad)

    @torch.no_grad()
    def predict_proba(self, x: np.ndarray, batch_size: int = 32,
                      precision: str = "fp32") -> np.ndarray:
        """Occupancy probabilities of a batch of inputs.

        Parameters
        ----------
        x : (B, C, 40, 40, 40) float32
            Inputs made by :func:`~visuotactile.models.inputs.make_input` (stacked).
        batch_size : int
            Grids per forward pass, to bound memory.
        precision : {"fp32", "bf16"}
            ``"bf16"`` runs the network in bfloat16 (:mod:`.precision`): several times
            faster on a CPU with AVX512-BF16 or AMX, its 0.5 decisions nearly all the same.

        Returns
        -------
        (B, 40, 40, 40) float32
            Per-voxel probability of being occupied, indexed ``[x, y, z]``.
        """
        arr = np.asarray(x, dtype=np.float32)
        want = (self.in_channels,) + (GRID_DIM,) * 3
        if arr.ndim != 5 or arr.shape[1:] != want:
            raise InputError(f"network input must have shape (B, {', '.join(map(str, want))}); "
                             f"got {arr.shape}")
        device = next(self.parameters()).device
        check_precision(precision, device)
        was_training = self.training
        self.eval()
        try:
            out = []
            for i in range(0, len(arr), batch_size):
                with autocast(precision, device):
                    logits = self(torch.from_numpy(arr[i:i + batch_size]).to(device))
                out.append(torch.sigmoid(logits.float()).cpu())
        finally:
            self.train(was_training)
        if not out:
            return np.zeros((0,) + (GRID_DIM,) * 3, dtype=np.float32)
        return torch.cat(out).numpy().astype(np.float32, copy=False)

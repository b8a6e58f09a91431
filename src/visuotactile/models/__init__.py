"""Completion networks, their registry, their inputs and their checkpoints.

- ``varley2017``: the network of Varley et al. 2017 that Watkins-Valls et al. 2019 used.
- ``vtnet`` (the default): the project's own, built to train and run fast on a CPU.
- :class:`Ensemble`: several trained networks averaged, used wherever one network is.

Examples
--------
>>> from visuotactile.models import build_model
>>> net = build_model("vtnet", in_channels=1, width=0.5)
>>> net.arch, net.in_channels
('vtnet', 1)
"""
from .base import CompletionNet
from .checkpoint import load_checkpoint, load_model, model_from_checkpoint, save_checkpoint
from .ensemble import Ensemble, load_ensemble
from .inputs import CHANNEL_LAYOUTS, INPUT_MODES, in_channels, make_input
from .registry import ARCHITECTURES, DEFAULT_ARCH, build_model

__all__ = ["ARCHITECTURES", "DEFAULT_ARCH", "CompletionNet", "build_model", "make_input",
           "in_channels", "INPUT_MODES", "CHANNEL_LAYOUTS", "save_checkpoint",
           "load_checkpoint", "load_model", "model_from_checkpoint", "Ensemble",
           "load_ensemble"]

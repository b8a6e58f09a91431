"""The registry of completion architectures.

Every architecture is one module holding one :class:`~.base.CompletionNet` subclass; adding
one means writing that module and naming its class in :data:`ARCHITECTURES`.
"""
from __future__ import annotations

import inspect

from ..errors import InputError
from .base import CompletionNet
from .varley2017 import Varley2017
from .vtnet import VTNet

__all__ = ["ARCHITECTURES", "DEFAULT_ARCH", "build_model", "rebuild_model"]

#: registry name -> architecture class
ARCHITECTURES = {cls.arch: cls for cls in (Varley2017, VTNet)}
#: the architecture ``visuotactile train`` uses when ``--arch`` is not given
DEFAULT_ARCH = VTNet.arch


def build_model(arch: str = DEFAULT_ARCH, in_channels: int = 1, **hparams) -> CompletionNet:
    """A freshly initialised network.

    Parameters
    ----------
    arch : str
        A key of :data:`ARCHITECTURES`.
    in_channels : int
        1 (merged occupancy), 2 (depth and touch channels) or 4 (merged occupancy and
        the depth points' sub-voxel offsets); see :mod:`visuotactile.models.inputs`.
    **hparams
        The architecture's keyword arguments (e.g. ``width``).

    Returns
    -------
    CompletionNet

    Raises
    ------
    InputError
        For an unknown architecture or hyper-parameter.
    """
    if arch not in ARCHITECTURES:
        raise InputError(f"unknown architecture {arch!r}; expected one of "
                         f"{', '.join(sorted(ARCHITECTURES))}")
    cls = ARCHITECTURES[arch]
    try:
        inspect.signature(cls).bind(in_channels=in_channels, **hparams)
    except TypeError as exc:
        known = [p for p in inspect.signature(cls).parameters if p != "in_channels"]
        raise InputError(f"bad hyper-parameters {hparams} for {arch} ({exc}); it takes "
                         f"{', '.join(known)}") from None
    return cls(in_channels=in_channels, **hparams)


def rebuild_model(arch: str, in_channels: int, hparams: dict) -> CompletionNet:
    """The network a checkpoint's ``arch`` and ``hparams`` describe.

    A hyper-parameter added to an architecture after some checkpoints were written is
    missing from theirs; the architecture's ``added_hparams`` gives the value that rebuilds
    those networks as they were, so old checkpoints keep loading.
    """
    cls = ARCHITECTURES.get(arch)
    old = getattr(cls, "added_hparams", {}) if cls is not None else {}
    return build_model(arch, in_channels, **{**old, **hparams})

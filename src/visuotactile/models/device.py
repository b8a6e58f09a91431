"""Which device a network runs on: ``"auto"`` (a CUDA GPU if there is one), ``"cpu"`` or ``"cuda"``.

The networks here are small enough (about 1 M parameters, one 40^3 grid a view) to run on a
CPU, which is what the project's benchmarks measure; on a machine with a CUDA GPU,
``"auto"`` runs them there. Asking for CUDA where there is none is a user error with a
one-line message, not a ``RuntimeError`` from deep inside torch at the first forward pass.

Examples
--------
>>> from visuotactile.models.device import resolve_device
>>> resolve_device("cpu")
device(type='cpu')
"""
from __future__ import annotations

import torch

from ..errors import InputError

__all__ = ["DEVICES", "resolve_device"]

#: the device names the completion pipeline and the service accept (and torch's own, e.g.
#: ``"cuda:1"``)
DEVICES = ("auto", "cpu", "cuda")


def resolve_device(device="auto") -> torch.device:
    """The torch device ``device`` names, checked.

    Parameters
    ----------
    device : {"auto", "cpu", "cuda"}, str or torch.device
        ``"auto"`` (or None) picks ``cuda`` when :func:`torch.cuda.is_available`, else
        ``cpu``; torch's own names (``"cuda:1"``) are accepted too.

    Returns
    -------
    torch.device

    Raises
    ------
    InputError
        An unknown name, or a CUDA device where torch sees none (or not that many).
    """
    if device is None or (isinstance(device, str) and device == "auto"):
        return torch.device("cuda" if torch.cuda.is_available() else "cpu")
    try:
        dev = torch.device(device)
    except (RuntimeError, TypeError):
        raise InputError(f"unknown device {device!r}; expected one of {', '.join(DEVICES)} "
                         "(or a torch device such as cuda:1)") from None
    if dev.type == "cuda":
        if not torch.cuda.is_available():
            raise InputError(f"device {device!r} asked for, but torch sees no CUDA device "
                             "(torch.cuda.is_available() is false); use device 'cpu' or 'auto'")
        if dev.index is not None and dev.index >= torch.cuda.device_count():
            raise InputError(f"device {device!r} asked for, but torch sees "
                             f"{torch.cuda.device_count()} CUDA device(s)")
    elif dev.type != "cpu":
        raise InputError(f"device {device!r} is not supported; expected one of "
                         f"{', '.join(DEVICES)}")
    return dev

"""Numeric precision of a network's arithmetic: float32, or bfloat16 mixed precision.

``"bf16"`` runs the convolutions and matrix products in bfloat16 under
:func:`torch.autocast` while the weights, the optimizer state and the loss stay float32
(Micikevicius et al. 2018, "Mixed precision training"; bfloat16 keeps float32's exponent
range, so no loss scaling is needed: Kalamkar et al. 2019, "A study of BFLOAT16 for deep
learning training"). On a CPU with AVX512-BF16 or AMX (Intel Sapphire Rapids and later,
AMD Zen 4 and later) oneDNN's bfloat16 3D convolutions are several times faster than its
float32 ones; there the activations are also kept channels-last
(``torch.channels_last_3d``), the layout those kernels read without reordering.

Measured on this project's 2-core machine (a Xeon with AMX; ``benchmarks/bench_models.py``,
``docs/results/benchmarks/bench_models.txt``): ``vtnet`` at width 1 trains at 107 grids a second
instead of 46 and runs one grid's forward pass in 4.9 ms instead of 26; at width 2, 37
instead of 12. On the geometric shapes a width-0.5 network trained for 1000 steps in either
precision scored the same holdout-mesh Jaccard to 0.0004 at every evaluation, and 0.9351
both over all 1020 holdout-mesh views. Checkpoints hold float32 weights whichever precision
trained them.

Examples
--------
>>> import torch
>>> from visuotactile.models.precision import autocast, check_precision
>>> check_precision("fp32", torch.device("cpu"))
'fp32'
>>> with autocast("fp32", torch.device("cpu")):
...     (torch.ones(2, 2) @ torch.ones(2, 2)).dtype
torch.float32
"""
from __future__ import annotations

import inspect
from functools import partial

import torch

from ..errors import InputError

__all__ = ["PRECISIONS", "bf16_supported", "check_precision", "autocast", "memory_format",
           "predictor"]

#: the precisions a network can be trained or run in
PRECISIONS = ("fp32", "bf16")


def bf16_supported(device: torch.device) -> bool:
    """Whether ``device`` has fast bfloat16 arithmetic (AVX512-BF16/AMX on CPU, Ampere+ GPU)."""
    if device.type == "cuda":
        return torch.cuda.is_available() and torch.cuda.is_bf16_supported()
    if device.type == "cpu":
        # oneDNN's own check of the CPU's instruction set; without those instructions
        # bfloat16 is emulated and slower than float32
        return bool(torch.backends.mkldnn.is_available()
                    and torch.ops.mkldnn._is_mkldnn_bf16_supported())
    return False


def check_precision(precision: str, device: torch.device) -> str:
    """Return ``precision`` if ``device`` can run it, else raise :class:`InputError`.

    Parameters
    ----------
    precision : {"fp32", "bf16"}
    device : torch.device

    Returns
    -------
    str
        ``precision``, unchanged.
    """
    if precision not in PRECISIONS:
        raise InputError(f"unknown precision {precision!r}; expected one of "
                         f"{', '.join(PRECISIONS)}")
    if precision == "bf16" and not bf16_supported(device):
        raise InputError(f"precision 'bf16' needs a device with fast bfloat16 arithmetic "
                         f"(a CPU with AVX512-BF16 or AMX, or an Ampere or newer GPU); "
                         f"{device} has none: use --precision fp32")
    return precision


def autocast(precision: str, device: torch.device):
    """The :func:`torch.autocast` context of ``precision`` on ``device`` (a no-op for fp32)."""
    return torch.autocast(device.type, dtype=torch.bfloat16, enabled=precision == "bf16")


def memory_format(precision: str, device: torch.device) -> torch.memory_format:
    """The activation layout to run in: channels-last for bfloat16 on a CPU (module docstring).

    Measured: 10 % off ``vtnet``'s bfloat16 training step on 2 cores (0.38 s against
    0.42 s for a batch of 32 at width 1). Float32 keeps the default layout it was timed in.
    """
    if precision == "bf16" and device.type == "cpu":
        return torch.channels_last_3d
    return torch.contiguous_format


def predictor(net, precision: str = "fp32", batch_size=None):
    """``net.predict_proba`` as a function of the input alone, in ``precision``.

    Duck-typed networks (stand-ins, wrappers) need only take the input: they are called
    without the keywords their ``predict_proba`` lacks, and refused when asked for a
    precision they cannot run in.

    Parameters
    ----------
    net : object with ``predict_proba``
    precision : {"fp32", "bf16"}
    batch_size : int, optional
        Passed on where ``predict_proba`` takes it.

    Returns
    -------
    callable
        ``x -> probabilities``.

    Raises
    ------
    InputError
        For a precision other than fp32 and a ``predict_proba`` without that argument.
    """
    params = inspect.signature(net.predict_proba).parameters
    kwargs = {}
    if precision != "fp32":
        if "precision" not in params:
            raise InputError(f"precision {precision!r} needs a CompletionNet; this "
                             f"{type(net).__name__} runs in float32 only")
        kwargs["precision"] = precision
    if batch_size is not None and "batch_size" in params:
        kwargs["batch_size"] = batch_size
    return partial(net.predict_proba, **kwargs)

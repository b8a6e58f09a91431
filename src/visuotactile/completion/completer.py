"""A completion method made ready once and used many times: :class:`Completer`.

:func:`visuotactile.completion.complete` looks its network up on every call (cached per
process, on the default device). A long-lived caller -- the completion service, a robot's
perception loop -- wants the network loaded once on a chosen device, in a chosen precision,
and several views completed with one forward pass: a CNN's forward pass on a batch of B
grids costs less than B passes (its convolutions use the cores better), while everything
else about a view (checking the clouds, voxelising, the surface) is per view anyway.

>>> from visuotactile.completion.completer import Completer     # doctest: +SKIP
>>> completer = Completer("cnn", device="auto")                  # doctest: +SKIP
>>> one = completer.complete(depth, touches)                     # doctest: +SKIP
>>> many = completer.complete_batch([(depth, touches), (depth2, None)])   # doctest: +SKIP

The network methods (``cnn``, ``depth-cnn``) are batched; the others (``partial``,
``convex-hull``, ``gpis``) have no network to share, and are :func:`complete` one view at a
time.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
import torch

from ..errors import InputError
from ..models.checkpoint import load_model
from ..models.device import resolve_device
from ..models.precision import PRECISIONS, check_precision, predictor
from .base import METHODS, Completion, check_method, complete, observe
from .cnn import USES_TOUCH, run_batch

__all__ = ["Completer"]

#: options a Completer fixes when it is made, so that no call can ask for another network
_FIXED = ("model", "precision")


class Completer:
    """One completion method with its network loaded, for many views.

    Parameters
    ----------
    model : str, Path or network
        A method name (``"cnn"``, ``"depth-cnn"``, ``"partial"``, ``"convex-hull"``,
        ``"gpis"``; a network method loads its shipped weights), a checkpoint path, or a
        network object (anything with ``predict_proba``, used where it is: ``device``
        applies to names and paths).
    method : str, optional
        With a checkpoint or network: the method it serves (default ``"depth-cnn"`` for a
        network that reads depth alone, else ``"cnn"``).
    device : {"auto", "cpu", "cuda"}
        Where the network runs (:func:`visuotactile.models.device.resolve_device`).
    precision : {"fp32", "bf16"}
        The network's arithmetic (:mod:`visuotactile.models.precision`).

    Attributes
    ----------
    method : str
    network : object or None
        The loaded network (None for methods without one).
    device : torch.device or None

    Raises
    ------
    InputError
        An unknown method, a checkpoint that does not load, a device that is not there
        (``"cuda"`` without CUDA), or a precision the device cannot run.
    """

    def __init__(self, model="cnn", *, method: str | None = None, device="auto",
                 precision: str = "fp32"):
        self.device = resolve_device(device)
        if precision not in PRECISIONS:
            raise InputError(f"unknown precision {precision!r}; expected one of "
                             f"{', '.join(PRECISIONS)}")
        self.precision = precision
        self.network = None
        if isinstance(model, str) and model in METHODS:
            if method is not None and method != model:
                raise InputError(f"model {model!r} is a method; method={method!r} contradicts it")
            self.method = model
            if model in USES_TOUCH:
                self.network = load_model(model, device=self.device)
        elif hasattr(model, "predict_proba") or isinstance(model, (str, Path)):
            if hasattr(model, "predict_proba"):
                self.network = model
            else:
                self.network = load_model(model, device=self.device)
            default = "depth-cnn" if getattr(self.network, "input_mode", "") == "depth" else "cnn"
            self.method = default if method is None else method
            if self.method not in USES_TOUCH:
                raise InputError(f"a network serves the network methods "
                                 f"({', '.join(USES_TOUCH)}); got method {self.method!r}")
        else:
            raise InputError(f"model must be a method name ({', '.join(sorted(METHODS))}), a "
                             f"checkpoint path or a network; got {type(model).__name__}")
        if self.network is None:
            if precision != "fp32":
                raise InputError(f"precision applies to the network methods "
                                 f"({', '.join(USES_TOUCH)}); method {self.method!r} has none")
        else:
            # refused now rather than at the first view: bf16 where the device cannot run
            # it, or for a stand-in network that runs in float32 only
            predictor(self.network, precision)
            if isinstance(self.network, torch.nn.Module):
                check_precision(precision, next(self.network.parameters()).device)

    def __repr__(self) -> str:
        return (f"Completer(method={self.method!r}, device={str(self.device)!r}, "
                f"precision={self.precision!r})")

    def _options(self, options: dict) -> dict:
        fixed = sorted(set(options) & set(_FIXED))
        if fixed:
            raise InputError(f"a Completer's {' and '.join(fixed)} are set when it is made; "
                             "make another Completer for another")
        if self.network is None:
            return dict(options)
        return {**options, "model": self.network, "precision": self.precision}

    def complete(self, depth, tactile=None, camera_pose=None, **options) -> Completion:
        """Complete one view: :func:`visuotactile.completion.complete` with this network.

        Parameters
        ----------
        depth, tactile, camera_pose, **options
            As for :func:`~visuotactile.completion.complete` (``symmetric``, ``surface``,
            ...; not ``model`` nor ``precision``, which the Completer fixes).

        Returns
        -------
        Completion
        """
        return complete(depth, tactile, method=self.method, camera_pose=camera_pose,
                        **self._options(options))

    def complete_batch(self, items, camera_pose=None, return_errors: bool = False,
                       **options) -> list:
        """Complete several views; a network method runs its network once on all of them.

        The inputs are stacked into one ``[B, C, 40, 40, 40]`` batch; each result equals
        :meth:`complete` of its view alone to float tolerance. Each view's ``network`` time
        is the whole batch's forward pass, which it waited for.

        Parameters
        ----------
        items : sequence of (depth, tactile)
            The views; ``tactile`` may be None.
        camera_pose : (4, 4) float, optional
            One camera pose for every view (see :func:`~visuotactile.completion.complete`).
        return_errors : bool
            Put the :class:`InputError` of a view with bad clouds in its place in the list
            instead of raising it (as :func:`asyncio.gather`'s ``return_exceptions``), so
            that one bad view does not fail the others.
        **options
            As for :meth:`complete`, the same for every view.

        Returns
        -------
        list of Completion (or InputError where ``return_errors``)
            In the order of ``items``.

        Raises
        ------
        InputError
            Bad options (always), or a view's bad clouds unless ``return_errors``.
        """
        options = self._options(options)
        check_method(self.method, options)
        views = []
        for i, item in enumerate(items):
            if isinstance(item, np.ndarray) or not hasattr(item, "__len__") or len(item) != 2:
                raise InputError(f"item {i} of the batch must be a (depth, tactile) pair; "
                                 f"got {type(item).__name__}")
            views.append(item)
        out: list = [None] * len(views)
        if self.network is None:
            for i, (depth, tactile) in enumerate(views):
                out[i] = self._one(lambda d=depth, t=tactile: complete(
                    d, t, method=self.method, camera_pose=camera_pose, **options),
                    return_errors)
            return out
        observed = {}
        for i, (depth, tactile) in enumerate(views):
            obs = self._one(lambda d=depth, t=tactile: observe(d, t, camera_pose), return_errors)
            if isinstance(obs, InputError):
                out[i] = obs
            else:
                observed[i] = obs
        try:
            results = run_batch([(o.depth, o.tactile, o.grid, o.stopwatch)
                                 for o in observed.values()], use_touch=USES_TOUCH[self.method],
                                **options)
        except InputError as exc:
            if not return_errors:
                raise
            results = [exc] * len(observed)
        for (i, obs), result in zip(observed.items(), results):
            out[i] = result if isinstance(result, InputError) else obs.finish(result, self.method)
        return out

    @staticmethod
    def _one(call, return_errors: bool):
        try:
            return call()
        except InputError as exc:
            if not return_errors:
                raise
            return exc

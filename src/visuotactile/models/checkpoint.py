"""Model checkpoints: weights plus everything needed to use them correctly.

A checkpoint is a ``torch.save`` file of plain types and tensors (so it loads with
``weights_only=True``, which never runs code from the file) holding:

- ``arch``, ``hparams``, ``in_channels``: rebuild the network (:func:`.registry.build_model`);
- ``input_mode``, ``channels``: which sensors, and how laid out, the network reads
  (:mod:`.inputs`);
- ``grid``: the voxel-grid convention it was trained on (docs/architecture.md, section 2); a network
  trained on another convention would silently misread its input, so loading refuses it;
- ``version``: the package version that wrote it; ``meta``: training step, metrics, the
  training configuration;
- ``state_dict`` (float32, or float16 to halve shipped files; loaded back as float32);
- ``training``, only in the trainer's resume file: optimizer and RNG states.

The shipped weights are found by name: ``cnn`` (depth + touch, the paper's method) and
``depth-cnn`` (depth alone) in ``models/weights/``.
"""
from __future__ import annotations

import os
import pickle
import tempfile
from pathlib import Path

import torch

from .. import __version__
from ..errors import InputError
from ..grid import ANCHOR, FILL_FRACTION, GRID_DIM
from .base import CompletionNet
from .device import resolve_device
from .registry import ARCHITECTURES, rebuild_model

__all__ = ["model_split_lookup", "FORMAT", "FORMAT_VERSION", "GRID_CONVENTION", "WEIGHTS_DIR", "SHIPPED",
           "save_checkpoint", "load_checkpoint", "model_from_checkpoint", "load_model",
           "shipped_weights"]

FORMAT = "visuotactile-model"
FORMAT_VERSION = 1
#: the grid convention every network here is trained on
GRID_CONVENTION = {"dim": GRID_DIM, "anchor": list(ANCHOR), "fill": FILL_FRACTION}
WEIGHTS_DIR = Path(__file__).resolve().parent / "weights"
#: shipped model name -> (input mode it reads, file in WEIGHTS_DIR)
SHIPPED = {"cnn": ("depth+tactile", "cnn.pt"), "depth-cnn": ("depth", "depth-cnn.pt")}


def _atomic_torch_save(obj, path: Path) -> None:
    # Write beside the target and rename: an interrupted save never leaves a torn file.
    path.parent.mkdir(parents=True, exist_ok=True)
    fd, tmp = tempfile.mkstemp(prefix=f".{path.name}.", suffix=".tmp", dir=path.parent)
    try:
        with os.fdopen(fd, "wb") as fh:
            torch.save(obj, fh)
        # mkstemp makes the file private (0600); give it the permissions a plain open would
        umask = os.umask(0)
        os.umask(umask)
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def save_checkpoint(path, model: CompletionNet, meta: dict | None = None, half: bool = False,
                    training: dict | None = None) -> Path:
    """Write a network and its description to ``path``, atomically.

    Parameters
    ----------
    path : str or Path
    model : CompletionNet
        Its ``arch``, ``hparams``, ``in_channels``, ``input_mode`` and ``channels`` are
        recorded.
    meta : dict, optional
        Plain data to keep with it: training step, metrics, configuration.
    half : bool
        Store floating-point weights as float16 (half the size; they load as float32).
    training : dict, optional
        Resume state (optimizer, RNG); the trainer's own file uses it.

    Returns
    -------
    Path
    """
    path = Path(path)
    state = {k: v.detach().cpu() for k, v in model.state_dict().items()}
    if half:
        state = {k: v.half() if v.is_floating_point() else v for k, v in state.items()}
    record = {
        "format": FORMAT, "format_version": FORMAT_VERSION,
        "arch": model.arch, "hparams": dict(model.hparams), "in_channels": model.in_channels,
        "input_mode": model.input_mode, "channels": model.channels,
        "grid": dict(GRID_CONVENTION), "version": __version__,
        "dtype": "float16" if half else "float32",
        "meta": dict(meta or {}), "state_dict": state,
    }
    if training is not None:
        record["training"] = training
    _atomic_torch_save(record, path)
    return path


def load_checkpoint(path) -> dict:
    """Read and check a checkpoint file written by :func:`save_checkpoint`.

    Returns
    -------
    dict
        The record (see the module docstring), tensors on the CPU.

    Raises
    ------
    InputError
        If the file is missing, unreadable, or not a visuotactile checkpoint of a format this
        version reads.
    """
    path = Path(path)
    if not path.is_file():
        raise InputError(f"model file {path} does not exist; expected a checkpoint written by "
                         "'visuotactile train'")
    try:
        record = torch.load(path, map_location="cpu", weights_only=True)
    except (pickle.UnpicklingError, RuntimeError, EOFError, OSError, ValueError) as exc:
        raise InputError(f"{path} is not a readable model checkpoint ({type(exc).__name__}: "
                         f"{str(exc).splitlines()[0] if str(exc) else ''})") from None
    if not isinstance(record, dict) or record.get("format") != FORMAT:
        raise InputError(f"{path} is not a visuotactile model checkpoint (a bare state_dict or "
                         "another program's file?); train one with 'visuotactile train'")
    if record.get("format_version") != FORMAT_VERSION:
        raise InputError(f"{path} has checkpoint format {record.get('format_version')}; "
                         f"visuotactile {__version__} reads format {FORMAT_VERSION}")
    return record


def model_from_checkpoint(record: dict, device="cpu", source: str = "checkpoint") -> CompletionNet:
    """Rebuild the network a checkpoint record describes and load its weights.

    Parameters
    ----------
    record : dict
        From :func:`load_checkpoint`.
    device : str or torch.device
    source : str
        How to name the checkpoint in error messages (its path).

    Returns
    -------
    CompletionNet
        In eval mode, float32, on ``device``, with ``input_mode``, ``channels`` and
        ``checkpoint_meta`` set.

    Raises
    ------
    InputError
        If the grid convention differs from this package's, the architecture is unknown, or
        the weights do not fit it.
    """
    grid = record.get("grid")
    if grid != GRID_CONVENTION:
        raise InputError(f"{source} was trained on grid convention {grid}; this package uses "
                         f"{GRID_CONVENTION} (docs/architecture.md, section 2), so its inputs would be "
                         "misread; retrain it with 'visuotactile train'")
    arch = record.get("arch")
    if arch not in ARCHITECTURES:
        raise InputError(f"{source} holds architecture {arch!r}, which this version does not "
                         f"know; known: {', '.join(sorted(ARCHITECTURES))}")
    model = rebuild_model(arch, int(record["in_channels"]), record["hparams"])
    state = {k: v.float() if v.is_floating_point() else v
             for k, v in record["state_dict"].items()}
    mine = model.state_dict()
    missing = sorted(set(mine) - set(state))
    unexpected = sorted(set(state) - set(mine))
    misshapen = sorted(k for k in set(mine) & set(state) if mine[k].shape != state[k].shape)
    if missing or unexpected or misshapen:
        def few(keys):
            return ", ".join(keys[:4]) + (f" and {len(keys) - 4} more" if len(keys) > 4 else "")
        problems = [f"{what}: {few(keys)}" for what, keys in
                    (("missing", missing), ("unexpected", unexpected),
                     ("wrong shape", misshapen)) if keys]
        raise InputError(f"the weights in {source} do not fit a {arch} network with "
                         f"{record['hparams']} and {record['in_channels']} input channel(s) "
                         f"({'; '.join(problems)})")
    model.load_state_dict(state)
    model.set_input_spec(record["input_mode"], record["channels"])
    model.checkpoint_meta = dict(record.get("meta", {}))
    return model.to(device).eval()


def shipped_weights(name: str) -> Path:
    """Path of a shipped model's weights (``cnn`` or ``depth-cnn``), existing or not."""
    if name not in SHIPPED:
        raise InputError(f"unknown shipped model {name!r}; expected one of {', '.join(SHIPPED)} "
                         "or a path to a .pt file")
    return WEIGHTS_DIR / SHIPPED[name][1]


def load_model(name_or_path, device="auto") -> CompletionNet:
    """A trained network, by shipped name or by path.

    Parameters
    ----------
    name_or_path : str or Path
        ``"cnn"`` (depth + touch) or ``"depth-cnn"`` (depth alone) for the shipped weights,
        else the path of a checkpoint written by ``visuotactile train``.
    device : {"auto", "cpu", "cuda"}, str or torch.device
        Where the network runs (:func:`.device.resolve_device`): ``"auto"`` (the default) a
        CUDA GPU if torch sees one, else the CPU; ``"cuda"`` without one is refused.

    Returns
    -------
    CompletionNet
        Ready for :meth:`~.base.CompletionNet.predict_proba`; ``.input_mode`` and
        ``.channels`` say how to build its input (:func:`.inputs.make_input`).

    Raises
    ------
    InputError
        If the file is missing (for a shipped name, the message gives the command that
        trains it), does not fit (see :func:`model_from_checkpoint`), or ``device`` cannot
        be had.
    """
    dev = resolve_device(device)
    if str(name_or_path) in SHIPPED:
        path = shipped_weights(str(name_or_path))
        if not path.is_file():
            mode = SHIPPED[str(name_or_path)][0]
            raise InputError(f"the shipped weights for {name_or_path!r} are missing: {path} does "
                             f"not exist; train them with 'visuotactile train --data FILE.h5 "
                             f"--inputs {mode} --out {path}'")
    else:
        path = Path(name_or_path)
    return model_from_checkpoint(load_checkpoint(path), device=dev, source=str(path))


def model_split_lookup() -> dict:
    """Mesh name -> split of the shipped ``cnn`` model's training data, where it records one."""
    try:
        meta = load_checkpoint(shipped_weights("cnn")).get("meta", {})
    except Exception:  # no shipped model, or one without a record: everything is unseen
        return {}
    lookup = {}
    for split, names in meta.get("mesh_splits", {}).items():
        for n in names:
            lookup[n] = split
    return lookup

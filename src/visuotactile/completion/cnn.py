"""Completion by a 3D CNN: ``cnn`` (depth and touch, the paper's method) and ``depth-cnn``.

Watkins-Valls, Varley and Allen 2019, Section III: the depth cloud and the tactile contacts
are voxelised on the 40^3 grid of the depth cloud, the network predicts every voxel's
probability of being occupied, and a surface is extracted from those probabilities
(:mod:`.surface`). ``depth-cnn`` is the same pipeline with the network trained on depth
alone (Varley et al. 2017); it never sees the touches.

The network is anything with ``predict_proba(x) -> probabilities`` for ``x`` of shape
``[B, C, 40, 40, 40]`` and the attributes ``input_mode`` and ``channels`` of
:class:`visuotactile.models.CompletionNet`; by default the shipped weights, loaded once per
process.
"""
from __future__ import annotations

from functools import lru_cache
from pathlib import Path

import numpy as np

from ..errors import InputError
from ..models.inputs import OFFSET_LAYOUTS
from ..models.precision import predictor
from ..models.symmetry import mirror_probabilities
from .base import Completion, binary_entropy, register
from .surface import extract_surface

__all__ = ["complete_cnn", "complete_depth_cnn", "network_input", "resolve_model"]


@lru_cache(maxsize=8)
def _load(name_or_path: str, mtime_ns):
    # imported here: torch is only needed once a network runs
    from ..models import load_model

    return load_model(name_or_path)


def resolve_model(model, default: str):
    """The network to run: an object with ``predict_proba``, a shipped name, or a path.

    Parameters
    ----------
    model : object, str, Path or None
        A network (anything with ``predict_proba``), a shipped name (``"cnn"``,
        ``"depth-cnn"``) or a checkpoint path; None means ``default``.
    default : str
        The shipped name used when ``model`` is None.

    Returns
    -------
    object with ``predict_proba``
        Names and paths are loaded once per process (a path is cached by its resolved
        location and modification time, so a retrained file is picked up).
    """
    if model is None:
        model = default
    if hasattr(model, "predict_proba"):
        return model
    if not isinstance(model, (str, Path)):
        raise InputError(f"model must be a shipped name, a path or a network object; got "
                         f"{type(model).__name__}")
    path = Path(model)
    if path.is_file():
        return _load(str(path.resolve()), path.stat().st_mtime_ns)
    return _load(str(model), None)     # a shipped name, or a missing file load_model reports


def network_input(model, depth_occ: np.ndarray, tactile_occ: np.ndarray,
                  depth_offsets=None) -> np.ndarray:
    """The ``[1, C, 40, 40, 40]`` input a network expects, from its ``input_mode`` and ``channels``.

    ``depth_offsets`` (:meth:`visuotactile.grid.VoxelGrid.point_offsets` of the depth cloud)
    is needed only by networks with the ``"offsets"`` channel layout.
    """
    from ..models.inputs import make_input

    mode = getattr(model, "input_mode", "depth+tactile")
    channels = getattr(model, "channels", "merged")
    return make_input(depth_occ, tactile_occ, input_mode=mode, channels=channels,
                      depth_offsets=depth_offsets)[None]


def _run(depth, tactile, grid, sw, model, surface, surface_options, use_touch: bool,
         symmetric: bool, precision: str):
    warnings = []
    with sw("voxelize"):
        depth_occ = grid.voxelize(depth)
        tactile_occ = grid.voxelize(tactile) if use_touch else np.zeros(grid.shape, dtype=bool)
    with sw("load_model"):
        net = resolve_model(model, "cnn" if use_touch else "depth-cnn")
    mode = getattr(net, "input_mode", "depth+tactile")
    if use_touch and len(tactile) and mode == "depth":
        warnings.append("the network was trained on depth alone; the touches only constrain "
                        "the surface")
    channels = getattr(net, "channels", "merged")
    with sw("network"):
        offsets = grid.point_offsets(depth) if channels in OFFSET_LAYOUTS else None
        x = network_input(net, depth_occ, tactile_occ, offsets)
        predict = predictor(net, precision)
        spread = None
        if symmetric:
            images = mirror_probabilities(predict, x, channels)
            prob = np.zeros(images.shape[1:], dtype=np.float32)
            for image in images:          # the order of average_over_symmetries
                prob += image
            prob /= len(images)
            spread = images.std(axis=0)[0]
        else:
            prob = np.asarray(predict(x), dtype=np.float32)
    if prob.shape != (1,) + grid.shape:
        raise InputError(f"the network returned probabilities of shape {prob.shape}; expected "
                         f"(1, {grid.dim}, {grid.dim}, {grid.dim})")
    prob = prob[0]
    with sw("surface"):
        # the extractor's own stages (upsample, carve, ...) are timed inside "surface"
        mesh = extract_surface(prob, grid, depth, tactile if use_touch else None,
                               method=surface, stopwatch=sw, **(surface_options or {}))
    if len(mesh.faces) == 0:
        warnings.append("the completion is empty: the network predicts no occupied voxel")
    return Completion(mesh=mesh, method="", grid=grid, occupancy=prob >= 0.5,
                      probabilities=prob, uncertainty=binary_entropy(prob),
                      mirror_spread=spread, warnings=warnings)


@register("cnn")
def complete_cnn(depth, tactile, grid, sw, *, model=None, surface: str = "carved",
                 surface_options: dict | None = None, symmetric: bool = False,
                 precision: str = "fp32") -> Completion:
    """The paper's method: a 3D CNN on the merged depth and touch occupancy.

    Parameters
    ----------
    depth, tactile : (N, 3), (K, 3) float
        Checked clouds, camera frame (see :func:`visuotactile.completion.complete`).
    grid : VoxelGrid
        The depth cloud's grid.
    sw : Stopwatch
    model : network, str or Path, optional
        The network object, a shipped name or a checkpoint path; default the shipped
        depth + touch weights (``"cnn"``).
    surface : str
        Surface extractor (:data:`visuotactile.completion.surface.SURFACES`).
    surface_options : dict, optional
        Options of the extractor.
    symmetric : bool
        Average the network over the grid's eight mirror images of the input
        (:mod:`visuotactile.models.symmetry`): more accurate (+0.015 of 40^3 Jaccard on
        held-out YCB meshes), for eight forward passes batched into one: 74 ms end to end
        instead of 52 ms on two quiet cores (``benchmarks/bench_completion.py --symmetric``).
        Off by default, so the published tables (one forward pass, as the paper) are what
        the default reproduces.
    precision : {"fp32", "bf16"}
        Run the network in bfloat16 (:mod:`visuotactile.models.precision`): on a CPU with
        AVX512-BF16 or AMX the network takes 6 ms instead of 26 and the whole completion
        39 ms instead of 58 (``benchmarks/bench_completion.py --bf16``), for a few voxels'
        difference in 64,000; refused where the hardware lacks it.

    Returns
    -------
    Completion
    """
    return _run(depth, tactile, grid, sw, model, surface, surface_options, use_touch=True,
                symmetric=symmetric, precision=precision)


@register("depth-cnn")
def complete_depth_cnn(depth, tactile, grid, sw, *, model=None, surface: str = "carved",
                       surface_options: dict | None = None, symmetric: bool = False,
                       precision: str = "fp32") -> Completion:
    """Varley et al. 2017: the CNN on depth alone; touches are ignored.

    Parameters are those of :func:`complete_cnn`; the default network is the shipped
    depth-only one (``"depth-cnn"``).
    """
    return _run(depth, tactile, grid, sw, model, surface, surface_options, use_touch=False,
                symmetric=symmetric, precision=precision)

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

A view goes through three stages: :func:`prepare_input` (voxelise, build the network's
input), :func:`predict` (the forward pass, on a batch) and :func:`finish` (the surface).
:func:`run_batch` runs several views through one forward pass; the registered methods are
it with one view, so a batch and one view at a time share every line.
"""
from __future__ import annotations

import time
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Optional

import numpy as np

from ..errors import InputError
from ..models.inputs import OFFSET_LAYOUTS
from ..models.precision import predictor
from ..models.symmetry import mirror_probabilities
from ..metrics import binary_entropy
from .base import Completion, register
from .surface import extract_surface

__all__ = ["complete_cnn", "complete_depth_cnn", "network_input", "resolve_model",
           "NetworkInput", "prepare_input", "predict", "finish", "run_batch", "USES_TOUCH"]

#: the network methods, and whether each reads the touches (its shipped network has the
#: method's name)
USES_TOUCH = {"cnn": True, "depth-cnn": False}


@lru_cache(maxsize=8)
def _load(name_or_path: str, mtime_ns):
    # imported here: torch is only needed once a network runs
    from ..models import load_model

    return load_model(name_or_path)


def resolve_model(model, default: str):
    """The network to run: an object with ``predict_proba``, a shipped name, a path, or
    several of them as an ensemble.

    Parameters
    ----------
    model : object, str, Path, list or None
        A network (anything with ``predict_proba``), a shipped name (``"cnn"``,
        ``"depth-cnn"``) or a checkpoint path; a list of them, or of ``(model, weight)``
        pairs, is their weighted mean (:class:`visuotactile.models.ensemble.Ensemble`; a
        depth + touch network and a depth-only one may be mixed); None means ``default``.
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
    if isinstance(model, (list, tuple)):
        from ..models.ensemble import Ensemble

        pairs = [m if isinstance(m, (list, tuple)) else (m, 1.0) for m in model]
        if not all(len(p) == 2 for p in pairs):
            raise InputError("an ensemble is a list of models or of (model, weight) pairs; "
                             f"got {model!r}")
        return Ensemble([resolve_model(m, default) for m, _ in pairs],
                        weights=[float(w) for _, w in pairs])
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


@dataclass
class NetworkInput:
    """One view made ready for the network (:func:`prepare_input`).

    Attributes
    ----------
    x : (1, C, 40, 40, 40) float32
        The network's input for the view (:func:`network_input`).
    depth : (N, 3) float
        The checked depth cloud, camera frame.
    tactile : (K, 3) float or None
        The checked touches; None where the method ignores them (``depth-cnn``).
    grid : VoxelGrid
    stopwatch : Stopwatch
        The view's own stage times.
    warnings : list of str
    """

    x: np.ndarray
    depth: np.ndarray
    tactile: Optional[np.ndarray]
    grid: object
    stopwatch: object
    warnings: list = field(default_factory=list)


def prepare_input(net, depth, tactile, grid, sw, use_touch: bool) -> NetworkInput:
    """Voxelise one view and build its network input (stages ``voxelize`` and ``network``).

    Parameters
    ----------
    net : object with ``predict_proba``, ``input_mode`` and ``channels``
    depth, tactile : (N, 3), (K, 3) float
        Checked clouds (:func:`visuotactile.completion.base.check_inputs`).
    grid : VoxelGrid
    sw : Stopwatch
    use_touch : bool
        False for ``depth-cnn``, which never sees the touches.

    Returns
    -------
    NetworkInput
    """
    warnings = []
    with sw("voxelize"):
        depth_occ = grid.voxelize(depth)
        tactile_occ = grid.voxelize(tactile) if use_touch else np.zeros(grid.shape, dtype=bool)
    if use_touch and len(tactile) and getattr(net, "input_mode", "depth+tactile") == "depth":
        warnings.append("the network was trained on depth alone; the touches only constrain "
                        "the surface")
    with sw("network"):
        offsets = (grid.point_offsets(depth)
                   if getattr(net, "channels", "merged") in OFFSET_LAYOUTS else None)
        x = network_input(net, depth_occ, tactile_occ, offsets)
    return NetworkInput(x, depth, tactile if use_touch else None, grid, sw, warnings)


def predict(net, x: np.ndarray, precision: str = "fp32", symmetric: bool = False):
    """The network's probabilities for a batch of inputs, in one forward pass.

    Parameters
    ----------
    net : object with ``predict_proba``
    x : (B, C, 40, 40, 40) float32
        Stacked inputs of :func:`prepare_input`.
    precision : {"fp32", "bf16"}
    symmetric : bool
        Average over the grid's eight mirror images (the 8 B images in one call).

    Returns
    -------
    probabilities : (B, 40, 40, 40) float32
    spread : (B, 40, 40, 40) float32 or None
        The standard deviation over the mirror images (``symmetric`` only).

    Raises
    ------
    InputError
        A network that answers with the wrong shape.
    """
    predict_fn = predictor(net, precision)
    spread = None
    if symmetric:
        images = mirror_probabilities(predict_fn, x, getattr(net, "channels", "merged"))
        prob = np.zeros(images.shape[1:], dtype=np.float32)
        for image in images:          # the order of average_over_symmetries
            prob += image
        prob /= len(images)
        spread = images.std(axis=0)
    else:
        prob = np.asarray(predict_fn(x), dtype=np.float32)
    want = (len(x),) + tuple(x.shape[2:])
    if prob.shape != want:
        raise InputError(f"the network returned probabilities of shape {prob.shape}; expected "
                         f"{want}")
    return prob, spread


def finish(view: NetworkInput, prob: np.ndarray, spread=None, surface: str = "carved",
           surface_options: dict | None = None) -> Completion:
    """The completion of one view from its probabilities: the surface (stage ``surface``).

    Parameters
    ----------
    view : NetworkInput
    prob : (40, 40, 40) float32
    spread : (40, 40, 40) float32, optional
    surface : str
        Surface extractor (:data:`visuotactile.completion.surface.SURFACES`).
    surface_options : dict, optional

    Returns
    -------
    Completion
        Its ``method`` and ``timings`` are filled in by
        :meth:`visuotactile.completion.base.Observation.finish`.
    """
    sw = view.stopwatch
    with sw("surface"):
        # the extractor's own stages (upsample, carve, ...) are timed inside "surface"
        mesh = extract_surface(prob, view.grid, view.depth, view.tactile, method=surface,
                               stopwatch=sw, **(surface_options or {}))
    warnings = list(view.warnings)
    if len(mesh.faces) == 0:
        warnings.append("the completion is empty: the network predicts no occupied voxel")
    return Completion(mesh=mesh, method="", grid=view.grid, occupancy=prob >= 0.5,
                      probabilities=prob, uncertainty=binary_entropy(prob),
                      mirror_spread=spread, warnings=warnings)


def run_batch(views, model, use_touch: bool, surface: str = "carved",
              surface_options: dict | None = None, symmetric: bool = False,
              precision: str = "fp32") -> list:
    """Complete several views with one forward pass of the network.

    :func:`complete_cnn` and :func:`complete_depth_cnn` are this with one view; each view's
    result equals its completion alone to the network's float tolerance.

    Parameters
    ----------
    views : sequence of (depth, tactile, grid, stopwatch)
        Checked clouds, their grid and their stopwatch
        (:class:`visuotactile.completion.base.Observation`).
    model : network, str, Path or None
        As for :func:`complete_cnn`; None means the shipped network of the method.
    use_touch : bool
        True for ``cnn``, False for ``depth-cnn``.
    surface, surface_options, symmetric, precision
        As for :func:`complete_cnn`, the same for every view.

    Returns
    -------
    list of Completion
        One per view, in order. The batch's forward pass counts fully to each view's
        ``network`` time (each waited for all of it), as does loading the network.
    """
    views = list(views)
    t0 = time.perf_counter()
    net = resolve_model(model, "cnn" if use_touch else "depth-cnn")
    loaded = time.perf_counter() - t0
    inputs = []
    for depth, tactile, grid, sw in views:
        sw.add("load_model", loaded)
        inputs.append(prepare_input(net, depth, tactile, grid, sw, use_touch))
    if not inputs:
        return []
    t0 = time.perf_counter()
    prob, spread = predict(net, np.concatenate([v.x for v in inputs]), precision, symmetric)
    took = time.perf_counter() - t0
    results = []
    for k, view in enumerate(inputs):
        view.stopwatch.add("network", took)
        results.append(finish(view, prob[k], None if spread is None else spread[k],
                              surface, surface_options))
    return results


def _run(depth, tactile, grid, sw, model, surface, surface_options, use_touch: bool,
         symmetric: bool, precision: str):
    return run_batch([(depth, tactile, grid, sw)], model, use_touch, surface, surface_options,
                     symmetric, precision)[0]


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

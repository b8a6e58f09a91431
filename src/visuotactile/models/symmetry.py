"""The grid's mirror symmetries, and test-time averaging of a network over them.

The 40^3 grid (docs/architecture.md, section 2) is centred on the depth cloud's bounding box in x
and y: the box centre maps to voxel coordinate 20, so the point ``c + u`` falls in voxel
``floor(20 + u / size)`` and its mirror image ``c - u`` in ``39 - floor(20 + u / size)``
(unless ``20 + u / size`` is a whole number: only the one or two points at the ends of the
box's longest side, which sit exactly on voxel faces). Mirroring the scene in x or y, or
swapping x and y, therefore maps the grid onto itself voxel for voxel, the input and the
ground truth alike, and a mirrored scene is as physical as the original (a pinhole camera
sees the mirror image of the mirrored scene).
Depth (z) has no such symmetry: the camera is on one side. The eight maps (the symmetries
of a square: optional swap, then optional flips) form the group :data:`SYMMETRIES`.
A field of vectors on the grid (the ``"offsets"`` input's sub-voxel point positions,
:mod:`.inputs`) maps with its components too: a swap swaps their x and y, a flip negates
the flipped component (``vector_axis``; :func:`apply_symmetry_to_input`).

A network trained on views of every yaw has seen all eight kinds of scene, but its
errors are not symmetric; averaging its probabilities over the eight mirror images of
the input (test-time augmentation; Krizhevsky, Sutskever and Hinton 2012, Sec. 4.1;
Simonyan and Zisserman 2015, Sec. 3.2) cancels part of them. The completions of this
project are mostly wrong on boundary voxels, where the network is unsure; averaged, the
shipped ``cnn`` gains 0.015 of 40^3 Jaccard on fresh views of the YCB meshes it never saw
(0.790 to 0.805, better on 82 % of views) and the geometric-shapes network 0.004 (0.969 to
0.973 on its holdout meshes, better on 89 %), for eight forward passes batched into one:
about twice the time of one pass at batch 1 on two cores (``benchmarks/bench_symmetry.py``,
``docs/results/benchmarks/bench_symmetry.txt``).

Examples
--------
>>> import numpy as np
>>> a = np.arange(8).reshape(2, 2, 2)
>>> all(np.array_equal(invert_symmetry(apply_symmetry(a, s), s), a) for s in SYMMETRIES)
True
>>> float(average_over_symmetries(lambda x: x[:, 0] * 0.5, np.ones((1, 1, 2, 2, 2))).max())
0.5
"""
from __future__ import annotations

from typing import Callable, NamedTuple

import numpy as np

from ..errors import InputError
from .inputs import CHANNEL_COUNTS, OFFSET_LAYOUTS

__all__ = ["Symmetry", "SYMMETRIES", "apply_symmetry", "invert_symmetry",
           "apply_symmetry_to_input", "invert_symmetry_of_input", "average_over_symmetries",
           "mirror_probabilities"]


class Symmetry(NamedTuple):
    """One mirror map of the grid: swap x and y first (if ``swap``), then flip x, flip y."""

    swap: bool
    flip_x: bool
    flip_y: bool


#: the eight symmetries of the grid's x-y square; the first is the identity
SYMMETRIES = tuple(Symmetry(s, fx, fy) for s in (False, True) for fx in (False, True)
                   for fy in (False, True))


def _map_components(a: np.ndarray, sym: Symmetry, vector_axis: int, inverse: bool) -> np.ndarray:
    """Map the (x, y, z) components held along ``vector_axis`` (a copy)."""
    if a.shape[vector_axis] != 3:
        raise InputError(f"vector axis {vector_axis} must hold 3 components (x, y, z); "
                         f"got {a.shape[vector_axis]}")
    v = np.moveaxis(np.array(a, copy=True), vector_axis, 0)
    if sym.swap and not inverse:
        v[[0, 1]] = v[[1, 0]]
    if sym.flip_x:
        v[0] = -v[0]
    if sym.flip_y:
        v[1] = -v[1]
    if sym.swap and inverse:
        v[[0, 1]] = v[[1, 0]]
    return np.moveaxis(v, 0, vector_axis)


def apply_symmetry(a: np.ndarray, sym: Symmetry, vector_axis=None) -> np.ndarray:
    """Map an array whose last three axes are the grid's ``(x, y, z)``.

    Parameters
    ----------
    a : (..., X, Y, Z) array
        Inputs ``[B, C, 40, 40, 40]``, probabilities ``[B, 40, 40, 40]`` or one grid.
    sym : Symmetry
    vector_axis : int, optional
        An axis (before the last three) holding the ``(x, y, z)`` components of a vector
        per voxel; they are mapped too (module docstring).

    Returns
    -------
    array
        A view of ``a`` (no copy) without ``vector_axis``, else a new array.

    Examples
    --------
    >>> v = np.zeros((3, 2, 2, 1)); v[:, 0, 1, 0] = (0.1, 0.2, 0.3)   # one vector at (0, 1)
    >>> m = apply_symmetry(v, Symmetry(swap=True, flip_x=True, flip_y=False), vector_axis=0)
    >>> m[:, 0, 0, 0].tolist()          # now at (1 - 1, 0): its x, y swapped, then x negated
    [-0.2, 0.1, 0.3]
    """
    if a.ndim < 3:
        raise InputError(f"need an array whose last three axes are x, y, z; got shape {a.shape}")
    if sym.swap:
        a = np.swapaxes(a, -3, -2)
    if sym.flip_x:
        a = a[..., ::-1, :, :]
    if sym.flip_y:
        a = a[..., :, ::-1, :]
    return a if vector_axis is None else _map_components(a, sym, vector_axis, inverse=False)


def invert_symmetry(a: np.ndarray, sym: Symmetry, vector_axis=None) -> np.ndarray:
    """The inverse map of :func:`apply_symmetry` (flips first, then the swap)."""
    if vector_axis is not None:
        a = _map_components(a, sym, vector_axis, inverse=True)
    if sym.flip_y:
        a = a[..., :, ::-1, :]
    if sym.flip_x:
        a = a[..., ::-1, :, :]
    if sym.swap:
        a = np.swapaxes(a, -3, -2)
    return a


def _map_input(x: np.ndarray, sym: Symmetry, channels: str, grid_map) -> np.ndarray:
    # occupancy channels map as grids; the offset layouts' last three channels as vectors
    if channels not in OFFSET_LAYOUTS:
        return np.ascontiguousarray(grid_map(x, sym))
    n = CHANNEL_COUNTS[channels]
    if x.ndim < 4 or x.shape[-4] != n:
        raise InputError(f"{channels!r} inputs need {n} channels on axis -4; got shape {x.shape}")
    occ = grid_map(x[..., :n - 3, :, :, :], sym)
    vec = grid_map(x[..., n - 3:, :, :, :], sym, vector_axis=x.ndim - 4)
    return np.ascontiguousarray(np.concatenate([occ, vec], axis=-4))


def apply_symmetry_to_input(x: np.ndarray, sym: Symmetry, channels: str = "merged") -> np.ndarray:
    """Map network inputs ``[..., C, X, Y, Z]`` of a channel layout (:mod:`.inputs`).

    Occupancy channels map as grids; the offset layouts' last three channels are a vector
    field and map with their components.

    Returns
    -------
    array
        A new C-contiguous array.
    """
    return _map_input(x, sym, channels, apply_symmetry)


def invert_symmetry_of_input(x: np.ndarray, sym: Symmetry, channels: str = "merged") -> np.ndarray:
    """The inverse of :func:`apply_symmetry_to_input`."""
    return _map_input(x, sym, channels, invert_symmetry)


def average_over_symmetries(predict: Callable[[np.ndarray], np.ndarray],
                            x: np.ndarray, channels: str = "merged") -> np.ndarray:
    """Mean of ``predict`` over the eight mirror images of each input, mapped back.

    Parameters
    ----------
    predict : callable
        ``[N, C, X, Y, Z] -> [N, X, Y, Z]`` probabilities, e.g. a network's
        :meth:`~visuotactile.models.CompletionNet.predict_proba`. It is called once, on the
        ``8 * B`` mirrored inputs, so its own batching bounds the memory.
    x : (B, C, X, Y, Z) array
        With X == Y (a swap must keep the shape).
    channels : str
        The inputs' channel layout (:data:`~visuotactile.models.inputs.CHANNEL_LAYOUTS`):
        the offset layouts map their offset channels as vectors.

    Returns
    -------
    (B, X, Y, Z) float32
    """
    images = mirror_probabilities(predict, x, channels)
    out = np.zeros(images.shape[1:], dtype=np.float32)
    for image in images:
        out += image
    return out / len(SYMMETRIES)


def mirror_probabilities(predict: Callable, x, channels: str = "merged") -> np.ndarray:
    """The network's probabilities for each of the grid's mirror images of the inputs, each
    mapped back onto the input's grid.

    Their mean is :func:`average_over_symmetries`; their spread says where the network's
    answer depends on which way round it looks at the view, a measure of its uncertainty.

    Parameters
    ----------
    predict, x, channels
        As for :func:`average_over_symmetries`.

    Returns
    -------
    (8, B, X, Y, Z) float32
    """
    x = np.asarray(x, dtype=np.float32)
    if x.ndim != 5 or x.shape[2] != x.shape[3]:
        raise InputError(f"need inputs of shape (B, C, X, X, Z); got {x.shape}")
    b = len(x)
    stacked = np.concatenate([apply_symmetry_to_input(x, s, channels) for s in SYMMETRIES])
    p = np.asarray(predict(stacked), dtype=np.float32)
    if p.shape != (len(stacked),) + x.shape[2:]:
        raise InputError(f"predict returned shape {p.shape}; expected "
                         f"{(len(stacked),) + x.shape[2:]}")
    return np.stack([invert_symmetry(p[k * b:(k + 1) * b], s)
                     for k, s in enumerate(SYMMETRIES)]).astype(np.float32)

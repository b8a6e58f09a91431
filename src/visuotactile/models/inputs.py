"""The network's input tensor, made from the depth and touch occupancy grids.

Watkins-Valls et al. 2019 (Fig. 2) voxelise the depth cloud and the tactile contacts on one
grid and *merge* them into a single shared occupancy map, the one channel the network of
Varley et al. 2017 was built for. One of the authors' dataset files instead keeps them as two
channels (channel 0 depth, channel 1 touch), which lets a network tell a seen voxel from a
felt one. Both layouts are supported; a model records which one it was trained on
(:mod:`visuotactile.models.checkpoint`) and the dataset and the completion both build their
input here, so training and use can never disagree.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..grid import GRID_DIM

__all__ = ["INPUT_MODES", "CHANNEL_LAYOUTS", "in_channels", "make_input", "check_input_spec"]

#: which sensors feed the network
INPUT_MODES = ("depth", "tactile", "depth+tactile")
#: how they are laid out: one merged occupancy channel, or depth and touch apart
CHANNEL_LAYOUTS = ("merged", "separate")


def check_input_spec(input_mode: str, channels: str) -> None:
    """Raise :class:`InputError` unless ``input_mode`` and ``channels`` are known names."""
    if input_mode not in INPUT_MODES:
        raise InputError(f"unknown input mode {input_mode!r}; expected one of "
                         f"{', '.join(INPUT_MODES)}")
    if channels not in CHANNEL_LAYOUTS:
        raise InputError(f"unknown channel layout {channels!r}; expected one of "
                         f"{', '.join(CHANNEL_LAYOUTS)}")


def in_channels(channels: str) -> int:
    """Number of input channels of a channel layout (1 merged, 2 separate)."""
    check_input_spec("depth", channels)
    return 1 if channels == "merged" else 2


def _as_grid(occ, name: str) -> np.ndarray:
    arr = np.asarray(occ)
    shape = (GRID_DIM,) * 3
    if arr.shape != shape:
        raise InputError(f"{name} occupancy must have shape {shape}; got {arr.shape}")
    return arr.astype(bool, copy=False)


def make_input(depth_occ, tactile_occ, input_mode: str = "depth+tactile",
               channels: str = "merged") -> np.ndarray:
    """The network input for one view.

    Parameters
    ----------
    depth_occ : (40, 40, 40) bool or None
        Voxels holding a depth point, indexed ``[x, y, z]``. May be None only when
        ``input_mode`` is ``"tactile"``.
    tactile_occ : (40, 40, 40) bool or None
        Voxels holding a tactile contact. May be None only when ``input_mode`` is
        ``"depth"``.
    input_mode : {"depth", "tactile", "depth+tactile"}
        Which grids the network sees; the other is left out (merged) or zero (separate).
    channels : {"merged", "separate"}
        ``"merged"``: one channel, the logical OR of the grids in use (the paper's shared
        occupancy map). ``"separate"``: two channels ``[depth, tactile]``.

    Returns
    -------
    (C, 40, 40, 40) float32
        C = 1 for merged, 2 for separate; values 0 or 1.
    """
    check_input_spec(input_mode, channels)
    use_depth = input_mode in ("depth", "depth+tactile")
    use_touch = input_mode in ("tactile", "depth+tactile")
    empty = np.zeros((GRID_DIM,) * 3, dtype=bool)
    if use_depth and depth_occ is None:
        raise InputError(f"input mode {input_mode!r} needs a depth occupancy grid; got None")
    if use_touch and tactile_occ is None:
        raise InputError(f"input mode {input_mode!r} needs a tactile occupancy grid; got None")
    depth = _as_grid(depth_occ, "depth") if use_depth else empty
    touch = _as_grid(tactile_occ, "tactile") if use_touch else empty
    if channels == "merged":
        return (depth | touch)[None].astype(np.float32)
    return np.stack([depth, touch]).astype(np.float32)

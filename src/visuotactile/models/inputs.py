"""The network's input tensor, made from the depth and touch occupancy grids.

Watkins-Valls et al. 2019 (Fig. 2) voxelise the depth cloud and the tactile contacts on one
grid and *merge* them into a single shared occupancy map, the one channel the network of
Varley et al. 2017 was built for. One of the authors' dataset files instead keeps them as two
channels (channel 0 depth, channel 1 touch), which lets a network tell a seen voxel from a
felt one. Both layouts are supported; a model records which one it was trained on
(:mod:`visuotactile.models.checkpoint`) and the dataset and the completion both build their
input here, so training and use can never disagree.

A third layout, ``"offsets"``, adds to the merged occupancy the mean position of the depth
points inside each voxel (:meth:`visuotactile.grid.VoxelGrid.point_offsets`): three more
channels that keep what the binary grid throws away, where within a voxel the camera saw the
surface. A completion has to place the occluded surfaces to a voxel, and the truth marks a
voxel full when the object merely grazes it; from occupancy alone a network can only guess
which boundary voxels a face grazes, from the offsets it can read the face's position off
each column it sees. Touches carry no offsets: Algorithm 1 puts them at voxel centres.  ``"separate+offsets"``
keeps depth and touch apart *and* adds the offsets (five channels): touches from a real hand
are less exact than depth and partly repeat what the camera saw, and a network that can tell
them apart can learn how much to trust each.
On the geometric shapes (Section IV) the full-width depth + touch ``vtnet`` reaches 0.972
holdout-mesh Jaccard with offsets against 0.969 without, after the same 6,000 steps, and
was ahead at 59 of the run's 60 evaluations (``docs/results/shapes/hypotheses_results_offsets.md``).
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..grid import GRID_DIM

__all__ = ["INPUT_MODES", "CHANNEL_LAYOUTS", "CHANNEL_COUNTS", "OFFSET_LAYOUTS", "in_channels", "layout_of",
           "make_input", "convert_input", "check_input_spec"]

#: which sensors feed the network
INPUT_MODES = ("depth", "tactile", "depth+tactile")
#: how they are laid out: one merged occupancy channel, depth and touch apart, or the merged
#: occupancy and the depth points' mean offset within each voxel (module docstring)
CHANNEL_LAYOUTS = ("merged", "separate", "offsets", "separate+offsets")
#: input channels of each layout
CHANNEL_COUNTS = {"merged": 1, "separate": 2, "offsets": 4, "separate+offsets": 5}
#: the layouts that carry the depth points' offsets, as their last three channels
OFFSET_LAYOUTS = ("offsets", "separate+offsets")


def check_input_spec(input_mode: str, channels: str) -> None:
    """Raise :class:`InputError` unless ``input_mode`` and ``channels`` are known names."""
    if input_mode not in INPUT_MODES:
        raise InputError(f"unknown input mode {input_mode!r}; expected one of "
                         f"{', '.join(INPUT_MODES)}")
    if channels not in CHANNEL_LAYOUTS:
        raise InputError(f"unknown channel layout {channels!r}; expected one of "
                         f"{', '.join(CHANNEL_LAYOUTS)}")


def in_channels(channels: str) -> int:
    """Number of input channels of a channel layout (:data:`CHANNEL_COUNTS`)."""
    check_input_spec("depth", channels)
    return CHANNEL_COUNTS[channels]


def layout_of(n_channels: int) -> str:
    """The channel layout with ``n_channels`` input channels."""
    for name, count in CHANNEL_COUNTS.items():
        if count == n_channels:
            return name
    raise InputError(f"no channel layout has {n_channels} input channels; expected one of "
                     + ", ".join(f"{c} ({n})" for n, c in CHANNEL_COUNTS.items()))


def _as_grid(occ, name: str) -> np.ndarray:
    arr = np.asarray(occ)
    shape = (GRID_DIM,) * 3
    if arr.shape != shape:
        raise InputError(f"{name} occupancy must have shape {shape}; got {arr.shape}")
    return arr.astype(bool, copy=False)


def make_input(depth_occ, tactile_occ, input_mode: str = "depth+tactile",
               channels: str = "merged", depth_offsets=None) -> np.ndarray:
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
    channels : {"merged", "separate", "offsets", "separate+offsets"}
        ``"merged"``: one channel, the logical OR of the grids in use (the paper's shared
        occupancy map). ``"separate"``: two channels ``[depth, tactile]``. ``"offsets"``:
        the merged channel, then the depth points' mean ``x, y, z`` offsets within each
        depth voxel (module docstring). ``"separate+offsets"``: the two separate channels,
        then the offsets.
    depth_offsets : (3, 40, 40, 40) float, optional
        :meth:`~visuotactile.grid.VoxelGrid.point_offsets` of the depth cloud; needed by
        ``"offsets"`` when depth is in use, ignored otherwise.

    Returns
    -------
    (C, 40, 40, 40) float32
        C = 1 for merged, 2 for separate, 4 for offsets, 5 for separate+offsets; occupancy
        0 or 1, offsets in
        [-0.5, 0.5] (0 outside the depth voxels).

    Examples
    --------
    >>> import numpy as np
    >>> depth = np.zeros((40, 40, 40), bool); depth[20, 20, 10] = True
    >>> off = np.zeros((3, 40, 40, 40), np.float32); off[:, 20, 20, 10] = (0.1, -0.2, 0.3)
    >>> x = make_input(depth, None, "depth", "offsets", depth_offsets=off)
    >>> x.shape, x[:, 20, 20, 10].astype(float).round(2).tolist()
    ((4, 40, 40, 40), [1.0, 0.1, -0.2, 0.3])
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
    if channels == "separate":
        return np.stack([depth, touch]).astype(np.float32)
    offsets = np.zeros((3,) + (GRID_DIM,) * 3, dtype=np.float32)
    if use_depth:
        if depth_offsets is None:
            raise InputError("channel layout 'offsets' needs the depth points' offsets "
                             "(VoxelGrid.point_offsets of the depth cloud); got None")
        given = np.asarray(depth_offsets, dtype=np.float32)
        if given.shape != offsets.shape:
            raise InputError(f"depth offsets must have shape {offsets.shape}; got {given.shape}")
        # only where a depth point is: a grid from another cloud must not leak in
        offsets = np.where(depth, given, 0.0).astype(np.float32)
    if channels == "offsets":
        return np.concatenate([(depth | touch)[None].astype(np.float32), offsets])
    return np.concatenate([np.stack([depth, touch]).astype(np.float32), offsets])


def _decoded(x: np.ndarray, input_mode: str, channels: str):
    """What an input of one layout holds: ``(depth, touch, merged, offsets)``, each None
    where the layout does not carry it apart (a merged channel of depth and touch together
    cannot be split)."""
    occ = x[0] > 0.5
    depth = touch = None
    if channels in ("separate", "separate+offsets"):
        depth, touch = x[0] > 0.5, x[1] > 0.5
        occ = depth | touch
    else:
        depth, touch = occ, occ
    # a sensor the layout's network does not read is not in its input (zeros, not data)
    if input_mode == "depth":
        touch = None
    elif input_mode == "tactile":
        depth = None
    elif channels not in ("separate", "separate+offsets"):
        depth = touch = None
    offsets = x[-3:] if channels in OFFSET_LAYOUTS and input_mode != "tactile" else None
    return depth, touch, occ, offsets


def convert_input(x, source: tuple, target: tuple) -> np.ndarray:
    """An input batch of one layout rebuilt in another, where the source holds what the
    target needs.

    Lets networks that read the sensors differently run on one input, as the members of an
    ensemble of a depth + touch network and a depth-only one do
    (:class:`visuotactile.models.ensemble.Ensemble`).

    Parameters
    ----------
    x : (B, C, 40, 40, 40) float32
        Inputs made by :func:`make_input` with the ``source`` layout.
    source, target : (str, str)
        ``(input_mode, channels)`` of the given inputs and of the wanted ones.

    Returns
    -------
    (B, C', 40, 40, 40) float32
        ``x`` itself when the layouts are the same.

    Raises
    ------
    InputError
        The source does not carry what the target reads: touches apart from depth out of a
        merged channel, or depth offsets out of a layout without them.

    Examples
    --------
    >>> import numpy as np
    >>> depth = np.zeros((40, 40, 40), bool); depth[20, 20, 10] = True
    >>> touch = np.zeros((40, 40, 40), bool); touch[20, 20, 30] = True
    >>> off = np.zeros((3, 40, 40, 40), np.float32); off[:, 20, 20, 10] = 0.25
    >>> x = make_input(depth, touch, "depth+tactile", "separate+offsets", off)[None]
    >>> y = convert_input(x, ("depth+tactile", "separate+offsets"), ("depth", "offsets"))
    >>> bool(np.array_equal(y[0], make_input(depth, None, "depth", "offsets", off)))
    True
    """
    x = np.asarray(x, dtype=np.float32)
    check_input_spec(*source)
    check_input_spec(*target)
    if tuple(source) == tuple(target):
        return x
    want = (CHANNEL_COUNTS[source[1]],) + (GRID_DIM,) * 3
    if x.ndim != 5 or x.shape[1:] != want:
        raise InputError(f"inputs of layout {source[1]!r} must have shape (B,) + {want}; "
                         f"got {x.shape}")
    mode, channels = target
    needs_depth = mode in ("depth", "depth+tactile")
    needs_touch = mode in ("tactile", "depth+tactile")
    out = []
    for item in x:
        depth, touch, occ, offsets = _decoded(item, *source)
        if (channels in ("merged", "offsets") and mode == "depth+tactile"
                and source[0] == "depth+tactile"):
            # the target merges the two anyway: what the source merged will do
            depth, touch = occ, np.zeros_like(occ)
        missing = [name for name, need, have in (("depth", needs_depth, depth),
                                                  ("touch", needs_touch, touch))
                   if need and have is None]
        if channels in OFFSET_LAYOUTS and needs_depth and offsets is None:
            missing.append("depth offsets")
        if missing:
            raise InputError(f"inputs laid out as {source} do not carry the "
                             f"{' and '.join(missing)} that {tuple(target)} reads")
        out.append(make_input(depth, touch, mode, channels, offsets))
    return np.stack(out)

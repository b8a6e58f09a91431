"""The triplet file: one HDF5 file of (depth, touch, truth) grids and their provenance.

Layout (format version 1)::

    /                      attrs: format_version, config (JSON), camera (JSON), grid (JSON)
    /views/depth           uint8 [N, 8000]   packed bool[40,40,40] (numpy.packbits, C order)
    /views/tactile         uint8 [N, 8000]   packed touch occupancy (Algorithm 1)
    /views/truth           uint8 [N, 8000]   packed solid ground truth
    /views/touch_points    float32 [N, T, 3] camera-frame contacts, NaN-padded to T
    /views/split           uint8 [N]         0 train, 1 holdout_view, 2 holdout_mesh
    /views/mesh_index      int32 [N]         row of /meshes
    /views/view_index      int32 [N]         index into the paper's 726 orientations (-1: other)
    /views/rpy             float32 [N, 3]    object orientation, radians
    /views/object_to_camera float64 [N, 4, 4]
    /views/grid_center     float64 [N, 3]    VoxelGrid centre, metres (camera frame)
    /views/voxel_size      float64 [N]
    /meshes/name           str [M]
    /meshes/split          uint8 [M]         the split of the mesh's views (0 or 2)
    /meshes/status         str [M]           "ok" or "skipped: <reason>"
    /meshes/n_views        int32 [M]         views kept after the paper's filter

The camera intrinsics are the same for every view and live in the root's ``camera`` attribute.
"""
from __future__ import annotations

import json

import numpy as np

from ..errors import InputError
from ..grid import VoxelGrid, unpack

__all__ = ["FORMAT_VERSION", "SPLITS", "SPLIT_CODES", "open_dataset", "read_config",
           "mesh_names_by_split", "split_rows", "view_grid"]

FORMAT_VERSION = 1
#: split names in code order
SPLITS = ("train", "holdout_view", "holdout_mesh")
SPLIT_CODES = {name: code for code, name in enumerate(SPLITS)}
GRID_FIELDS = ("depth", "tactile", "truth")


def open_dataset(path):
    """Open a triplet file read-only, checking that it is one.

    Raises
    ------
    InputError
        If the file is missing, unreadable, or not a visuotactile triplet file.
    """
    import h5py

    try:
        f = h5py.File(path, "r")
    except (OSError, FileNotFoundError) as exc:
        raise InputError(f"cannot read dataset {path}: {exc}; expected an HDF5 file written "
                         "by 'visuotactile dataset build'") from None
    if "views" not in f or "format_version" not in f.attrs:
        f.close()
        raise InputError(f"{path} is not a visuotactile triplet file (no /views group)")
    if int(f.attrs["format_version"]) != FORMAT_VERSION:
        v = int(f.attrs["format_version"])
        f.close()
        raise InputError(f"{path} has format version {v}; this version reads {FORMAT_VERSION}")
    return f


def read_config(f) -> dict:
    """The build configuration stored in an open triplet file."""
    return json.loads(f.attrs["config"])


def mesh_names_by_split(path) -> dict:
    """Names of a triplet file's training and holdout meshes, in the file's order.

    Kept with trained weights, so that an evaluation can tell which meshes a network never
    saw.

    Returns
    -------
    dict
        ``{"train_mesh": [...], "holdout_mesh": [...]}``.
    """
    with open_dataset(path) as f:
        names = f["meshes/name"][:].astype(str)
        codes = f["meshes/split"][:]
    return {"train_mesh": names[codes == SPLIT_CODES["train"]].tolist(),
            "holdout_mesh": names[codes == SPLIT_CODES["holdout_mesh"]].tolist()}


def split_rows(f, split: str) -> np.ndarray:
    """Row indices of ``/views`` belonging to a split."""
    if split not in SPLIT_CODES:
        raise InputError(f"unknown split {split!r}; expected one of {', '.join(SPLITS)}")
    return np.flatnonzero(f["views/split"][:] == SPLIT_CODES[split])


def view_grid(f, row: int) -> VoxelGrid:
    """The :class:`VoxelGrid` of one view."""
    return VoxelGrid(center=f["views/grid_center"][row], voxel_size=float(f["views/voxel_size"][row]))


def read_grids(f, row: int) -> dict:
    """The unpacked depth, tactile and truth grids of one view."""
    return {k: unpack(f[f"views/{k}"][row]) for k in GRID_FIELDS}

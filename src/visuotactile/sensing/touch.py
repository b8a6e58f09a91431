"""Synthetic touch: the paper's Algorithm 1.

Watkins-Valls et al. 2019 (Algorithm 1, "Simulated YCB/Grasp Tactile Data Generation")
simulate tactile exploration of the occluded side on the ground-truth grid: pick 40
random (x, y) columns, walk each from the far side of the grid (z = 39) towards the camera,
and record the first occupied voxel as a contact.  The contacts are then turned back into
camera-frame points at voxel centres, so they can be merged with the depth cloud.

Examples
--------
>>> import numpy as np
>>> from visuotactile.grid import VoxelGrid
>>> truth = np.zeros((40, 40, 40), dtype=bool); truth[:, :, 10:25] = True   # a slab
>>> g = VoxelGrid(center=np.zeros(3), voxel_size=0.01)
>>> idx = algorithm1_indices(truth, n=5, seed=0)
>>> sorted(set(idx[:, 2].tolist()))   # every contact on the slab's back face
[24]
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..grid import VoxelGrid

__all__ = ["algorithm1", "algorithm1_indices"]


def algorithm1_indices(truth, n: int = 40, seed=0) -> np.ndarray:
    """Voxel indices of Algorithm 1's contacts.

    Parameters
    ----------
    truth : (D, D, D) bool
        Ground-truth occupancy on the view's grid, indexed ``[x, y, z]``.
    n : int
        Number of random (x, y) columns probed (40 in the paper); columns that miss the
        object give no contact, so fewer than ``n`` contacts come back.
    seed : int or numpy.random.Generator

    Returns
    -------
    (K, 3) int
        Contact voxels, K <= n, in the order drawn (repeated columns give repeated
        contacts, as in the original).
    """
    occ = np.asarray(truth, dtype=bool)
    if occ.ndim != 3 or len(set(occ.shape)) != 1:
        raise InputError(f"truth must be a cubic (D, D, D) occupancy grid; got shape {occ.shape}")
    if n < 0:
        raise InputError(f"number of touches must be >= 0; got {n}")
    dim = occ.shape[0]
    rng = np.random.default_rng(seed)
    xs = rng.integers(0, dim, size=n)
    ys = rng.integers(0, dim, size=n)
    cols = occ[xs, ys, :]                      # (n, D) along z
    hit = cols.any(axis=1)
    # First occupied voxel scanning z from D-1 down to 0 = the largest occupied z.
    z = dim - 1 - np.argmax(cols[:, ::-1], axis=1)
    return np.stack([xs[hit], ys[hit], z[hit]], axis=1).astype(np.int64)


def algorithm1(truth, grid: VoxelGrid, n: int = 40, seed=0) -> np.ndarray:
    """Algorithm 1's contacts as camera-frame points (voxel centres).

    Parameters
    ----------
    truth : (D, D, D) bool
        Ground-truth occupancy on ``grid``.
    grid : VoxelGrid
    n : int
        Number of probed columns.
    seed : int or numpy.random.Generator

    Returns
    -------
    (K, 3) float
        Contact points in the camera frame, metres.
    """
    return grid.indices_to_points(algorithm1_indices(truth, n=n, seed=seed))

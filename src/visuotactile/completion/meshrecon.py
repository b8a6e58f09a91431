"""The original CNN post-processing, approximated: the ``"varley2017"`` surface extractor.

Varley et al. 2017 ("Shape Completion Enabled Robotic Grasping", IROS), whose pipeline
Watkins-Valls et al. 2019 reused, turned the 40^3 network output into a mesh with their
Mesh_Reconstruction code (docs/architecture.md, section 5):

1. an upsampling factor ``res`` from the density of the observed cloud against the grid's;
2. the completion as points: each 2x2x2 cell of voxel centres sampled ``res^3`` times,
   keeping the samples where the inverse-distance-weighted sum of the corners' +1/-1
   occupancy is positive;
3. those merged with the observed points and rasterised at a leaf of twice the mean
   nearest-neighbour spacing, inside six voxels of empty padding;
4. in each z column (along the camera ray), gaps shorter than ``res + 1`` between the first
   occupied run and the next filled, which closes the seam between the observed surface and
   the completion;
5. a smooth implicit surface (Lempitsky 2010, "Surface extraction from binary volumes with
   higher-order smoothness", CVPR: minimise the squared second differences of a function
   in a narrow band around the voxels' boundary subject to its sign matching the voxels),
   then marching cubes at level 0.

This module re-implements those steps from that description; where it approximates, the
comment says how. It exists to be compared with the ``"carved"`` extractor.
"""
from __future__ import annotations

import itertools

import numpy as np
import trimesh
from scipy import ndimage, sparse
from scipy.spatial import cKDTree

from ..grid import VoxelGrid
from .base import Stopwatch
from .surface import check_probabilities, marching_cubes, register_surface

__all__ = ["varley2017_surface", "lempitsky_smooth", "fill_column_gaps"]

#: empty voxels around the rasterised cloud (step 3)
PADDING = 6


def _mean_spacing(points: np.ndarray) -> float:
    d, _ = cKDTree(points).query(points, k=2)
    return float(d[:, 1].mean())


def _cell_samples(occupied: np.ndarray, res: int) -> np.ndarray:
    """Step 2: fractional voxel coordinates of the positive IDW samples of every 2x2x2 cell."""
    sign = np.where(occupied, 1.0, -1.0)
    t = (np.arange(res) + 0.5) / res
    corners = list(itertools.product((0, 1), repeat=3))
    n = np.array(occupied.shape) - 1
    # The corner weights depend only on a sample's offset inside its cell, so each offset is
    # one weighted sum of eight shifted copies of the grid.
    shifted = [sign[c[0]:c[0] + n[0], c[1]:c[1] + n[1], c[2]:c[2] + n[2]] for c in corners]
    out = []
    for off in itertools.product(t, repeat=3):
        off = np.asarray(off)
        w = 1.0 / np.linalg.norm(off - np.asarray(corners, dtype=float), axis=1)
        val = sum(wi * s for wi, s in zip(w, shifted))
        out.append(np.argwhere(val > 0) + off)
    return np.vstack(out)


def fill_column_gaps(occupied: np.ndarray, max_gap: int) -> np.ndarray:
    """Step 4: in each z column, fill the gap after the first occupied run if it is short.

    Parameters
    ----------
    occupied : (n_x, n_y, n_z) bool
    max_gap : int
        Gaps of at most this many voxels are filled.

    Returns
    -------
    (n_x, n_y, n_z) bool
    """
    occ = occupied.copy()
    nz = occ.shape[2]
    k = np.arange(nz)
    has = occ.any(axis=2)
    first = np.argmax(occ, axis=2)
    # end of the first run: first empty voxel after `first`
    after_first = (~occ) & (k >= first[..., None])
    end = np.where(after_first.any(axis=2), np.argmax(after_first, axis=2), nz)
    # start of the next run: first occupied voxel after `end`
    after_end = occ & (k >= end[..., None])
    nxt = np.where(after_end.any(axis=2), np.argmax(after_end, axis=2), nz)
    fill = has[..., None] & (nxt[..., None] < nz) & ((nxt - end)[..., None] <= max_gap) \
        & (k >= end[..., None]) & (k < nxt[..., None])
    return occ | fill


def lempitsky_smooth(occupied: np.ndarray, iterations: int = 500, band: int = 3) -> np.ndarray:
    """Step 5: a smooth function whose sign matches a binary volume (Lempitsky 2010).

    Minimises the sum of squared second differences along x, y and z over the voxels within
    ``band`` of the boundary, subject to ``f >= 0`` on occupied and ``f <= 0`` on empty
    voxels, with ``f = +1 / -1`` fixed outside the band. Lempitsky solves the quadratic
    program exactly; here projected gradient descent takes its place, which after a few
    hundred steps gives the same smooth zero level to well under a voxel.  Written by hand:
    PyMCubes' ``mcubes.smooth(method="constrained")`` implements the same paper, but on a
    60^3 test volume (a ball and a bar) it took 3.5 s against 0.7 s here and left 0.3 % of
    the voxels on the wrong side of the level, its zero level 0.05 voxel from this one on
    average and 0.55 at most (measured with PyMCubes 0.1.6).

    Parameters
    ----------
    occupied : (n_x, n_y, n_z) bool
    iterations : int
    band : int
        Half-width of the narrow band in voxels.

    Returns
    -------
    (n_x, n_y, n_z) float
        Positive inside; its zero level set is the smooth surface.
    """
    occ = np.asarray(occupied, dtype=bool)
    f = np.where(occ, 1.0, -1.0)
    inner = ndimage.distance_transform_cdt(occ, metric="chessboard")
    outer = ndimage.distance_transform_cdt(~occ, metric="chessboard")
    band = np.flatnonzero(np.where(occ, inner, outer) <= max(int(band), 1))
    # The energy's gradient in the band, sum over axes of the stencil D2^T D2 =
    # [1, -4, 6, -4, 1], as one sparse matrix over the band's rows: the band is a thin
    # shell, so this is far cheaper than filtering the whole volume every iteration.
    # Neighbours beyond the array are clamped to its edge.
    shape = occ.shape
    coords = np.unravel_index(band, shape)
    rows, cols, vals = [], [], []
    for axis in range(3):
        for off, wgt in zip((-2, -1, 0, 1, 2), (1.0, -4.0, 6.0, -4.0, 1.0)):
            c = list(coords)
            c[axis] = np.clip(c[axis] + off, 0, shape[axis] - 1)
            rows.append(np.arange(len(band)))
            cols.append(np.ravel_multi_index(tuple(c), shape))
            vals.append(np.full(len(band), wgt))
    L = sparse.csr_matrix((np.concatenate(vals), (np.concatenate(rows), np.concatenate(cols))),
                          shape=(len(band), occ.size))
    inside = occ.ravel()[band]
    step = 1.0 / 30.0                                  # below the stability limit 2 / 48
    # a small margin keeps constrained samples off the level itself, where marching cubes
    # would have to guess the side
    eps = 1e-3
    flat = f.ravel()
    for _ in range(iterations):
        fb = flat[band] - step * (L @ flat)
        flat[band] = np.where(inside, np.maximum(fb, eps), np.minimum(fb, -eps))
    return flat.reshape(shape)


@register_surface("varley2017")
def varley2017_surface(probabilities, grid: VoxelGrid, depth=None, tactile=None, *,
                       level: float = 0.5, max_res: int = 4, iterations: int = 500,
                       stopwatch=None) -> trimesh.Trimesh:
    """Mesh a completion the way Varley et al. 2017's Mesh_Reconstruction did (approximately).

    Parameters
    ----------
    probabilities : (40, 40, 40) float
    grid : VoxelGrid
    depth : (N, 3) float, optional
        The observed cloud, merged with the completion (the original required it).
    tactile : (K, 3) float, optional
        Contacts, merged like observed points (the released server merged them into the
        cloud).
    level : float
        Threshold of the network output.
    max_res : int
        Cap on the upsampling factor (the original had none; it bounds the run time).
    iterations : int
        Smoothing iterations (500 in the original).
    stopwatch : Stopwatch, optional

    Returns
    -------
    trimesh.Trimesh
    """
    sw = stopwatch or Stopwatch()
    occ = check_probabilities(probabilities, grid, level) > level
    observed = [p for p in (depth, tactile) if p is not None and len(p)]
    observed = np.vstack(observed) if observed else np.zeros((0, 3))
    with sw("points"):
        # Step 1: samples per voxel edge so the completion is as dense as the observed cloud.
        res = 1
        obs_spacing = None
        if depth is not None and len(depth) > 1:
            obs_spacing = _mean_spacing(depth)
            res = int(np.clip(np.ceil(grid.voxel_size / obs_spacing), 1, max_res))
        samples = grid.origin + (_cell_samples(occ, res) + 0.5) * grid.voxel_size
        # Step 3's leaf: twice the mean nearest-neighbour spacing of the merged cloud. The
        # completion samples form a lattice of spacing voxel_size / res, so their share is
        # known without a neighbour search over hundreds of thousands of points.
        n_c, n_o = len(samples), len(observed)
        lattice = grid.voxel_size / res
        spacing = lattice if obs_spacing is None else \
            (n_c * lattice + n_o * obs_spacing) / max(n_c + n_o, 1)
        leaf = 2.0 * spacing
        cloud = np.vstack([samples, observed])
    if len(cloud) == 0:
        return trimesh.Trimesh()
    with sw("rasterise"):
        lo = cloud.min(axis=0) - PADDING * leaf
        idx = np.floor((cloud - lo) / leaf).astype(np.int64)
        dense = np.zeros(tuple(idx.max(axis=0) + PADDING + 1), dtype=bool)
        dense[idx[:, 0], idx[:, 1], idx[:, 2]] = True
        dense = fill_column_gaps(dense, res)
    with sw("smooth"):
        f = lempitsky_smooth(dense, iterations=iterations)
    with sw("marching_cubes"):
        return marching_cubes(f, lo + leaf / 2.0, leaf, 0.0)

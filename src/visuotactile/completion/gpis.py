"""The ``gpis`` baseline: a Gaussian process implicit surface through the points.

Williams and Fitzgibbon 2006 ("Gaussian process implicit surfaces"), as Watkins-Valls et al.
2019 ran it (Section V-A; docs/architecture.md, section 6): normals of the depth cloud by PCA over
KD-tree neighbourhoods, oriented towards the camera; normals of the touches pointing towards
the camera origin; the depth cloud downsampled to M = 300 points and the touches appended;
at every point a surface observation (0) and two more at +d (outside, +1) and -d (inside,
-1) along the normal; a Gaussian process with the thin-plate covariance
``k(r) = 2 r^3 - 3 R r^2 + R^3`` (R the largest distance in the data) and noise s; its mean
sampled on an n^3 grid and contoured at 0. The paper's values: M = 300, s = 0.001,
d = 0.0005, n = 100; its GPIS took 45.5 s per object.

Here it takes about a second: the system is solved once by Cholesky, and the mean (a matrix
product per block of grid points) is evaluated on a grid three times coarser first, then
exactly only in the coarse cells where its sign changes -- elsewhere the surface cannot pass,
so those samples take their coarse neighbour's value. The noise s is added to the diagonal
as a variance (the GPIS library the paper used calls it the noise parameter).
"""
from __future__ import annotations

import numpy as np
from scipy import linalg, ndimage
from scipy.spatial import cKDTree
from scipy.spatial.distance import pdist, squareform

from ..errors import InputError
from .base import Completion, register
from .surface import marching_cubes, sample_implicit

__all__ = ["complete_gpis", "estimate_normals", "thin_plate", "GaussianProcessSurface"]

#: grid points per block when evaluating the mean (bounds memory to ~block x data doubles)
_BLOCK = 4096


def estimate_normals(points, queries=None, k: int = 12) -> np.ndarray:
    """Unit surface normals by PCA of each point's k nearest neighbours, facing the camera.

    The PCL ``NormalEstimation`` recipe the paper used: the normal is the eigenvector of the
    smallest eigenvalue of the neighbourhood's covariance, flipped to point towards the
    viewpoint, here the camera at the origin.

    Parameters
    ----------
    points : (N, 3) float
        The cloud, camera frame.
    queries : (Q, 3) float, optional
        Points (of the cloud) whose normals are wanted; default all.
    k : int
        Neighbours per point (including itself).

    Returns
    -------
    (Q, 3) float
    """
    pts = np.asarray(points, dtype=np.float64)
    q = pts if queries is None else np.asarray(queries, dtype=np.float64)
    k = int(min(k, len(pts)))
    if k < 3:
        raise InputError(f"normal estimation needs at least 3 points; got {len(pts)}")
    _, nn = cKDTree(pts).query(q, k=k)
    nb = pts[nn]                                      # (Q, k, 3)
    nb = nb - nb.mean(axis=1, keepdims=True)
    cov = np.einsum("qki,qkj->qij", nb, nb)
    _, vec = np.linalg.eigh(cov)
    normals = vec[:, :, 0]                            # smallest eigenvalue's eigenvector
    flip = np.einsum("qi,qi->q", normals, -q) < 0     # towards the camera at the origin
    normals[flip] *= -1.0
    return normals


def thin_plate(r: np.ndarray, R: float) -> np.ndarray:
    """Williams and Fitzgibbon's thin-plate covariance ``2 r^3 - 3 R r^2 + R^3``."""
    return 2.0 * r ** 3 - 3.0 * R * r ** 2 + R ** 3


class GaussianProcessSurface:
    """The posterior mean of a GP with the thin-plate covariance, fitted once.

    Parameters
    ----------
    points : (n, 3) float
        Observation locations.
    values : (n,) float
        Observed values (0 on the surface, +1 outside, -1 inside).
    noise : float
        Observation noise variance added to the covariance's diagonal.

    Notes
    -----
    The mean at x is ``sum_j a_j k(|x - x_j|)`` with ``a = (K + noise I)^-1 y``. Expanding
    the polynomial, only the ``r^3`` term needs the pairwise distances; the ``r^2`` and
    constant terms reduce to three numbers per query, which keeps the evaluation to one
    matrix product and one square root per block of queries.
    """

    def __init__(self, points, values, noise: float):
        X = np.asarray(points, dtype=np.float64)
        y = np.asarray(values, dtype=np.float64)
        # centre the data: distances of points a metre from the camera lose digits otherwise
        self.shift = X.mean(axis=0)
        X = X - self.shift
        D = squareform(pdist(X))
        self.R = float(D.max())
        K = thin_plate(D, self.R)
        K[np.diag_indices_from(K)] += noise
        try:
            self.alpha = linalg.cho_solve(linalg.cho_factor(K, lower=True), y)
        except linalg.LinAlgError:
            # the thin-plate covariance is only conditionally positive definite; fall back
            # to a symmetric indefinite solve when the factorisation fails
            self.alpha = linalg.solve(K, y, assume_a="sym")
        self.X = X
        self.X2 = np.sum(X ** 2, axis=1)
        a = self.alpha
        self._sum_a, self._sum_ax, self._sum_ax2 = a.sum(), a @ X, a @ self.X2

    def mean(self, queries) -> np.ndarray:
        """Posterior mean at query points, (Q,) float."""
        Q = np.asarray(queries, dtype=np.float64).reshape(-1, 3) - self.shift
        q2 = np.sum(Q ** 2, axis=1)
        # |q - x|^2 as one matrix product of augmented coordinates [q, |q|^2, 1] and
        # [-2x, 1, |x|^2]: a single pass writes the squared distances of a block
        Qa = np.column_stack([Q, q2, np.ones(len(Q))])
        Xa = np.column_stack([-2.0 * self.X, np.ones(len(self.X)), self.X2])
        # sum_j a_j r_j^2 = |q|^2 sum a - 2 q . sum a x + sum a |x|^2
        square = q2 * self._sum_a - 2.0 * Q @ self._sum_ax + self._sum_ax2
        out = np.empty(len(Q))
        for s in range(0, len(Q), _BLOCK):
            d2 = Qa[s:s + _BLOCK] @ Xa.T
            np.maximum(d2, 0.0, out=d2)
            r3 = np.sqrt(d2)
            r3 *= d2                                          # r^3
            out[s:s + _BLOCK] = 2.0 * (r3 @ self.alpha)
        return out - 3.0 * self.R * square + self.R ** 3 * self._sum_a


@register("gpis")
def complete_gpis(depth, tactile, grid, sw, *, M: int = 300, s: float = 0.001, d: float = 0.0005,
                  n: int = 100, k: int = 12, tactile_normals: str = "camera",
                  refine: bool = True, seed=0, max_touches: int = 300) -> Completion:
    """Gaussian process implicit surface of the depth and tactile points.

    Parameters
    ----------
    depth, tactile : (N, 3), (K, 3) float
        Checked clouds, camera frame.
    grid : VoxelGrid
        Its bounds are the region the GP is sampled on.
    sw : Stopwatch
    M : int
        Depth points kept (uniformly at random).
    s : float
        Observation noise (variance on the covariance's diagonal).
    d : float
        Offset (metres) of the inside and outside observations along each normal.
    n : int
        Samples per axis of the grid the mean is contoured on.
    k : int
        Neighbours of the PCA normal estimate.
    tactile_normals : {"camera", "away"}
        ``"camera"`` (the paper): touch normals point towards the camera origin.
        ``"away"``: away from it, which is outward for touches on the far side.
    refine : bool
        Evaluate coarse-to-fine (exact near the surface); False evaluates every sample.
    seed : int or numpy.random.Generator
        For the downsampling.
    max_touches : int
        Touches kept at most (uniformly at random, with a warning): the GP's memory and time
        grow with the square and the cube of its points, and a few hundred touches already
        pin the surface far more densely than the paper's 6 guarded moves.

    Returns
    -------
    Completion
        ``occupancy``: the grid voxels whose centre has a negative (inside) mean.
    """
    if tactile_normals not in ("camera", "away"):
        raise InputError(f"tactile_normals must be 'camera' or 'away'; got {tactile_normals!r}")
    if n < 2 or M < 3 or s < 0 or d <= 0:
        raise InputError(f"GPIS needs n >= 2, M >= 3, s >= 0 and d > 0; got n={n}, M={M}, "
                         f"s={s}, d={d}")
    rng = np.random.default_rng(seed)
    warnings = []
    if max_touches < 0:
        raise InputError(f"max_touches must be >= 0; got {max_touches}")
    if len(tactile) > max_touches:
        warnings.append(f"GPIS kept {max_touches} of the {len(tactile)} touches (at random), "
                        "to bound its memory")
        tactile = tactile[np.sort(rng.choice(len(tactile), max_touches, replace=False))]
    with sw("normals"):
        keep = depth if len(depth) <= M else depth[np.sort(rng.choice(len(depth), M, replace=False))]
        normals = estimate_normals(depth, keep, k=k)
        if len(tactile):
            t_norm = -tactile / np.linalg.norm(tactile, axis=1, keepdims=True)
            if tactile_normals == "away":
                t_norm = -t_norm
            keep = np.vstack([keep, tactile])
            normals = np.vstack([normals, t_norm])
        X = np.vstack([keep, keep + d * normals, keep - d * normals])
        y = np.r_[np.zeros(len(keep)), np.ones(len(keep)), -np.ones(len(keep))]
    with sw("fit"):
        gp = GaussianProcessSurface(X, y, noise=s)
    with sw("evaluate"):
        lo, hi = grid.bounds
        h = (hi - lo) / n
        axes = [lo[i] + (np.arange(n) + 0.5) * h[i] for i in range(3)]
        if refine:
            field = sample_implicit(gp.mean, axes)
        else:
            G = np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, 3)
            field = gp.mean(G).reshape(n, n, n)
        inside = -field                                      # positive inside
    with sw("marching_cubes"):
        mesh = marching_cubes(inside, lo + h / 2.0, float(h[0]), 0.0)
        t = (np.arange(grid.dim) + 0.5) * grid.voxel_size / h[0] - 0.5
        coords = np.stack(np.meshgrid(t, t, t, indexing="ij")).reshape(3, -1)
        occ = ndimage.map_coordinates(inside, coords, order=1, mode="nearest").reshape(grid.shape) > 0
    if not len(mesh.faces):
        warnings.append("the GP mean has no zero crossing in the grid")
    return Completion(mesh=mesh, method="gpis", grid=grid, occupancy=occ, warnings=warnings)

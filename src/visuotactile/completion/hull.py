"""The ``convex-hull`` baseline: the convex hull of the observed and tactile points.

Watkins-Valls et al. 2019, Section V-A: "The combined cloud is run through QHull to create a
convex hull. The hull is then run through Meshlab's implementation of Laplacian smoothing."

Laplacian smoothing of a raw hull is not local: its long triangles across the unseen side
make vertices' neighbours centimetres away, so each pass pulls the hull inwards there. In
the spirit of the paper (a hull with its sharp edges softened) the hull is first re-meshed
evenly: the function ``-max_i(n_i . x + d_i)`` over its facet planes (the signed distance
inside, positive there) is sampled on twice the grid's resolution and contoured by marching
cubes, which reproduces the planar facets exactly (the function is linear across each);
Meshlab-style Laplacian smoothing then rounds the edges and corners by a few millimetres.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import ConvexHull, QhullError

from ..errors import InputError
from .base import Completion, register
from .partial import laplacian_smooth
from .surface import marching_cubes, sample_implicit

__all__ = ["complete_convex_hull", "hull_planes"]


def hull_planes(points, merge: float = 0.0) -> np.ndarray:
    """Facet planes ``n . x + d <= 0`` (inside) of the convex hull of points (QHull).

    Parameters
    ----------
    points : (N, 3) float
    merge : float
        QHull's centrum radius ("C-merge", metres): neighbouring facets that deviate less
        than this from one plane are merged. A hull of a dense cloud of a curved object has
        thousands of tiny facets; merging at a tenth of a millimetre leaves a few hundred,
        which is what makes sampling the hull's function cheap.

    Returns
    -------
    (F, 4) float
        Unique rows ``(n_x, n_y, n_z, d)`` with outward unit normals.
    """
    pts = np.asarray(points, dtype=np.float64)
    options = f"Qt C-{merge:.6g}" if merge > 0 else None
    try:
        eq = ConvexHull(pts, qhull_options=options).equations
    except QhullError:
        # Coplanar or otherwise degenerate input: joggling the points ("QJ") gives a valid,
        # very thin hull instead of an error.
        try:
            eq = ConvexHull(pts, qhull_options="QJ").equations
        except QhullError as exc:
            raise InputError(f"cannot build a convex hull of {len(pts)} points: "
                             f"{str(exc).splitlines()[0]}") from None
    # the triangles of a merged facet share its plane
    return np.unique(np.round(eq, 12), axis=0)


def _inside_value(planes: np.ndarray):
    """``x -> -max_i(n_i . x + d_i)``: positive inside the hull, linear on each facet."""
    normals, offsets = planes[:, :3].T.copy(), planes[:, 3]

    def value(points):
        out = np.empty(len(points))
        for start in range(0, len(points), 8192):       # bounded memory for many facets
            chunk = points[start:start + 8192]
            out[start:start + 8192] = -(chunk @ normals + offsets).max(axis=1)
        return out
    return value


@register("convex-hull")
def complete_convex_hull(depth, tactile, grid, sw, *, upsample: int = 2,
                         smooth_iterations: int = 3) -> Completion:
    """QHull of the observed and tactile points, evenly meshed and Laplacian-smoothed.

    Parameters
    ----------
    depth, tactile : (N, 3), (K, 3) float
        Checked clouds, camera frame.
    grid : VoxelGrid
    sw : Stopwatch
    upsample : int
        Samples per grid voxel along each axis for the re-meshing.
    smooth_iterations : int
        Laplacian smoothing passes (Meshlab's default 3).

    Returns
    -------
    Completion
        ``occupancy``: the grid voxels whose centre lies inside the hull.
    """
    if upsample < 1:
        raise InputError(f"upsample must be a positive integer; got {upsample}")
    with sw("hull"):
        # merging facets within 1/40 of a voxel changes the hull far below the sampling
        planes = hull_planes(np.vstack([depth, tactile]), merge=grid.voxel_size / 40.0)
    with sw("remesh"):
        h = grid.voxel_size / upsample
        start = grid.origin + h / 2.0
        axes = [start[i] + np.arange(grid.dim * upsample) * h for i in range(3)]
        value = _inside_value(planes)
        field = sample_implicit(value, axes)
        centres = [grid.origin[i] + (np.arange(grid.dim) + 0.5) * grid.voxel_size for i in range(3)]
        occ = sample_implicit(value, centres) > 0
        mesh = marching_cubes(field, start, h, 0.0)
    with sw("smooth"):
        laplacian_smooth(mesh, smooth_iterations)
    warnings = [] if len(mesh.faces) else ["the convex hull is flat: the points are coplanar"]
    return Completion(mesh=mesh, method="convex-hull", grid=grid, occupancy=occ, warnings=warnings)

"""The ``partial`` baseline: the observed surface alone, meshed.

Watkins-Valls et al. 2019, Section V-A: "The set of points captured from the Kinect is
concatenated with the tactile data points. The combined cloud is run through marching cubes,
and the resulting mesh is then smoothed using Meshlab's implementation of Laplacian
smoothing." Accurate where the object was seen, it predicts nothing of the unseen side.
"""
from __future__ import annotations

import numpy as np
import trimesh

from .base import Completion, register
from .surface import marching_cubes, umbrella_operator

__all__ = ["complete_partial", "laplacian_smooth"]


def laplacian_smooth(mesh: trimesh.Trimesh, iterations: int = 3) -> trimesh.Trimesh:
    """Meshlab's "Laplacian Smooth": each pass moves every vertex to its neighbours' mean.

    Meshlab's default is 3 passes. No volume correction, as in Meshlab (the shrinking is
    part of the baseline). Smooths in place and returns the mesh.
    """
    if iterations > 0 and len(mesh.faces):
        trimesh.smoothing.filter_laplacian(mesh, lamb=1.0, iterations=iterations,
                                           volume_constraint=False,
                                           laplacian_operator=umbrella_operator(mesh))
    return mesh


@register("partial")
def complete_partial(depth, tactile, grid, sw, *, smooth_iterations: int = 3) -> Completion:
    """Observed and tactile points voxelised on the grid, marching cubes, Laplacian smoothing.

    Parameters
    ----------
    depth, tactile : (N, 3), (K, 3) float
        Checked clouds, camera frame.
    grid : VoxelGrid
        The depth cloud's 40^3 grid, on which the points are voxelised.
    sw : Stopwatch
    smooth_iterations : int
        Laplacian smoothing passes (Meshlab's default 3).

    Returns
    -------
    Completion
        ``occupancy`` is the voxelised cloud.
    """
    with sw("voxelize"):
        occ = grid.voxelize(np.vstack([depth, tactile]))
    with sw("marching_cubes"):
        mesh = marching_cubes(occ, grid.origin + grid.voxel_size / 2.0, grid.voxel_size, 0.5)
    with sw("smooth"):
        laplacian_smooth(mesh, smooth_iterations)
    return Completion(mesh=mesh, method="partial", grid=grid, occupancy=occ)

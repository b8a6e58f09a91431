"""Solid occupancy of possibly open meshes on a :class:`~visuotactile.grid.VoxelGrid`.

The paper's ground truth marks a voxel occupied "if the object intersects it, independent
of perspective" (Watkins-Valls et al. 2019, Section V): the solid, not just the surface.
Scanned meshes such as the YCB set are often not watertight (holes where the scanner could
not see), so a parity or ray-count inside test fails on them.  The generalised winding
number of Jacobson et al. 2013 ("Robust inside-outside segmentation using generalized
winding numbers", SIGGRAPH) degrades gracefully instead: it is 1 inside, 0 outside and
close to 1/2 across a hole, so thresholding it at 1/2 closes small holes the way a person
would.  libigl's fast (Barnes-Hut) version (Barill et al. 2018) evaluates it here.

A voxel is occupied when its centre is inside (winding number >= 1/2) or when the surface
passes through it; the second part keeps thin objects (a fork, a plate) that fall between
voxel centres.

Examples
--------
>>> import numpy as np, trimesh
>>> from visuotactile.grid import VoxelGrid
>>> g = VoxelGrid(center=np.zeros(3), voxel_size=0.01)
>>> occ = solid_occupancy(trimesh.creation.box((0.1, 0.1, 0.1)), g, mode="centers")
>>> int(occ.sum())   # a 10 cm cube on a 1 cm grid aligned with its faces
1000
"""
from __future__ import annotations

import numpy as np
import trimesh

from .errors import InputError
from .grid import VoxelGrid

__all__ = ["solid_occupancy", "winding_number", "surface_voxels", "surface_points", "inside"]


def winding_number(mesh: trimesh.Trimesh, queries) -> np.ndarray:
    """Generalised winding number of a triangle soup at query points (libigl, fast).

    Parameters
    ----------
    mesh : trimesh.Trimesh
    queries : (Q, 3) float

    Returns
    -------
    (Q,) float
        About 1 inside, 0 outside, fractional near holes.
    """
    import igl  # imported here: only voxelisation needs libigl

    q = np.ascontiguousarray(queries, dtype=np.float64).reshape(-1, 3)
    if len(q) == 0:
        return np.zeros(0)
    V = np.ascontiguousarray(mesh.vertices, dtype=np.float64)
    F = np.ascontiguousarray(mesh.faces, dtype=np.int64)
    return np.asarray(igl.fast_winding_number(V, F, q))


def inside(mesh: trimesh.Trimesh, queries, threshold: float = 0.5) -> np.ndarray:
    """Robust inside test: winding number at or above ``threshold``.

    Orientation-agnostic: a mesh whose faces all point inwards has winding number -1
    inside, so the absolute value is thresholded.
    """
    return np.abs(winding_number(mesh, queries)) >= threshold


def _barycentric_lattice(k: int) -> np.ndarray:
    """Barycentric weights of the triangular lattice with k segments per edge, (m, 3)."""
    i, j = np.meshgrid(np.arange(k + 1), np.arange(k + 1), indexing="ij")
    keep = i + j <= k
    i, j = i[keep], j[keep]
    return np.stack([k - i - j, i, j], axis=1) / float(k)


def surface_points(triangles: np.ndarray, spacing: float) -> np.ndarray:
    """Deterministic points covering triangles, no two neighbours further apart than ``spacing``.

    Each triangle gets a barycentric lattice fine enough for its longest edge; triangles are
    grouped by lattice size so the work stays vectorised (scanned meshes have many small
    triangles and few large ones).

    Parameters
    ----------
    triangles : (F, 3, 3) float
    spacing : float

    Returns
    -------
    (P, 3) float
    """
    tri = np.asarray(triangles, dtype=np.float64)
    if len(tri) == 0:
        return np.zeros((0, 3))
    edges = np.linalg.norm(tri - np.roll(tri, 1, axis=1), axis=2).max(axis=1)
    k = np.maximum(1, np.ceil(edges / spacing)).astype(int)
    out = []
    for kk in np.unique(k):
        w = _barycentric_lattice(int(kk))
        out.append(np.einsum("mk,fkd->fmd", w, tri[k == kk]).reshape(-1, 3))
    return np.vstack(out)


def surface_voxels(mesh: trimesh.Trimesh, grid: VoxelGrid) -> np.ndarray:
    """Voxels the surface passes through.

    The surface is covered by lattice points at most a third of a voxel apart
    (:func:`surface_points`), so every voxel a triangle crosses receives a point, up to
    slivers at voxel corners; this is deterministic, unlike random surface sampling.

    Returns
    -------
    (dim, dim, dim) bool
    """
    occ = np.zeros(grid.shape, dtype=bool)
    lo, hi = grid.bounds
    # Only the triangles that touch the grid matter; clip first so huge meshes stay cheap.
    tri = mesh.triangles
    keep = np.all(tri.max(axis=1) >= lo, axis=1) & np.all(tri.min(axis=1) <= hi, axis=1)
    if not keep.any():
        return occ
    idx = grid.points_to_indices(surface_points(tri[keep], grid.voxel_size / 3.0))
    occ[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    return occ


def solid_occupancy(mesh: trimesh.Trimesh, grid: VoxelGrid, mode: str = "intersects") -> np.ndarray:
    """Solid occupancy of a mesh on a grid, robust to open meshes.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The object in the grid's (camera) frame, metres.
    grid : VoxelGrid
    mode : {"intersects", "centers"}
        ``"intersects"`` (the paper's ground truth): a voxel is occupied if the solid
        object intersects it, i.e. its centre is inside or the surface crosses it.
        ``"centers"``: only voxels whose centre is inside.

    Returns
    -------
    (dim, dim, dim) bool, indexed ``[x, y, z]``
    """
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError("solid_occupancy needs a non-empty trimesh.Trimesh")
    if mode not in ("intersects", "centers"):
        raise InputError(f"mode must be 'intersects' or 'centers'; got {mode!r}")
    occ = np.zeros(grid.shape, dtype=bool)
    # Query only the voxel centres inside the mesh's bounding box.
    lo = np.floor((mesh.bounds[0] - grid.origin) / grid.voxel_size).astype(int)
    hi = np.ceil((mesh.bounds[1] - grid.origin) / grid.voxel_size).astype(int)
    lo, hi = np.clip(lo, 0, grid.dim), np.clip(hi, 0, grid.dim)
    if np.all(hi > lo):
        ax = [np.arange(a, b) for a, b in zip(lo, hi)]
        I, J, K = np.meshgrid(*ax, indexing="ij")
        idx = np.stack([I.ravel(), J.ravel(), K.ravel()], axis=1)
        ins = inside(mesh, grid.indices_to_points(idx))
        occ[idx[ins, 0], idx[ins, 1], idx[ins, 2]] = True
    if mode == "intersects":
        occ |= surface_voxels(mesh, grid)
    return occ

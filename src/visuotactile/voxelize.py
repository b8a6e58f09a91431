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

    The surface is covered by lattice points at most half a voxel apart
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
    idx = grid.points_to_indices(surface_points(tri[keep], grid.voxel_size / 2.0))
    occ[idx[:, 0], idx[:, 1], idx[:, 2]] = True
    return occ


def solid_occupancy(mesh: trimesh.Trimesh, grid: VoxelGrid, mode: str = "intersects",
                    samples_per_region: int = 24, seed: int = 0) -> np.ndarray:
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
    samples_per_region : int
        See Notes.
    seed : int
        Seed of the sampling in Notes (the result does not depend on it unless a region is
        both inside and outside, where every voxel is tested anyway).

    Returns
    -------
    (dim, dim, dim) bool, indexed ``[x, y, z]``

    Notes
    -----
    Testing all 64,000 voxel centres costs about 0.1 s per view on a 16k-face mesh, which
    would dominate a dataset build.  Instead the voxels the surface crosses are found first;
    the remaining voxels fall into connected regions that the surface separates, and a region
    is inside or outside as a whole.  So the winding number is evaluated at
    ``samples_per_region`` voxels of each region and, if they agree, the answer is spread over
    the region; where they disagree (a region leaking through a hole larger than a voxel)
    every voxel of that region is tested.  In ``"centers"`` mode the voxels the surface
    crosses, and their neighbours, are always tested.
    """
    from scipy import ndimage

    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError("solid_occupancy needs a non-empty trimesh.Trimesh")
    if mode not in ("intersects", "centers"):
        raise InputError(f"mode must be 'intersects' or 'centers'; got {mode!r}")
    surface = surface_voxels(mesh, grid)
    occ = np.zeros(grid.shape, dtype=bool)
    if not surface.any() and not _box_overlaps_grid(mesh, grid):
        return occ
    # Voxels the surface crosses are occupied in "intersects" mode whatever their centre
    # does, so only "centers" mode tests them, with a margin of one voxel: a crossing between
    # two voxel centres may lie in the neighbour of the voxel holding the nearest surface point.
    tested = ndimage.binary_dilation(surface) if mode == "centers" else surface
    surf_idx = np.flatnonzero(tested.ravel()) if mode == "centers" else np.zeros(0, np.int64)
    labels, n = ndimage.label(~tested)
    flat = labels.ravel()
    order = np.argsort(flat, kind="stable")
    starts = np.searchsorted(flat[order], np.arange(n + 2))
    rng = np.random.default_rng(seed)
    members = [order[starts[lab]:starts[lab + 1]] for lab in range(1, n + 1)]
    picks = [m if len(m) <= samples_per_region else rng.choice(m, samples_per_region, replace=False)
             for m in members]
    q = np.concatenate([surf_idx, *picks])
    ins = inside(mesh, _flat_centres(grid, q))
    occ_flat = occ.ravel()
    occ_flat[surf_idx] = ins[:len(surf_idx)]
    offsets = np.cumsum([len(surf_idx)] + [len(p) for p in picks])
    mixed = []
    for k, m in enumerate(members):
        votes = ins[offsets[k]:offsets[k + 1]]
        if votes.all():
            occ_flat[m] = True
        elif votes.any():
            mixed.append(m)
    if mixed:
        m = np.concatenate(mixed)
        occ_flat[m] = inside(mesh, _flat_centres(grid, m))
    occ = occ_flat.reshape(grid.shape)
    if mode == "intersects":
        occ |= surface
    return occ


def _box_overlaps_grid(mesh: trimesh.Trimesh, grid: VoxelGrid) -> bool:
    lo, hi = grid.bounds
    return bool(np.all(mesh.bounds[1] >= lo) and np.all(mesh.bounds[0] <= hi))


def _flat_centres(grid: VoxelGrid, flat_indices) -> np.ndarray:
    return grid.indices_to_points(np.stack(np.unravel_index(flat_indices, grid.shape), axis=1))

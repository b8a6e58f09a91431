"""The camera-aligned 40^3 voxel grid shared by every stage.

The convention is the one of Varley et al. 2017 ("Shape Completion Enabled Robotic
Grasping", IROS) that Watkins-Valls et al. 2019 reuse: the grid lives in the camera's
optical frame (+z away from the camera, +x right, +y down), it is centred on the
axis-aligned bounding box of the *partial* (depth) cloud, its voxel size makes the
longest side of that box span 32 of the 40 voxels, and the box centre falls on voxel
(20, 20, 18) so that more room is left behind the object (+z, the occluded side) than
in front of it.  Input and ground truth always share one grid, so they align voxel
for voxel.

Examples
--------
>>> import numpy as np
>>> pts = np.array([[0.0, 0.0, 1.0], [0.032, 0.01, 1.02]])
>>> g = VoxelGrid.from_points(pts)
>>> round(g.voxel_size, 6)
0.001
>>> g.points_to_indices(g.center[None])[0].tolist()
[20, 20, 18]
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from .errors import InputError

__all__ = ["VoxelGrid", "GRID_DIM", "ANCHOR", "FILL_FRACTION", "pack", "unpack"]

#: voxels along each side of the grid
GRID_DIM = 40
#: voxel index the centre of the partial cloud's bounding box maps to
ANCHOR = (20, 20, 18)
#: fraction of the grid's side spanned by the longest side of the partial cloud's box
FILL_FRACTION = 0.8


def _as_points(points, name="points") -> np.ndarray:
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"{name} must be an (N, 3) array of x, y, z; got shape {pts.shape}")
    return pts


@dataclass(frozen=True)
class VoxelGrid:
    """A cubic 40^3 grid in the camera's optical frame.

    Parameters
    ----------
    center : (3,) float
        The point (metres, camera frame) that maps to voxel ``anchor``'s lower corner
        offset; for grids made by :meth:`from_points` it is the centre of the partial
        cloud's bounding box.
    voxel_size : float
        Edge length of one voxel in metres.
    dim : int
        Voxels along each axis (40 in the paper).
    anchor : tuple of int
        Voxel index of ``center``.
    """

    center: np.ndarray
    voxel_size: float
    dim: int = GRID_DIM
    anchor: tuple = field(default=ANCHOR)

    def __post_init__(self):
        c = np.asarray(self.center, dtype=np.float64).reshape(3)
        object.__setattr__(self, "center", c)
        if not np.all(np.isfinite(c)):
            raise InputError(f"grid centre must be finite; got {c}")
        if not (np.isfinite(self.voxel_size) and self.voxel_size > 0):
            raise InputError(f"voxel size must be a positive number of metres; got {self.voxel_size}")
        object.__setattr__(self, "voxel_size", float(self.voxel_size))
        object.__setattr__(self, "anchor", tuple(int(a) for a in self.anchor))

    # ------------------------------------------------------------------ construction
    @classmethod
    def from_points(cls, points, dim: int = GRID_DIM, anchor=ANCHOR,
                    fill: float = FILL_FRACTION) -> "VoxelGrid":
        """The grid of a partial cloud (docs/architecture.md, section 2).

        Parameters
        ----------
        points : (N, 3) float
            The depth cloud in the camera optical frame, metres. Non-finite rows are
            ignored.
        dim, anchor, fill
            Grid size, anchor voxel of the box centre, and the fraction of the grid the
            longest box side spans (0.8: 32 of 40 voxels).

        Returns
        -------
        VoxelGrid
        """
        pts = _as_points(points, "depth cloud")
        pts = pts[np.all(np.isfinite(pts), axis=1)]
        if len(pts) == 0:
            raise InputError("depth cloud has 0 finite points; need at least 1 to place the grid")
        lo, hi = pts.min(axis=0), pts.max(axis=0)
        extent = float((hi - lo).max())
        if extent <= 0:
            raise InputError("depth cloud has no extent (all points coincide); "
                             "need points spread over the object's visible surface")
        return cls(center=(lo + hi) / 2.0, voxel_size=extent / (fill * dim), dim=dim, anchor=anchor)

    # ------------------------------------------------------------------ mapping
    @property
    def origin(self) -> np.ndarray:
        """Camera-frame position of the lower corner of voxel (0, 0, 0)."""
        return self.center - np.asarray(self.anchor, dtype=np.float64) * self.voxel_size

    @property
    def bounds(self) -> np.ndarray:
        """(2, 3) lower and upper corners of the whole grid, metres."""
        lo = self.origin
        return np.stack([lo, lo + self.dim * self.voxel_size])

    @property
    def shape(self) -> tuple:
        return (self.dim,) * 3

    def points_to_indices(self, points, return_mask: bool = False):
        """Voxel indices ``floor((p - c) / size + anchor)`` of points.

        Parameters
        ----------
        points : (N, 3) float
        return_mask : bool
            If True, also return which points fell inside the grid.

        Returns
        -------
        indices : (M, 3) int
            Indices of the points inside ``[0, dim)`` on every axis (points outside are
            dropped), or of all N points if ``return_mask`` (then check the mask).
        mask : (N,) bool, optional
        """
        pts = _as_points(points)
        idx = np.floor((pts - self.center) / self.voxel_size + np.asarray(self.anchor))
        finite = np.all(np.isfinite(idx), axis=1)
        idx = np.where(finite[:, None], idx, -1).astype(np.int64)
        inside = finite & np.all((idx >= 0) & (idx < self.dim), axis=1)
        if return_mask:
            return idx, inside
        return idx[inside]

    def indices_to_points(self, indices) -> np.ndarray:
        """Camera-frame centres of voxels.

        Parameters
        ----------
        indices : (N, 3) int

        Returns
        -------
        (N, 3) float
        """
        idx = np.asarray(indices, dtype=np.float64).reshape(-1, 3)
        return self.origin + (idx + 0.5) * self.voxel_size

    def centers(self) -> np.ndarray:
        """(dim, dim, dim, 3) centres of every voxel, indexed ``[x, y, z]``."""
        ax = (np.arange(self.dim) + 0.5) * self.voxel_size
        X, Y, Z = np.meshgrid(ax, ax, ax, indexing="ij")
        return np.stack([X, Y, Z], axis=-1) + self.origin

    def voxelize(self, points) -> np.ndarray:
        """Occupancy of the voxels that contain at least one point.

        Parameters
        ----------
        points : (N, 3) float
            Camera-frame points; those outside the grid are dropped.

        Returns
        -------
        (dim, dim, dim) bool, indexed ``[x, y, z]``
        """
        occ = np.zeros(self.shape, dtype=bool)
        idx = self.points_to_indices(points)
        occ[idx[:, 0], idx[:, 1], idx[:, 2]] = True
        return occ

    def point_offsets(self, points) -> np.ndarray:
        """Mean position of the points inside each voxel, relative to the voxel's centre.

        A binary grid keeps only *which* voxels a surface crosses; a depth camera measures
        *where* it crosses them, to a fraction of a voxel. Keeping the points' mean
        position per voxel alongside the occupancy is the per-voxel point feature of
        VoxelNet (Zhou and Tuzel 2018, "VoxelNet: End-to-end learning for point cloud based
        3D object detection", Sec. 2.1.1, offsets to the voxel's centroid), reduced to the
        mean.

        Parameters
        ----------
        points : (N, 3) float
            Camera-frame points; those outside the grid are dropped.

        Returns
        -------
        (3, dim, dim, dim) float32
            ``[x, y, z]`` offset of the mean point from the voxel centre, in voxels (within
            [-0.5, 0.5)); 0 in voxels without a point.

        Examples
        --------
        >>> g = VoxelGrid(center=np.zeros(3), voxel_size=0.01)
        >>> off = g.point_offsets([[0.001, 0.0, -0.02], [0.003, 0.0, -0.02]])
        >>> off[:, 20, 20, 16].astype(float).round(2).tolist()
        [-0.3, -0.5, -0.5]
        """
        pts = _as_points(points)
        idx, inside = self.points_to_indices(pts, return_mask=True)
        idx, pts = idx[inside], pts[inside]
        flat = np.ravel_multi_index(idx.T, self.shape)
        count = np.bincount(flat, minlength=self.dim ** 3)
        local = (pts - self.origin) / self.voxel_size - idx - 0.5
        out = np.stack([np.bincount(flat, weights=local[:, k], minlength=self.dim ** 3)
                        for k in range(3)])
        out /= np.maximum(count, 1)
        return out.reshape((3,) + self.shape).astype(np.float32)

    def occupied_points(self, occupancy) -> np.ndarray:
        """Centres of the occupied voxels of a ``(dim, dim, dim)`` occupancy."""
        occ = np.asarray(occupancy)
        if occ.shape != self.shape:
            raise InputError(f"occupancy must have shape {self.shape}; got {occ.shape}")
        return self.indices_to_points(np.argwhere(occ))

    # ------------------------------------------------------------------ serialisation
    def to_dict(self) -> dict:
        return {"center": self.center.tolist(), "voxel_size": self.voxel_size,
                "dim": self.dim, "anchor": list(self.anchor)}

    @classmethod
    def from_dict(cls, d: dict) -> "VoxelGrid":
        return cls(center=np.asarray(d["center"]), voxel_size=float(d["voxel_size"]),
                   dim=int(d.get("dim", GRID_DIM)), anchor=tuple(d.get("anchor", ANCHOR)))


def pack(occupancy: np.ndarray) -> np.ndarray:
    """Pack a bool grid to bytes (``numpy.packbits`` over the flattened C-order grid)."""
    return np.packbits(np.asarray(occupancy, dtype=bool).reshape(-1))


def unpack(packed: np.ndarray, dim: int = GRID_DIM) -> np.ndarray:
    """Inverse of :func:`pack`."""
    n = dim ** 3
    return np.unpackbits(np.asarray(packed, dtype=np.uint8), count=n).astype(bool).reshape(dim, dim, dim)

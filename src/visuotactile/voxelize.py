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
voxel centres.  "Passes through" is decided exactly, by a triangle-box overlap test
(:func:`triangle_box_overlap`), so a voxel that a face clips by a sliver is occupied, as the
paper's rule says, whatever the triangulation.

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

__all__ = ["TRUTH_VOXELISER", "solid_occupancy", "winding_number", "WindingNumbers",
           "surface_voxels", "triangle_box_overlap", "inside"]


#: how the ground truth's surface voxels are found, recorded in every triplet file's build
#: configuration: ``"exact"``, by triangle-box overlap (:func:`surface_voxels`). Files built
#: before it lack the key and read as ``"lattice"`` (lattice points half a voxel apart),
#: whose truth misses the voxels a face clips by a sliver.
TRUTH_VOXELISER = "exact"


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


class WindingNumbers:
    """Winding numbers of one mesh at any pose, its hierarchy built once (libigl).

    :func:`winding_number` rebuilds libigl's Barnes-Hut hierarchy of the triangles at every
    call: some 20 to 30 ms on a 16k-face scan, most of the cost of a view's ground truth,
    since the region trick of :func:`solid_occupancy` asks only a few hundred points.  The
    winding number is invariant under rigid motions, so the hierarchy is built once in the
    mesh's own frame and every view's queries are mapped back into it.  The hierarchy's
    far-field expansion is the same approximation as :func:`winding_number`'s; only its cells
    differ (they follow the mesh's axes, not the posed mesh's), which moves the value by at
    most about 0.01, so a thresholded answer can differ only at points within that of the
    1/2 level set.  Over 192 views of the 64 YCB meshes (12 million voxel centres), one
    answer changed, on a voxel the surface crosses, which the ground truth marks occupied
    either way.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The object in its own frame.

    Examples
    --------
    >>> import numpy as np, trimesh
    >>> w = WindingNumbers(trimesh.creation.box((0.1, 0.1, 0.1)))
    >>> pose = np.eye(4); pose[:3, 3] = (1.0, 0.0, 0.0)       # the box moved 1 m along x
    >>> np.round(w([[1.0, 0.0, 0.0], [0.0, 0.0, 0.0]], pose), 3).tolist()
    [1.0, 0.0]
    """

    def __init__(self, mesh: trimesh.Trimesh):
        import igl  # imported here: only voxelisation needs libigl

        self._bvh = igl.FastWindingNumberBVH()
        self._bvh.init(np.ascontiguousarray(mesh.vertices, dtype=np.float64),
                       np.ascontiguousarray(mesh.faces, dtype=np.int64))

    def __call__(self, queries, pose=None) -> np.ndarray:
        """Winding numbers at ``queries``, given in the frame ``pose`` (mesh to that frame) maps to.

        Parameters
        ----------
        queries : (Q, 3) float
        pose : (4, 4) float, optional
            Rigid transform from the mesh's frame to the queries' frame; identity if omitted.

        Returns
        -------
        (Q,) float
        """
        q = np.asarray(queries, dtype=np.float64).reshape(-1, 3)
        if len(q) == 0:
            return np.zeros(0)
        if pose is not None:
            T = np.asarray(pose, dtype=np.float64)
            q = (q - T[:3, 3]) @ T[:3, :3]
        return np.asarray(self._bvh.winding_number(np.ascontiguousarray(q)))


def inside(mesh: trimesh.Trimesh, queries, threshold: float = 0.5) -> np.ndarray:
    """Robust inside test: winding number at or above ``threshold``.

    Orientation-agnostic: a mesh whose faces all point inwards has winding number -1
    inside, so the absolute value is thresholded.
    """
    return np.abs(winding_number(mesh, queries)) >= threshold


def triangle_box_overlap(triangles, centres, half: float = 0.5,
                         margin: float = 1e-9) -> np.ndarray:
    """Whether triangles overlap axis-aligned cubes, pair by pair (exact).

    The separating-axis test of Akenine-Moeller 2001 ("Fast 3D triangle-box overlap
    testing", Journal of Graphics Tools 6(1)): a triangle and a box are disjoint exactly
    when their projections are disjoint on one of 13 axes, the box's three face normals,
    the triangle's normal and the nine cross products of a box axis with a triangle edge.
    Written here because neither trimesh nor libigl exposes it vectorised.

    Parameters
    ----------
    triangles : (P, 3, 3) float
        One triangle per pair.
    centres : (P, 3) float
        The cube of each pair, by its centre.
    half : float
        Half the cubes' side.
    margin : float
        Overlap thinner than this (in the units of the coordinates) counts as none, so a face lying
        exactly on the border of two cubes overlaps neither of them (it cuts no volume off
        either) instead of both.

    Returns
    -------
    (P,) bool

    Examples
    --------
    >>> import numpy as np
    >>> tri = np.array([[[0.9, 0.9, 0.0], [2.0, 0.9, 0.0], [0.9, 2.0, 0.0]]])
    >>> triangle_box_overlap(tri, np.zeros((1, 3))).tolist()   # misses the unit cube's corner
    [False]
    >>> triangle_box_overlap(tri - 0.45, np.zeros((1, 3))).tolist()   # clips it
    [True]
    """
    v = np.asarray(triangles, dtype=np.float64) - np.asarray(centres, dtype=np.float64)[:, None]
    r_box = half - margin
    # (P,) coordinates of each vertex: elementwise minima and maxima of three columns are
    # several times faster than reductions over a short axis
    (x0, y0, z0), (x1, y1, z1), (x2, y2, z2) = (v[:, k].T for k in range(3))

    def disjoint(p0, p1, p2, r):
        lo = np.minimum(np.minimum(p0, p1), p2)
        hi = np.maximum(np.maximum(p0, p1), p2)
        return (lo >= r) | (hi <= -r)

    # the box's face normals: the triangle's bounding box against the cube
    separated = (disjoint(x0, x1, x2, r_box) | disjoint(y0, y1, y2, r_box)
                 | disjoint(z0, z1, z2, r_box))
    e = [(x1 - x0, y1 - y0, z1 - z0), (x2 - x1, y2 - y1, z2 - z1), (x0 - x2, y0 - y2, z0 - z2)]
    # the triangle's normal
    nx = e[0][1] * e[1][2] - e[0][2] * e[1][1]
    ny = e[0][2] * e[1][0] - e[0][0] * e[1][2]
    nz = e[0][0] * e[1][1] - e[0][1] * e[1][0]
    d = nx * x0 + ny * y0 + nz * z0
    r = r_box * (np.abs(nx) + np.abs(ny) + np.abs(nz))
    separated |= (np.abs(d) >= r) & (r > 0)
    # box axis x edge: for axis x the projection of a vertex is (0, -ez, ey) . v, and so on;
    # a zero axis (an edge along a box axis) separates nothing, hence the r > 0
    for ex, ey, ez in e:
        for ax in range(3):
            if ax == 0:
                p0, p1, p2 = (ez * y0 - ey * z0, ez * y1 - ey * z1, ez * y2 - ey * z2)
                r = r_box * (np.abs(ey) + np.abs(ez))
            elif ax == 1:
                p0, p1, p2 = (ex * z0 - ez * x0, ex * z1 - ez * x1, ex * z2 - ez * x2)
                r = r_box * (np.abs(ex) + np.abs(ez))
            else:
                p0, p1, p2 = (ey * x0 - ex * y0, ey * x1 - ex * y1, ey * x2 - ex * y2)
                r = r_box * (np.abs(ex) + np.abs(ey))
            separated |= disjoint(p0, p1, p2, r) & (r > 0)
    return ~separated


def surface_voxels(mesh: trimesh.Trimesh, grid: VoxelGrid, chunk: int = 1_000_000) -> np.ndarray:
    """Voxels the surface passes through, exactly.

    Each triangle is tested against every voxel of its bounding box with
    :func:`triangle_box_overlap`, after a cheap cut that drops the voxels whose centre lies
    further from the triangle's plane than the voxel's half diagonal.  An earlier version
    covered the surface with lattice points half a voxel apart and marked the voxels they
    fell in; that misses every voxel a face only clips by a sliver, about 135 of the 8,700
    occupied voxels of a typical view of the geometric shapes, where large slanted faces
    clip many voxel corners.  Which slivers it missed depended on the triangulation, not on
    the shape, so the ground truth carried noise no completion could predict.

    Two shortcuts give the same answer faster (3x on the YCB scans, whose triangles are
    smaller than a voxel): a voxel that holds a triangle's corner is marked at once, and a
    triangle-voxel pair is tested only if its voxel is not marked yet.

    Parameters
    ----------
    mesh : trimesh.Trimesh
    grid : VoxelGrid
    chunk : int
        Triangle-voxel pairs tested at a time (bounds the memory).

    Returns
    -------
    (dim, dim, dim) bool
    """
    occ = np.zeros(grid.shape, dtype=bool)
    # in voxel units: voxel (i, j, k) spans [i, i + 1) on each axis
    # (the vertices first, then gathered: the same numbers as the triangles' corners
    # converted, with a third of the arithmetic and none of trimesh's cache)
    vertices = (np.asarray(mesh.vertices, dtype=np.float64) - grid.origin) / grid.voxel_size
    tri = vertices[np.asarray(mesh.faces)]
    # minima and maxima of the three vertices as elementwise operations: several times
    # faster than numpy's reductions over a short axis
    tmin = np.minimum(np.minimum(tri[:, 0], tri[:, 1]), tri[:, 2])
    tmax = np.maximum(np.maximum(tri[:, 0], tri[:, 1]), tri[:, 2])
    lo = np.floor(tmin).astype(np.int64)
    hi = np.floor(tmax).astype(np.int64)
    keep = ((hi[:, 0] >= 0) & (hi[:, 1] >= 0) & (hi[:, 2] >= 0)
            & (lo[:, 0] < grid.dim) & (lo[:, 1] < grid.dim) & (lo[:, 2] < grid.dim))
    # A voxel that holds a triangle's corner strictly inside overlaps that triangle: no
    # axis can separate them (the test below would say so too).  On a scan with
    # millimetre triangles the corners mark most of the surface's voxels, so only pairs
    # whose voxel is not marked yet are built and tested, and a triangle inside one voxel
    # needs no pair at all.  "Strictly": farther than the test's margin (and a rounding
    # allowance) from the voxel's faces, so the answer is exactly the test's.
    inset = 1e-9 + 1e-6
    corners = tri.reshape(-1, 3)
    cell = np.floor(corners)
    inner = ((corners - cell > inset) & (cell + 1 - corners > inset)
             & (cell >= 0) & (cell < grid.dim))
    c = cell[inner[:, 0] & inner[:, 1] & inner[:, 2]].astype(np.int64)
    occ_flat = occ.reshape(-1)                  # a view: marking it marks occ
    occ_flat[(c[:, 0] * grid.dim + c[:, 1]) * grid.dim + c[:, 2]] = True
    inner = (lo == hi) & (tmin - lo > inset) & (lo + 1 - tmax > inset)
    keep &= ~(inner[:, 0] & inner[:, 1] & inner[:, 2])
    tri, lo, hi = tri[keep], np.clip(lo[keep], 0, grid.dim - 1), np.clip(hi[keep], 0, grid.dim - 1)
    if len(tri) == 0:
        return occ
    extent = hi - lo + 1
    counts = extent.prod(axis=1)
    normal = np.cross(tri[:, 1] - tri[:, 0], tri[:, 2] - tri[:, 0])
    norm = np.linalg.norm(normal, axis=1)
    cum = np.cumsum(counts)
    start = 0
    while start < len(tri):
        # the next run of triangles whose candidate pairs fit in one chunk (at least one)
        stop = max(int(np.searchsorted(cum, cum[start] - counts[start] + chunk, side="right")),
                   start + 1)
        sel = np.arange(start, stop)
        start = stop
        owner = np.repeat(sel, counts[sel])
        local = np.arange(len(owner)) - np.repeat(np.cumsum(counts[sel]) - counts[sel], counts[sel])
        # each pair's voxel, one coordinate at a time and as a flat index: the voxels
        # already marked are dropped before anything else is computed for them
        ex = extent[owner]
        ez, eyz = ex[:, 2], ex[:, 1] * ex[:, 2]
        i = local // eyz
        j = (local - i * eyz) // ez
        k = local - i * eyz - j * ez
        cx, cy, cz = lo[owner, 0] + i, lo[owner, 1] + j, lo[owner, 2] + k
        flat = (cx * grid.dim + cy) * grid.dim + cz
        # a pair whose voxel is already marked (by a triangle inside it, or an earlier
        # chunk) cannot change the answer: occupancy only ever turns on
        todo = ~occ_flat[flat]
        owner, flat = owner[todo], flat[todo]
        centre = np.stack([cx[todo], cy[todo], cz[todo]], axis=1) + 0.5
        dist = np.abs(np.einsum("pd,pd->p", centre - tri[owner, 0], normal[owner]))
        near = dist <= (np.sqrt(3) / 2) * norm[owner] + 1e-12
        owner, flat, centre = owner[near], flat[near], centre[near]
        hit = triangle_box_overlap(tri[owner], centre)
        occ_flat[flat[hit]] = True
    return occ


def solid_occupancy(mesh: trimesh.Trimesh, grid: VoxelGrid, mode: str = "intersects",
                    samples_per_region: int = 24, seed: int = 0, winding=None) -> np.ndarray:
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
    winding : callable, optional
        ``points (Q, 3) in the grid's frame -> winding numbers (Q,)`` of ``mesh``, e.g. a
        :class:`WindingNumbers` built once for the object and called with the view's pose;
        :func:`winding_number` of ``mesh`` if omitted.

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
    def is_inside(flat_indices):
        points = _flat_centres(grid, flat_indices)
        if winding is None:
            return inside(mesh, points)
        return np.abs(winding(points)) >= 0.5

    q = np.concatenate([surf_idx, *picks])
    ins = is_inside(q)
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
        occ_flat[m] = is_inside(m)
    occ = occ_flat.reshape(grid.shape)
    if mode == "intersects":
        occ |= surface
    return occ


def _box_overlaps_grid(mesh: trimesh.Trimesh, grid: VoxelGrid) -> bool:
    lo, hi = grid.bounds
    return bool(np.all(mesh.bounds[1] >= lo) and np.all(mesh.bounds[0] <= hi))


def _flat_centres(grid: VoxelGrid, flat_indices) -> np.ndarray:
    return grid.indices_to_points(np.stack(np.unravel_index(flat_indices, grid.shape), axis=1))

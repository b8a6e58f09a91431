"""From a 40^3 occupancy-probability grid to a mesh in the camera frame.

Three extractors, selected by name through :func:`extract_surface`:

``"marching-cubes"``
    Marching cubes (Lorensen and Cline 1987, scikit-image's implementation) on the 40^3
    probabilities at 0.5: the plain baseline.
``"varley2017"``
    An approximation of the post-processing of Varley et al. 2017 ("Shape Completion
    Enabled Robotic Grasping", the authors' Mesh_Reconstruction code; docs/architecture.md,
    section 5), which Watkins-Valls et al. 2019 reused: see :mod:`.meshrecon` (registered
    when :mod:`visuotactile.completion` is imported).
``"carved"`` (the default, ours)
    The probabilities are upsampled, eroded by the half voxel that the "voxel intersects the
    object" ground truth inflates every surface by (parts too thin to survive an erosion
    are left as they are), and then bounded by what the depth view proves (:mod:`.carving`):
    free in front of the observed surface and outside the silhouette, solid on and just
    behind it, solid at each touch. Marching cubes at 0.5 then passes the surface through
    the observed points to sub-voxel accuracy, keeps the lateral outline of the silhouette,
    and leaves the unseen back to the network. Small detached blobs holding no observed
    point or touch are dropped, and the mesh is Taubin-smoothed (Taubin 1995, "A signal
    processing approach to fair surface design"), which removes the marching-cubes terraces
    without shrinking the shape the way plain Laplacian smoothing does. A noisy camera's
    silhouette, which loses the object's outline, is widened first (:mod:`.noise`); in a
    scene, nothing hidden behind another object is carved and nothing below the table
    survives (:func:`.carving.occluder_depth`, :func:`.carving.support_bounds`).

Every mesh is closed: the sampled volume is padded with empty samples before marching cubes.
"""
from __future__ import annotations

from typing import Callable

import numpy as np
import trimesh
from scipy import ndimage, sparse
from skimage import measure

from ..errors import InputError
from ..grid import VoxelGrid
from .base import Stopwatch
from .carving import (depth_image, observation_bounds, occluder_depth, smooth_depth,
                      support_bounds, sweep_bounds, touch_bounds)
from .noise import depth_noise, silhouette_margin as noisy_margin
from .noise import depth_smoothing as noisy_smoothing

__all__ = ["SURFACES", "register_surface", "check_probabilities", "extract_surface", "marching_cubes", "sample_implicit", "upsample_linear",
           "erode_thick", "umbrella_operator", "marching_cubes_surface",
           "carved_surface", "keep_large_components"]

#: field values below which the carved extractor does not look up the depth view
CARVE_FLOOR = 0.2

#: registry: surface extractor name -> function
SURFACES: dict[str, Callable[..., trimesh.Trimesh]] = {}


def register_surface(name: str):
    """Decorator: register a surface extractor ``(probabilities, grid, depth, tactile,
    **options) -> trimesh.Trimesh`` under ``name`` in :data:`SURFACES`."""
    def deco(func):
        SURFACES[name] = func
        return func
    return deco


def marching_cubes(volume, origin, spacing: float, level: float = 0.5) -> trimesh.Trimesh:
    """Closed marching-cubes surface of a sampled field, in metres.

    Parameters
    ----------
    volume : (n_x, n_y, n_z) float or bool
        Field sampled on an axis-aligned grid, larger inside the object.
    origin : (3,) float
        Position (metres) of sample ``[0, 0, 0]``; for a :class:`VoxelGrid` occupancy that is
        the centre of voxel ``(0, 0, 0)``, ``grid.origin + grid.voxel_size / 2``.
    spacing : float
        Distance between samples (metres).
    level : float
        Iso-value of the surface.

    Returns
    -------
    trimesh.Trimesh
        Outward-facing, watertight (the field is padded with a layer below ``level``);
        empty when the field never crosses ``level``.
    """
    vol = np.asarray(volume, dtype=np.float32)
    if vol.ndim != 3:
        raise InputError(f"marching cubes needs a 3D field; got shape {vol.shape}")
    if vol.size == 0 or vol.max() <= level:
        return trimesh.Trimesh()
    # Padding with a value below the level closes the surface where the object reaches the
    # edge of the sampled box; for an occupancy (level in (0, 1)) a zero pad puts that
    # closing face on the box's boundary, half a sample beyond the last sample.
    padded = np.pad(vol, 1, mode="constant", constant_values=0.0 if level > 0 else level - 1.0)
    verts, faces, _, _ = measure.marching_cubes(padded, level=level, allow_degenerate=False)
    verts = (verts - 1.0) * spacing + np.asarray(origin, dtype=np.float64)
    # scikit-image orients triangles towards increasing values (the inside); flip them so the
    # normals point out and the volume comes out positive.
    # process=False: the vertices are already shared and unique; merging them again costs
    # a sort of all of them
    return trimesh.Trimesh(verts, faces[:, ::-1], process=False)


def upsample_linear(volume, factor: int) -> np.ndarray:
    """Trilinear upsampling of a voxel array, each voxel split into ``factor^3``.

    Sample k of the result sits at ``(k + 0.5) / factor`` voxel widths, i.e. the voxel
    centres of the finer grid covering the same box (``scipy.ndimage.zoom`` with
    ``grid_mode=True``, ``order=1``, ``mode="nearest"`` gives the same numbers, several times
    slower: it goes through its general spline machinery; this is three separable passes).

    Parameters
    ----------
    volume : (n_x, n_y, n_z) float
    factor : int

    Returns
    -------
    (factor n_x, factor n_y, factor n_z) float32
    """
    out = np.asarray(volume, dtype=np.float32)
    if factor == 1:
        return out.copy()
    for axis in range(3):
        n = out.shape[axis]
        # fractional coarse coordinate of each fine sample, clamped at the edges ("nearest")
        t = np.clip((np.arange(n * factor) + 0.5) / factor - 0.5, 0.0, n - 1.0)
        i0 = np.minimum(np.floor(t).astype(np.int64), max(n - 2, 0))
        w = (t - i0).astype(np.float32)
        i1 = np.minimum(i0 + 1, n - 1)
        shape = [1, 1, 1]
        shape[axis] = -1
        w = w.reshape(shape)
        out = np.take(out, i0, axis=axis) * (1 - w) + np.take(out, i1, axis=axis) * w
    return out


def sample_implicit(func, axes, factor: int = 3) -> np.ndarray:
    """Sample an implicit function on a grid, exactly wherever its sign can change.

    The function is evaluated on every ``factor``-th sample first; the coarse cells whose
    corners disagree in sign (where the zero level passes) are then evaluated at all their
    samples, and every other sample takes the value of its nearest coarse sample, whose sign
    it shares. Marching cubes at 0 then sees exact values wherever it places a vertex, at
    a fraction of the cost of a full evaluation (about ``3 / factor^2`` of it for a smooth
    surface). Features that fit between two coarse samples can be missed.

    Parameters
    ----------
    func : callable
        ``func((Q, 3) points) -> (Q,) values``.
    axes : tuple of three 1-D float arrays
        Sample coordinates along x, y, z.
    factor : int
        Coarse step in samples.

    Returns
    -------
    (n_x, n_y, n_z) float
    """
    n = [len(a) for a in axes]
    # coarse nodes: every `factor`-th sample and the last one
    nodes = [np.unique(np.r_[np.arange(0, m, factor), m - 1]) for m in n]
    C = np.meshgrid(*[a[i] for a, i in zip(axes, nodes)], indexing="ij")
    coarse = np.asarray(func(np.stack([c.ravel() for c in C], 1))).reshape(C[0].shape)
    pos = coarse > 0
    shape = tuple(len(i) - 1 for i in nodes)
    cells = np.zeros(shape, dtype=bool)
    for dx, dy, dz in np.ndindex(2, 2, 2):
        cells |= pos[dx:dx + shape[0], dy:dy + shape[1], dz:dz + shape[2]] != pos[:-1, :-1, :-1]
    # A sample belongs to the cell above it and, when it is a coarse node, to the one below
    # too; it is evaluated exactly if either is marked.
    above = [np.clip(np.searchsorted(i, np.arange(m), side="right") - 1, 0, len(i) - 2)
             for i, m in zip(nodes, n)]
    below = [np.clip(np.searchsorted(i, np.arange(m), side="left") - 1, 0, len(i) - 2)
             for i, m in zip(nodes, n)]
    exact = np.zeros(n, dtype=bool)
    for pick in np.ndindex(2, 2, 2):
        exact |= cells[np.ix_(*[(above, below)[p][a] for a, p in enumerate(pick)])]
    nearest = [np.abs(np.arange(m)[:, None] - i[None]).argmin(axis=1) for i, m in zip(nodes, n)]
    field = coarse[np.ix_(*nearest)]
    idx = np.nonzero(exact)
    if len(idx[0]):
        field[idx] = func(np.stack([axes[a][idx[a]] for a in range(3)], 1))
    return field


def umbrella_operator(mesh: trimesh.Trimesh) -> sparse.csr_matrix:
    """The uniform ("umbrella") Laplacian: each vertex's row averages its neighbours.

    ``trimesh.smoothing.laplacian_calculation`` counts an edge shared by more than two faces
    (which marching cubes makes where voxels touch only along an edge) twice in the row
    sum but once in the row, so the row sums to less than one and smoothing drags such
    vertices towards the frame's origin. Here the neighbours come from the unique edges.

    Parameters
    ----------
    mesh : trimesh.Trimesh

    Returns
    -------
    (V, V) scipy.sparse.csr_matrix
        Rows sum to one (isolated vertices keep themselves).
    """
    n = len(mesh.vertices)
    f = np.asarray(mesh.faces, dtype=np.int64)
    # both directions of every face edge; the sparse constructor merges repeats, and setting
    # the merged entries to one counts each neighbour once however many faces share the edge
    rows = np.concatenate([f[:, 0], f[:, 1], f[:, 2], f[:, 1], f[:, 2], f[:, 0]])
    cols = np.concatenate([f[:, 1], f[:, 2], f[:, 0], f[:, 0], f[:, 1], f[:, 2]])
    A = sparse.csr_matrix((np.ones(len(rows)), (rows, cols)), shape=(n, n))
    A.sum_duplicates()
    A.data[:] = 1.0
    degree = np.diff(A.indptr)
    # vertices without a neighbour keep themselves
    A = A + sparse.diags((degree == 0).astype(float))
    return sparse.diags(1.0 / np.maximum(degree, 1)) @ A


def erode_thick(field: np.ndarray, radius: float) -> np.ndarray:
    """Grey erosion of a field by a ball, except where it would erase a thin part entirely.

    Parameters
    ----------
    field : (n_x, n_y, n_z) float
        Occupancy-like field, solid above 0.5.
    radius : float
        Ball radius in samples.

    Returns
    -------
    (n_x, n_y, n_z) float
        The eroded field where the solid survives erosion (its surface moves in by
        ``radius``), the original field on parts thinner than ``2 radius``, which an erosion
        would remove rather than trim.
    """
    k = int(np.ceil(radius))
    if radius < np.sqrt(2.0):
        # the ball holds just the six neighbours: the minimum over it is the minimum of
        # three 1-D minimum filters, several times faster than a general grey erosion
        eroded = np.minimum.reduce([ndimage.minimum_filter1d(field, 3, axis=a) for a in range(3)])
    else:
        ax = np.arange(-k, k + 1)
        ball = np.sum(np.stack(np.meshgrid(ax, ax, ax, indexing="ij")) ** 2, axis=0) <= radius ** 2 + 1e-9
        eroded = ndimage.grey_erosion(field, footprint=ball)
    solid = field > 0.5
    # the part of the solid within reach of what survives the erosion is only trimmed by it
    # (a cube's reach, so that a box's edges count as trimmed); the rest is thin and keeps
    # its original values
    opened = ndimage.maximum_filter(eroded > 0.5, size=2 * k + 1) & solid
    thin = solid & ~opened
    return np.where(thin, field, eroded)


def keep_large_components(occupied: np.ndarray, min_fraction: float, keep=None) -> np.ndarray:
    """Drop connected blobs much smaller than the largest one.

    Parameters
    ----------
    occupied : bool array
    min_fraction : float
        Components with fewer voxels than this fraction of the largest are removed.
    keep : bool array, optional
        Components touching a True voxel here are kept whatever their size (evidence).

    Returns
    -------
    bool array
        The components kept.
    """
    labels, n = ndimage.label(occupied)
    if n <= 1:
        return occupied
    sizes = np.bincount(labels.ravel())
    sizes[0] = 0
    wanted = sizes >= min_fraction * sizes.max()
    if keep is not None:
        wanted[np.unique(labels[keep & occupied])] = True
    wanted[0] = False
    return wanted[labels]


def check_probabilities(probabilities, grid: VoxelGrid, level: float) -> np.ndarray:
    """The probabilities as float32, checked against the grid's shape and the level."""
    prob = np.asarray(probabilities, dtype=np.float32)
    if prob.shape != grid.shape:
        raise InputError(f"probabilities must have shape {grid.shape}; got {prob.shape}")
    if not 0.0 < level < 1.0:
        raise InputError(f"the surface level must lie strictly between 0 and 1; got {level}")
    return prob


@register_surface("marching-cubes")
def marching_cubes_surface(probabilities, grid: VoxelGrid, depth=None, tactile=None, *,
                           level: float = 0.5, stopwatch=None) -> trimesh.Trimesh:
    """Marching cubes on the 40^3 probabilities, nothing else (the plain baseline)."""
    check_probabilities(probabilities, grid, level)
    return marching_cubes(probabilities, grid.origin + grid.voxel_size / 2.0, grid.voxel_size, level)


def _pixels_or_auto(name: str, value):
    """``value`` as a number of pixels >= 0, or ``"auto"``; else :class:`InputError`."""
    if isinstance(value, str) and value == "auto":
        return value
    try:
        pixels = float(value)
    except (TypeError, ValueError):
        pixels = float("nan")
    if isinstance(value, str) or not pixels >= 0:
        raise InputError(f"{name} must be a number of pixels >= 0 or 'auto'; got {value!r}")
    return pixels


@register_surface("carved")
def carved_surface(probabilities, grid: VoxelGrid, depth=None, tactile=None, *,
                   level: float = 0.5, upsample: int = 2, order: int = 1, erode: float = 0.5,
                   slab: float = 0.5, touch_radius: float = 0.5, silhouette: bool = True,
                   min_component: float = 0.1, smooth_iterations: int = 5,
                   free_space=(), free_space_margin: float = 0.0,
                   occluders=None, support_plane=None, silhouette_margin="auto",
                   depth_smoothing=0.0, stopwatch=None) -> trimesh.Trimesh:
    """Our extractor: the network's field, bounded by the depth view and the touches.

    Parameters
    ----------
    probabilities : (40, 40, 40) float
        Network output on ``grid``.
    grid : VoxelGrid
    depth : (N, 3) float, optional
        The observed cloud (camera frame, the camera at the origin). Without it this is
        upsampled marching cubes with erosion and smoothing.
    tactile : (K, 3) float, optional
        Contacts; a ball of ``touch_radius`` voxels around each is forced solid.
    level : float
        Iso-value of the network's field.
    upsample : int
        Samples per voxel along each axis for the constraints and marching cubes.
    order : int
        Spline order of the upsampling (1 trilinear, 3 cubic).
    erode : float
        Voxels by which the network's surface is moved inwards before the constraints. The
        ground truth counts a voxel occupied when the object merely intersects it, which
        puts the 0.5 level half a voxel outside the true surface on average.
    slab : float
        Voxels behind the observed surface forced solid.
    touch_radius : float
        Radius in voxels of the solid ball at each touch.
    silhouette : bool
        Carve everything outside the view's silhouette.
    min_component : float
        Drop connected blobs smaller than this fraction of the largest unless they hold an
        observed point or a touch (0 keeps all).
    smooth_iterations : int
        Taubin smoothing passes (0: none).
    occluders : (M, 3) float, optional
        The rest of the scene the camera saw (camera frame): behind these points the
        silhouette carves nothing (:func:`.carving.occluder_depth`), so an object partly
        hidden by another keeps its hidden part.
    support_plane : (4,) float, optional
        The plane the object stands on, ``n . p + d = 0`` with ``n`` towards the camera
        (:func:`visuotactile.segmentation.segment_scene`): the field is carved below it.
    silhouette_margin : float or "auto"
        Pixels by which the silhouette is widened before it carves. ``"auto"``: 0 for a
        clean camera's cloud, :data:`.noise.NOISY_MARGIN` for a noisy one (whose outline
        pixels go missing; :func:`.noise.silhouette_margin`).
    depth_smoothing : float or "auto"
        Pixels (a Gaussian's sigma) over which the observed depth is smoothed along its
        surfaces before it bounds the field (:func:`.carving.smooth_depth`, neighbours
        within :data:`.noise.SMOOTHING_RANGE` noise sigmas in depth). ``"auto"``: none for
        a clean camera's cloud, :data:`.noise.NOISY_SMOOTHING` for a noisy one
        (:func:`.noise.depth_smoothing`); 0 (the default): none.  On Kinect views of the
        held-out YCB meshes ``"auto"`` raises the mesh Jaccard at 80^3 by 0.005 on nearly
        every view and the mean Hausdorff distance by 0.02 to 0.04 mm
        (docs/results/completion/live_grade.md): a trade, so it is not the default.
    free_space : sequence of HandSweep, optional
        The guarded moves that made the touches, camera frame
        (:class:`visuotactile.sensing.free_space.HandSweep`): the field is carved where the
        hand swept before it touched (:func:`.carving.sweep_bounds`).
    free_space_margin : float
        Metres by which that volume is shrunk first: how far the hand's pose may be off in
        the camera's frame.
    stopwatch : Stopwatch, optional
        Receives the time of each stage.

    Returns
    -------
    trimesh.Trimesh
        Camera frame, metres.
    """
    sw = stopwatch or Stopwatch()
    prob = check_probabilities(probabilities, grid, level)
    if upsample < 1 or int(upsample) != upsample:
        raise InputError(f"upsample must be a positive integer; got {upsample}")
    u = int(upsample)
    h = grid.voxel_size / u
    with sw("upsample"):
        # Work only on the box that can hold the surface: where the network or the evidence
        # puts matter, plus a margin for the ramps.
        mask = prob > 0.5 * level
        for pts in (depth, tactile):
            if pts is not None and len(pts):
                idx = grid.points_to_indices(pts)
                mask[idx[:, 0], idx[:, 1], idx[:, 2]] = True
        if not mask.any():
            return trimesh.Trimesh()
        nz = np.nonzero(mask)
        lo = np.maximum(np.array([a.min() for a in nz]) - 2, 0)
        hi = np.minimum(np.array([a.max() for a in nz]) + 3, grid.dim)
        crop = prob[lo[0]:hi[0], lo[1]:hi[1], lo[2]:hi[2]]
        if order == 1:
            field = upsample_linear(crop, u)
        else:
            # fine sample k of a coarse voxel run sits at (k + 0.5) / u voxel widths
            field = ndimage.zoom(crop, u, order=order, mode="nearest", grid_mode=True)
            np.clip(field, 0.0, 1.0, out=field)
        if level != 0.5:
            # piecewise-linear remap of `level` to 0.5, so the constraints' ramps stay valid
            field = np.where(field <= level, 0.5 * field / level,
                             0.5 + 0.5 * (field - level) / (1.0 - level))
        origin = grid.origin + lo * grid.voxel_size + h / 2.0    # centre of fine sample [0, 0, 0]
    with sw("erode"):
        r = erode * u
        if r >= 1:
            field = erode_thick(field, r)
    with sw("carve"):
        width = h
        if depth is not None and len(depth):
            image = depth_image(depth)
            margin = _pixels_or_auto("silhouette_margin", silhouette_margin)
            smoothing = _pixels_or_auto("depth_smoothing", depth_smoothing)
            # the cloud's noise is measured once, and only if an option needs it
            noise = (depth_noise(depth) if "auto" in (margin, smoothing) or smoothing > 0
                     else 0.0)
            if margin == "auto":
                margin = noisy_margin(depth, noise)
            sigma, depth_range = noisy_smoothing(depth, noise, smoothing)
            if sigma > 0:
                image = smooth_depth(image, sigma, depth_range)
            hidden = None
            if occluders is not None and len(np.asarray(occluders).reshape(-1, 3)):
                hidden = occluder_depth(occluders, image,
                                        bounds=np.stack([origin, origin + h * np.array(field.shape)]))
            # Bounding the field matters near the observed surface (where the view forces
            # matter) and where the field is high enough to take part in the surface; samples
            # below CARVE_FLOOR are left as they are, which saves most of the work and moves
            # no surface by more than a sliver of a sample.
            near = np.zeros(field.shape, dtype=bool)
            idx = np.floor((depth - (origin - h / 2.0)) / h).astype(np.int64)
            ok = np.all((idx >= 0) & (idx < field.shape), axis=1)
            near[tuple(idx[ok].T)] = True
            reach = int(np.ceil((slab * grid.voxel_size + width) / h)) + 2
            near = ndimage.maximum_filter(near, size=2 * reach + 1)
            cand = np.nonzero(near | (field > CARVE_FLOOR))
            pts = origin + np.stack(cand, axis=1) * h
            lower, upper = observation_bounds(pts, image, width, slab * grid.voxel_size, silhouette,
                                              occluders=hidden, margin=margin)
            if support_plane is not None:
                upper = np.minimum(upper, support_bounds(pts, support_plane, width))
            field[cand] = np.minimum(np.maximum(field[cand], lower), upper)
        evidence = np.zeros(field.shape, dtype=bool)
        if depth is not None and len(depth):
            evidence[cand] = lower > 0.5
        if tactile is not None and len(tactile):
            forced = touch_bounds(field.shape, origin, h, tactile, touch_radius * grid.voxel_size,
                                  width)
            field = np.maximum(field, forced)
            evidence |= forced > 0.5
        if free_space is not None and len(free_space):
            # the hand swept through here before it touched: nothing is there, whatever
            # the network or a touch's ball says (a ball's outer half lies in the finger)
            cand = np.nonzero(field > CARVE_FLOOR)
            pts = origin + np.stack(cand, axis=1) * h
            field[cand] = np.minimum(field[cand], sweep_bounds(pts, free_space, width,
                                                               free_space_margin))
            evidence &= field > 0.5
        if min_component > 0:
            # detached blobs the network made up; any blob holding an observed point or a
            # touch is real, however small (a fork's tines, a chain's links)
            solid = field > 0.5
            kept = keep_large_components(solid, min_component, keep=evidence)
            field = np.where(solid & ~kept, 0.0, field)
    with sw("marching_cubes"):
        # crop to the solid (plus a sample) first: marching cubes pays for every sample
        solid = field > 0.5
        if not solid.any():
            return trimesh.Trimesh()
        box = [np.nonzero(solid.any(axis=tuple(j for j in range(3) if j != i)))[0] for i in range(3)]
        start = np.array([max(b[0] - 1, 0) for b in box])
        stop = np.array([min(b[-1] + 2, n) for b, n in zip(box, field.shape)])
        field = field[start[0]:stop[0], start[1]:stop[1], start[2]:stop[2]]
        mesh = marching_cubes(field, origin + start * h, h, 0.5)
    with sw("smooth"):
        if smooth_iterations > 0 and len(mesh.faces):
            trimesh.smoothing.filter_taubin(mesh, lamb=0.5, nu=0.53, iterations=smooth_iterations,
                                            laplacian_operator=umbrella_operator(mesh))
    return mesh


def extract_surface(probabilities, grid: VoxelGrid, depth=None, tactile=None,
                    method: str = "carved", **options) -> trimesh.Trimesh:
    """Mesh a network's occupancy probabilities.

    Parameters
    ----------
    probabilities : (40, 40, 40) float
        Occupancy probabilities on ``grid``, indexed ``[x, y, z]``.
    grid : VoxelGrid
        The grid of the depth cloud (camera frame).
    depth : (N, 3) float, optional
        The observed depth cloud, camera frame (used by ``"carved"`` and ``"varley2017"``).
    tactile : (K, 3) float, optional
        Tactile contacts, camera frame.
    method : str
        One of :data:`SURFACES`: ``"carved"`` (default), ``"varley2017"``, ``"marching-cubes"``.
    **options
        Passed to the extractor.

    Returns
    -------
    trimesh.Trimesh
        The surface in the camera frame, metres.
    """
    if method not in SURFACES:
        raise InputError(f"unknown surface extractor {method!r}; expected one of "
                         f"{', '.join(sorted(SURFACES))}")
    return SURFACES[method](probabilities, grid, depth, tactile, **options)

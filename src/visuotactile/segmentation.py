"""From a table-top scene's cloud to one object's cloud: the support plane out, one cluster in.

A robot's depth camera sees the object standing on a table among other things.  The
classical pipeline (Rusu and Cousins 2011, PCL's table-top segmentation) removes the
dominant plane found by RANSAC (Fischler and Bolles 1981) and splits what stands above it
into Euclidean clusters (DBSCAN of Ester et al. 1996 with every point a core point).
The plane fit comes from scikit-learn (``RANSACRegressor``), a well-kept and light
dependency (Open3D has both too, but is a few hundred megabytes with a GUI stack this
package does not need).

The plane is fitted as a function ``a u + b v + c`` of the two coordinates it is least
aligned with (a table seen from above is never parallel to the optical axis), on a random
subset of the points and refined by least squares on its inliers; every point within four
times the inliers' spread of it (between :data:`MIN_HEIGHT` and :data:`PLANE_THRESHOLD`) is
the table.  What lies above the table (on the camera's side) is clustered on a 5 mm grid
(connected components of the cells within :data:`CLUSTER_GAP`, scipy's k-d tree and sparse
graphs) and each point takes its grid cell's label.  Clusters standing over one another's
footprint on the table are one object (its own occlusions split it).  The object is the
cluster nearest the image centre, or the one under a given pixel.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from .errors import InputError

__all__ = ["SceneSegmentation", "segment_scene", "PLANE_THRESHOLD", "MIN_HEIGHT", "CLUSTER_GAP"]

#: points this close to the fitted plane (metres) are the table at most (the RANSAC band)
PLANE_THRESHOLD = 0.008
#: points this close to the refined plane (metres) are the table at least
MIN_HEIGHT = 0.002
#: points farther apart than this (metres) belong to different clusters
CLUSTER_GAP = 0.015
#: fewest points of a cluster that can be an object
MIN_CLUSTER_POINTS = 50
#: the grid the clustering runs on, metres
_CELL = 0.005
#: points the plane is fitted on at most
_FIT_SAMPLES = 4000


@dataclass
class SceneSegmentation:
    """The parts of a table-top scene's cloud.

    Attributes
    ----------
    object_points : (N, 3) float
        The chosen object's points (camera frame).
    object_mask : (P,) bool
        Which points of the input cloud they are.
    plane : (4,) float
        The table ``n . p + d = 0``, ``n`` a unit normal pointing towards the camera.
    labels : (P,) int
        Cluster of every input point (-1: the table or noise).
    n_clusters : int
    warnings : list of str
    points : (P, 3) float
        The scene's cloud as given.
    """

    object_points: np.ndarray
    object_mask: np.ndarray
    plane: np.ndarray
    labels: np.ndarray
    n_clusters: int
    warnings: list
    points: Optional[np.ndarray] = None

    @property
    def occluders(self) -> np.ndarray:
        """Every finite point of the scene but the object's: what may hide part of it."""
        rest = self.points[~self.object_mask]
        return rest[np.isfinite(rest @ np.ones(3))]


def _fit_plane(points: np.ndarray, threshold: float, seed):
    """The dominant plane by RANSAC, refined by least squares on its inliers.

    Returns
    -------
    plane : (4,) float
        ``n . p + d = 0`` with ``n`` a unit normal, the camera (the origin) on its positive side.
    sigma : float
        Robust spread (1.4826 MAD) of the inliers' distances to the refined plane, metres:
        how thick the table looks to this camera (its noise and quantisation).
    """
    from sklearn.linear_model import LinearRegression, RANSACRegressor

    rng = np.random.default_rng(seed)
    sample = points if len(points) <= _FIT_SAMPLES else points[
        np.sort(rng.choice(len(points), _FIT_SAMPLES, replace=False))]
    best = None
    # fit the plane as a function of the coordinates it is least aligned with: a table seen
    # from above is nearly level in the image's vertical (y) or depth (z) direction; x, the
    # image's horizontal, is tried only if neither fits
    for axis in (1, 2, 0):
        if best is not None and best[0] >= 0.5 * len(sample):
            break
        others = [i for i in range(3) if i != axis]
        ransac = RANSACRegressor(LinearRegression(), residual_threshold=threshold,
                                 max_trials=100, random_state=int(rng.integers(2**31)))
        try:
            ransac.fit(sample[:, others], sample[:, axis])
        except ValueError:        # no consensus found on this parameterisation
            continue
        a, b = ransac.estimator_.coef_
        c = ransac.estimator_.intercept_
        n = np.zeros(3)
        n[others[0]], n[others[1]], n[axis] = a, b, -1.0
        norm = np.linalg.norm(n)
        plane = np.r_[n, c] / norm
        count = int((np.abs(sample @ plane[:3] + plane[3]) < threshold).sum())
        if best is None or count > best[0]:
            best = (count, plane)
    if best is None or best[0] < 0.2 * len(sample):
        raise InputError("no support plane found in the scene: fewer than a fifth of the points "
                         "lie on one plane (is the table in view?)")
    plane = best[1]
    # RANSAC's plane is the line through a minimal sample, tilted by that sample's noise; the
    # total least-squares plane of all its inliers (their centroid and smallest principal
    # axis) is the table itself, and the inliers' spread about it says how thick the table
    # looks, which sets how far above it an object begins
    # The band shrinks to three times the spread found, so that a flat object inside the
    # first band (a lid, a plate) stops pulling the plane up after the first pass.
    # Each pass centres the band on the median of the points near the plane (the table's
    # majority, not the midway plane a flat object pulls the fit to).
    refined, band = plane, threshold
    for _ in range(3):
        residual = sample @ refined[:3] + refined[3]
        near = np.abs(residual) < threshold
        if near.sum() < 3:
            break
        inliers = sample[np.abs(residual - np.median(residual[near])) < band]
        if len(inliers) < 3:
            break
        centre = inliers.mean(axis=0)
        normal = np.linalg.svd(inliers - centre, full_matrices=False)[2][2]
        refined = np.r_[normal, -normal @ centre]
        residual = inliers @ refined[:3] + refined[3]
        sigma = 1.4826 * float(np.median(np.abs(residual - np.median(residual))))
        band = max(3.0 * sigma, 0.5 * MIN_HEIGHT)
    if refined[3] < 0:           # the camera (the origin) on the positive side
        refined = -refined
    return refined, sigma


def _components(centres: np.ndarray, gap: float) -> np.ndarray:
    """Label of each point: connected components of the graph joining points within ``gap``.

    This is DBSCAN with ``min_samples=1`` (every point a core point), computed with scipy's
    k-d tree and sparse-graph components, three times faster than scikit-learn's DBSCAN on
    the few thousand cells of a scene.
    """
    from scipy.sparse import coo_matrix
    from scipy.sparse.csgraph import connected_components
    from scipy.spatial import cKDTree

    pairs = cKDTree(centres).query_pairs(gap, output_type="ndarray")
    n = len(centres)
    graph = coo_matrix((np.ones(len(pairs), dtype=np.int8), (pairs[:, 0], pairs[:, 1])),
                       shape=(n, n))
    return connected_components(graph, directed=False)[1]


def _merge_stacked(points: np.ndarray, labels: np.ndarray, n: int, plane: np.ndarray,
                   share: float = 0.5, samples: int = 400) -> np.ndarray:
    """Join clusters one of which stands over the other's footprint on the table.

    The visible surface of one object can fall apart into clusters at its own occlusion
    boundaries: the knob of a lid seen from above is separated from the dome by the stem the
    dome hides.  Two things standing on a table cannot overlap in its plane, so a cluster
    whose points project (along the plane's normal) mostly inside another's footprint (the
    convex hull of its projection) is part of it.

    Returns
    -------
    (n,) int
        The new label of each old one (0 .. m-1, m <= n).
    """
    from scipy.spatial import ConvexHull, QhullError

    normal = plane[:3]
    e1 = np.cross(normal, [1.0, 0.0, 0.0] if abs(normal[0]) < 0.9 else [0.0, 1.0, 0.0])
    e1 /= np.linalg.norm(e1)
    e2 = np.cross(normal, e1)
    rng = np.random.default_rng(0)
    flat, hulls = [], []
    for k in range(n):
        idx = np.flatnonzero(labels == k)
        if len(idx) > samples:
            idx = idx[rng.choice(len(idx), samples, replace=False)]
        xy = np.stack([points[idx] @ e1, points[idx] @ e2], axis=1)
        flat.append(xy)
        try:
            # the hull's facets as half-planes a . x + b <= 0: a point-in-hull test is one
            # matrix product
            hulls.append(ConvexHull(xy).equations)
        except (QhullError, ValueError):       # a degenerate (collinear) footprint
            hulls.append(None)
    parent = list(range(n))

    def root(k):
        while parent[k] != k:
            parent[k] = parent[parent[k]]
            k = parent[k]
        return k

    for i in range(n):
        for j in range(n):
            if i == j or hulls[i] is None:
                continue
            inside = np.all(flat[j] @ hulls[i][:, :2].T + hulls[i][:, 2] <= 1e-9, axis=1)
            if np.mean(inside) >= share:
                parent[root(j)] = root(i)
    roots = np.array([root(k) for k in range(n)])
    return np.unique(roots, return_inverse=True)[1]


def segment_scene(points, pixels=None, image_shape: Optional[tuple] = None,
                  pixel: Optional[tuple] = None, plane_threshold: float = PLANE_THRESHOLD,
                  cluster_gap: float = CLUSTER_GAP, min_points: int = MIN_CLUSTER_POINTS,
                  seed=0) -> SceneSegmentation:
    """The object's points in a cloud of a table-top scene.

    Parameters
    ----------
    points : (P, 3) float
        The scene's cloud, camera optical frame (the camera at the origin), metres.
    pixels : (P, 2) int, optional
        The (row, column) pixel of every point (a cloud from a depth image); with
        ``image_shape`` it lets the object be chosen by image position and an object cut by
        the image border be refused.
    image_shape : (height, width), optional
    pixel : (u, v), optional
        Choose the cluster holding this pixel (column, row) instead of the one nearest the
        image centre.
    plane_threshold : float
        Metres: the widest band about the plane counted as the table. The band actually used
        is four times the table's measured spread (its noise), at least
        :data:`MIN_HEIGHT` and at most this, so that a flat object (a lid, a plate) on a
        clean camera's table is not mistaken for the table.
    cluster_gap : float
        Metres: the gap that splits clusters.
    min_points : int
        Fewest points of an object.
    seed : int
        Seed of the plane fit.

    Returns
    -------
    SceneSegmentation

    Raises
    ------
    InputError
        No plane, nothing above it, no cluster at ``pixel``, or the chosen object touching
        the image border.
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"a scene cloud must be (P, 3); got shape {pts.shape}")
    # a row is finite iff its sum is (a matrix product is ten times faster than
    # isfinite(...).all(axis=1) on a camera's 300,000 points)
    finite = np.isfinite(pts @ np.ones(3))
    n_finite = int(finite.sum())
    if n_finite < 3 * min_points:
        raise InputError(f"the scene has {n_finite} finite points; too few to hold a "
                         "table and an object")
    plane, sigma = _fit_plane(pts if n_finite == len(pts) else pts[finite], plane_threshold,
                              seed)
    band_top = float(np.clip(4.0 * sigma, MIN_HEIGHT, plane_threshold))
    with np.errstate(invalid="ignore"):
        height = pts @ plane[:3] + plane[3]              # > 0 on the camera's side
        above = finite & (height > band_top)
    labels = np.full(len(pts), -1, dtype=np.int64)
    if above.sum() < min_points:
        raise InputError("nothing stands on the table: no cluster of at least "
                         f"{min_points} points above the support plane")
    # cluster the occupied cells of a fine grid, then give every point its cell's label
    above_idx = np.flatnonzero(above)
    cells = np.floor(pts[above_idx] / _CELL).astype(np.int64)
    cells -= cells.min(axis=0)
    span = cells.max(axis=0) + 1
    key = (cells[:, 0] * span[1] + cells[:, 1]) * span[2] + cells[:, 2]
    uniq, inverse = np.unique(key, return_inverse=True)
    centres = (np.stack(np.unravel_index(uniq, tuple(span)), axis=1) + 0.5) * _CELL
    point_labels = _components(centres, cluster_gap)[inverse.ravel()]
    counts = np.bincount(point_labels)
    big = np.flatnonzero(counts >= min_points)
    if not len(big):
        raise InputError(f"no cluster of at least {min_points} points stands on the table")
    remap = np.full(len(counts), -1)
    remap[big] = np.arange(len(big))
    # the labels of the points above the table (the work below stays on these few)
    above_labels = remap[point_labels]
    if len(big) > 1:
        held = above_labels >= 0
        joined = _merge_stacked(pts[above_idx[held]], above_labels[held], len(big), plane)
        above_labels[held] = joined[above_labels[held]]
        big = np.arange(int(joined.max()) + 1)
    labels[above_idx] = above_labels
    warnings = []
    have_pixels = pixels is not None and image_shape is not None
    if have_pixels:
        px = np.asarray(pixels).reshape(-1, 2)
        if len(px) != len(pts):
            raise InputError("pixels must give one (row, column) per point")
    if pixel is not None:
        if not have_pixels:
            raise InputError("choosing the object by pixel needs a cloud from a depth image")
        u, v = (int(x) for x in pixel)
        hit = np.flatnonzero((px[:, 0] == v) & (px[:, 1] == u))
        hit = hit[labels[hit] >= 0] if len(hit) else hit
        if not len(hit):
            # the nearest object point in the image, within a few pixels
            cand = np.flatnonzero(labels >= 0)
            d = np.hypot(px[cand, 0] - v, px[cand, 1] - u)
            if not len(cand) or d.min() > 5:
                raise InputError(f"no object stands at pixel ({u}, {v}): it shows the table or "
                                 "nothing")
            hit = cand[[int(np.argmin(d))]]
        chosen = int(labels[hit[0]])
    else:
        # the cluster nearest the optical axis (the image centre)
        kept = pts[above_idx]
        off_axis = np.hypot(kept[:, 0], kept[:, 1]) / np.linalg.norm(kept, axis=1)
        scores = [np.median(off_axis[above_labels == k]) for k in range(len(big))]
        chosen = int(np.argmin(scores))
    members = above_idx[above_labels == chosen]
    mask = np.zeros(len(pts), dtype=bool)
    mask[members] = True
    # the object's lowest millimetres lie within the table's band: give the cluster back the
    # band points that touch it (a noisy camera's band is wide)
    # (one comparison finds the band: |height - middle| < half-width; NaN heights fail it)
    band = np.flatnonzero(np.abs(height - 0.5 * (band_top + MIN_HEIGHT))
                          < 0.5 * (band_top - MIN_HEIGHT))
    if len(band):
        # only band points beside the object can touch it
        lo, hi = pts[members].min(axis=0) - _CELL, pts[members].max(axis=0) + _CELL
        band = band[np.all((pts[band] >= lo) & (pts[band] <= hi), axis=1)]
    if len(band):
        from scipy.spatial import cKDTree

        d, _ = cKDTree(pts[members]).query(pts[band], distance_upper_bound=_CELL)
        touching = band[np.isfinite(d)]
        mask[touching] = True
        labels[touching] = chosen
        members = np.concatenate([members, touching])
    if have_pixels:
        h, w = image_shape
        rows, cols = px[members, 0], px[members, 1]
        if rows.min() <= 0 or cols.min() <= 0 or rows.max() >= h - 1 or cols.max() >= w - 1:
            raise InputError("the chosen object is cut by the image border; move the camera "
                             "so that the whole object is in view")
    if len(big) > 1:
        warnings.append(f"the scene holds {len(big)} objects on the table; completed the one "
                        + ("at the given pixel" if pixel is not None else
                           "nearest the image centre"))
    return SceneSegmentation(pts[mask], mask, plane, labels, len(big), warnings, pts)

"""From a table-top scene's cloud to one object's cloud: the support plane out, one cluster in.

A robot's depth camera sees the object standing on a table among other things.  The
classical pipeline (Rusu and Cousins 2011, PCL's table-top segmentation) removes the
dominant plane found by RANSAC (Fischler and Bolles 1981) and splits what stands above it
into Euclidean clusters; DBSCAN (Ester et al. 1996) is that clustering with a noise label.
Both come from scikit-learn (``RANSACRegressor``, ``DBSCAN``), a well-kept and light
dependency (Open3D has both too, but is a few hundred megabytes with a GUI stack this
package does not need).

The plane is fitted as a function ``a u + b v + c`` of the two coordinates it is least
aligned with (a table seen from above is never parallel to the optical axis), on a random
subset of the points; every point within :data:`PLANE_THRESHOLD` of it is the table.  What
lies above the table (on the camera's side) is clustered on a 4 mm grid and each point takes
its grid cell's label.  The object is the cluster nearest the image centre, or the one under
a given pixel.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np

from .errors import InputError

__all__ = ["SceneSegmentation", "segment_scene", "PLANE_THRESHOLD", "CLUSTER_GAP"]

#: points this close to the fitted plane (metres) are the table
PLANE_THRESHOLD = 0.008
#: points farther apart than this (metres) belong to different clusters
CLUSTER_GAP = 0.015
#: fewest points of a cluster that can be an object
MIN_CLUSTER_POINTS = 50
#: the grid the clustering runs on, metres
_CELL = 0.004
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
    """

    object_points: np.ndarray
    object_mask: np.ndarray
    plane: np.ndarray
    labels: np.ndarray
    n_clusters: int
    warnings: list


def _fit_plane(points: np.ndarray, threshold: float, seed) -> np.ndarray:
    from sklearn.linear_model import LinearRegression, RANSACRegressor

    rng = np.random.default_rng(seed)
    sample = points if len(points) <= _FIT_SAMPLES else points[
        rng.choice(len(points), _FIT_SAMPLES, replace=False)]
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
    if plane[3] < 0:           # the camera (the origin) on the positive side
        plane = -plane
    return plane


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
    plane_threshold, cluster_gap : float
        Metres: the table's thickness in the fit, the gap that splits clusters.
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
    from sklearn.cluster import DBSCAN

    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"a scene cloud must be (P, 3); got shape {pts.shape}")
    finite = np.isfinite(pts).all(axis=1)
    if finite.sum() < 3 * min_points:
        raise InputError(f"the scene has {int(finite.sum())} finite points; too few to hold a "
                         "table and an object")
    plane = _fit_plane(pts[finite], plane_threshold, seed)
    height = pts @ plane[:3] + plane[3]                  # > 0 on the camera's side
    above = finite & (height > plane_threshold)
    labels = np.full(len(pts), -1, dtype=np.int64)
    if above.sum() < min_points:
        raise InputError("nothing stands on the table: no cluster of at least "
                         f"{min_points} points above the support plane")
    # cluster the occupied cells of a fine grid, then give every point its cell's label
    cells = np.floor(pts[above] / _CELL).astype(np.int64)
    uniq, inverse = np.unique(cells, axis=0, return_inverse=True)
    centres = (uniq + 0.5) * _CELL
    cell_labels = DBSCAN(eps=cluster_gap, min_samples=1).fit_predict(centres)
    point_labels = cell_labels[inverse.ravel()]
    counts = np.bincount(point_labels)
    big = np.flatnonzero(counts >= min_points)
    if not len(big):
        raise InputError(f"no cluster of at least {min_points} points stands on the table")
    remap = np.full(len(counts), -1)
    remap[big] = np.arange(len(big))
    labels[above] = remap[point_labels]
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
        rays = pts / np.linalg.norm(pts, axis=1, keepdims=True)
        off_axis = np.hypot(rays[:, 0], rays[:, 1])
        scores = [np.median(off_axis[labels == k]) for k in range(len(big))]
        chosen = int(np.argmin(scores))
    mask = labels == chosen
    # the object's lowest few millimetres lie within the table's band of the fit: give the
    # cluster back the band points that touch it
    band = np.flatnonzero(finite & (np.abs(height) <= plane_threshold) & (height > 0.002))
    if len(band):
        from scipy.spatial import cKDTree

        d, _ = cKDTree(pts[mask]).query(pts[band], distance_upper_bound=_CELL)
        mask[band[np.isfinite(d)]] = True
        labels[band[np.isfinite(d)]] = chosen
    if have_pixels:
        h, w = image_shape
        rows, cols = px[mask, 0], px[mask, 1]
        if rows.min() <= 0 or cols.min() <= 0 or rows.max() >= h - 1 or cols.max() >= w - 1:
            raise InputError("the chosen object is cut by the image border; move the camera "
                             "so that the whole object is in view")
    if len(big) > 1:
        warnings.append(f"the scene holds {len(big)} objects on the table; completed the one "
                        + ("at the given pixel" if pixel is not None else
                           "nearest the image centre"))
    return SceneSegmentation(pts[mask], mask, plane, labels, len(big), warnings)

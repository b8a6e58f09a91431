"""Depth noise out of a cloud before it is completed: smoothing along each pixel's ray.

A structured-light camera's depth is noisy along the ray (Nguyen, Izadi and Lovell 2012:
about 2 mm at 1 m, 3.5 mm at 1.5 m, for a Kinect) and quantised in steps of a few
millimetres (its disparity is measured in 1/8 pixel), while its rays are nearly exact. The
carved surface (:mod:`.surface`) passes through every observed point, so this noise becomes
bumps and pits as large as the voxels the result is scored on. Averaging each point's depth
with its neighbours' in the image (a Gaussian over the image, and only over neighbours whose
depth is within a few noise levels of its own: the bilateral filter of Tomasi and Manduchi
1998, "Bilateral filtering for gray and color images", with a box range kernel) and moving
the point along its own ray to that depth removes most of the noise and keeps depth edges,
so that an object's outline is not blurred into the space behind it.

Neighbours are found in normalised image coordinates ``(x/z, y/z)`` with scipy's k-d tree,
so no intrinsics are needed and a cloud with lateral noise (its points off the pixel grid)
is handled as well as an organised one. The noise level is measured on the cloud itself,
so a clean cloud is left exactly as it is.
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["depth_noise", "denoise_depth", "NOISE_FLOOR"]

#: a cloud whose measured depth noise is below this (metres) is left untouched
NOISE_FLOOR = 0.0005


def _image_tree(pts):
    ab = pts[:, :2] / pts[:, 2:3]
    tree = cKDTree(ab)
    # the pixel pitch: the median distance to the fourth neighbour (on a pixel grid, the
    # four edge neighbours), robust to points jittered off the grid
    d, _ = tree.query(ab[:: max(1, len(ab) // 2000)], k=5)
    return ab, tree, float(np.median(d[:, 4]))


def depth_noise(points) -> float:
    """Depth noise of a cloud seen from the origin, metres.

    Each point's depth is compared with the median depth of its neighbours within 1.5
    pixels; over the points with a full neighbourhood (away from the outline), the root
    mean square of the central 90 % of these differences (depth edges are the rest) is
    scaled to a Gaussian's sigma. A quantised depth makes most neighbours equal, which is
    why no median of the differences is used.

    Parameters
    ----------
    points : (N, 3) float
        Camera frame, the camera at the origin.

    Returns
    -------
    float
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(pts) < 20:
        return 0.0
    ab, tree, pitch = _image_tree(pts)
    if pitch <= 0:
        return 0.0
    dist, idx = tree.query(ab, k=9, distance_upper_bound=1.5 * pitch)
    full = np.isfinite(dist).sum(axis=1) >= 7
    if full.sum() < 20:
        return 0.0
    z = np.append(pts[:, 2], np.nan)[idx[full]]       # missing neighbours index N: NaN
    d = np.abs(pts[full, 2] - np.nanmedian(z, axis=1))
    d = d[d <= np.percentile(d, 90)]
    # 1.37 turns this spread back into the sigma of Gaussian depth noise (measured on
    # planes with 1 to 5 mm of noise: the central 90 % of a Gaussian has an RMS of 0.63
    # sigma, and a neighbourhood's median is itself noisy)
    return float(1.37 * np.sqrt(np.mean(d ** 2)))


def denoise_depth(points, sigma_px: float = 1.5, noise=None, edge: float = 3.0):
    """Smooth a cloud's depth along its rays, keeping depth edges.

    Parameters
    ----------
    points : (N, 3) float
        Camera frame, the camera at the origin (z > 0).
    sigma_px : float
        Standard deviation of the Gaussian over the image, pixels.
    noise : float, optional
        Depth noise, metres; measured with :func:`depth_noise` when not given.
    edge : float
        Neighbours whose depth differs by more than ``edge`` noise levels (and 2 mm) are
        across a depth edge and left out of the average.

    Returns
    -------
    (N, 3) float
        The points moved along their rays; the input itself when the noise is below
        :data:`NOISE_FLOOR`.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> u, v = np.meshgrid(np.arange(-40, 40), np.arange(-40, 40))
    >>> rays = np.c_[u.ravel() / 500.0, v.ravel() / 500.0, np.ones(u.size)]
    >>> wall = rays * (1.0 + rng.normal(0, 0.003, (u.size, 1)))     # 3 mm noise at 1 m
    >>> float(np.std(denoise_depth(wall)[:, 2])) < 0.001
    True
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if noise is None:
        noise = depth_noise(pts)
    if noise < NOISE_FLOOR or len(pts) < 9:
        return pts
    ab, tree, pitch = _image_tree(pts)
    k = int(min(len(pts), np.ceil(np.pi * (2.5 * sigma_px) ** 2) + 1))
    dist, idx = tree.query(ab, k=k, distance_upper_bound=2.5 * sigma_px * pitch)
    ok = np.isfinite(dist)
    z = np.append(pts[:, 2], 0.0)[idx]
    ok &= np.abs(z - pts[:, 2:3]) <= max(edge * noise, 0.002)
    w = np.where(ok, np.exp(-0.5 * (dist / (sigma_px * pitch)) ** 2), 0.0)
    new_z = (w * z).sum(axis=1) / w.sum(axis=1)          # the point itself has weight 1
    return pts * (new_z / pts[:, 2])[:, None]

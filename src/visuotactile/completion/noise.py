"""How noisy a depth cloud is, measured on the cloud itself.

A structured-light camera's depth is noisy along the ray (Nguyen, Izadi and Lovell 2012:
about 2 mm at 1 m, 3.5 mm at 1.5 m, for a Kinect), quantised in steps of a few millimetres
(its disparity is measured in 1/8 pixel), and missing along an object's outline, where the
projected pattern is not seen. The carved surface (:mod:`.surface`) trusts a clean view's
silhouette exactly; on a noisy camera's view it widens the silhouette by
:data:`NOISY_MARGIN` pixels first, since that view's silhouette is narrower than the
object. On the 12 held-out YCB meshes under Kinect noise (2 views each) this raises the
`cnn`'s mesh Jaccard at 80^3 from 0.548 to 0.608 (0.604 to 0.608 for margins of 1 to 5
pixels; 0.604 with no silhouette at all), while on clean views the silhouette is worth
+0.010 (docs/results/completion/live_grade.md).

The noise level is measured in normalised image coordinates ``(x/z, y/z)`` with scipy's k-d
tree, so no intrinsics are needed and a cloud with lateral noise (its points off the pixel
grid) is measured as well as an organised one.

On request (``carved_surface(..., depth_smoothing="auto")``) the noisy view's depth is
also smoothed along its surfaces before it bounds the field (:func:`depth_smoothing`,
:func:`visuotactile.completion.carving.smooth_depth`): the carved surface passes through
the observed depth, so a Kinect's 2 to 4 mm of noise makes the visible side of the mesh
as rough.  On the 12 held-out YCB meshes under Kinect noise this raises the mesh Jaccard
at 80^3 of both networks by 0.005 to 0.006 (on 64 of 66 views) and their mean Hausdorff
distance by 0.02 to 0.04 mm (docs/results/completion/live_grade.md).
"""
from __future__ import annotations

import numpy as np
from scipy.spatial import cKDTree

__all__ = ["depth_noise", "silhouette_margin", "depth_smoothing", "NOISE_FLOOR", "NOISY_MARGIN",
           "NOISY_SMOOTHING", "SMOOTHING_RANGE"]

#: a cloud whose measured depth noise is below this (metres) is a clean camera's: clean
#: renders of the held-out YCB meshes measure at most 0.7 mm, those of the training meshes
#: at most 1.2 mm (a clamp's and a Lego brick's depth edges), Kinect renders at least 2.4 mm
NOISE_FLOOR = 0.0015
#: pixels by which a noisy camera's silhouette is widened before it carves
NOISY_MARGIN = 2.0
#: spatial sigma, pixels, of the depth smoothing of a noisy camera's view
#: (:func:`visuotactile.completion.carving.smooth_depth`)
NOISY_SMOOTHING = 2.0
#: ... which averages the neighbours within this many noise sigmas in depth (4 sigma: about
#: 1 cm for a Kinect at 1 m; farther than that is an edge in depth, not noise)
SMOOTHING_RANGE = 4.0
#: points the noise is measured on at most (a patch of the cloud, at its full density)
_PATCH = 20000


def depth_noise(points) -> float:
    """Depth noise of a cloud seen from the origin, metres.

    Each point's depth is compared with the median depth of its neighbours within 1.5
    pixels; over the points with a full neighbourhood (away from the outline), the root
    mean square of the central 90 % of these differences (depth edges are the rest) is
    scaled to a Gaussian's sigma. A quantised depth makes most neighbours equal, which is
    why the median of the differences is not used. A cloud of more than 20,000 points is
    measured on the 20,000 nearest the middle of its image.

    Parameters
    ----------
    points : (N, 3) float
        Camera frame, the camera at the origin (z > 0).

    Returns
    -------
    float

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> u, v = np.meshgrid(np.arange(-40, 40), np.arange(-40, 40))
    >>> rays = np.c_[u.ravel() / 500.0, v.ravel() / 500.0, np.ones(u.size)]
    >>> round(depth_noise(rays * (1.0 + rng.normal(0, 0.003, (u.size, 1)))), 3)   # 3 mm at 1 m
    0.003
    >>> depth_noise(rays)
    0.0
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    pts = pts[np.isfinite(pts @ np.ones(3)) & (pts[:, 2] > 0)]
    if len(pts) < 20:
        return 0.0
    ab = pts[:, :2] / pts[:, 2:3]
    if len(pts) > _PATCH:
        # a patch at full density: a random subset would take the neighbours away
        r = np.hypot(*(ab - np.median(ab, axis=0)).T)
        keep = np.argpartition(r, _PATCH)[:_PATCH]
        pts, ab = pts[keep], ab[keep]
    tree = cKDTree(ab)
    # the pixel pitch: the median distance to the fourth neighbour (on a pixel grid, the
    # four edge neighbours), robust to points jittered off the grid
    d4, _ = tree.query(ab[:: max(1, len(ab) // 2000)], k=5)
    pitch = float(np.median(d4[:, 4]))
    if pitch <= 0:
        return 0.0
    dist, idx = tree.query(ab, k=9, distance_upper_bound=1.5 * pitch)
    full = np.isfinite(dist[:, -1])                    # all eight neighbours there
    if full.sum() < 20:
        return 0.0
    d = np.abs(pts[full, 2] - np.median(pts[idx[full], 2], axis=1))
    d = d[d <= np.percentile(d, 90)]
    # 1.37 turns this spread back into the sigma of Gaussian depth noise (measured on
    # planes with 1 to 5 mm of noise: the central 90 % of a Gaussian has an RMS of 0.63
    # sigma, and a neighbourhood's median is itself noisy)
    return float(1.37 * np.sqrt(np.mean(d ** 2)))


def _noise(points, noise) -> float:
    return depth_noise(points) if noise is None else float(noise)


def silhouette_margin(points, noise: float | None = None) -> float:
    """Pixels the carved surface widens a cloud's silhouette by: :data:`NOISY_MARGIN` for a
    noisy camera's cloud (depth noise above :data:`NOISE_FLOOR`), else 0; ``noise`` is the
    cloud's :func:`depth_noise`, if already measured."""
    return NOISY_MARGIN if _noise(points, noise) >= NOISE_FLOOR else 0.0


def depth_smoothing(points, noise: float | None = None, pixels="auto") -> tuple:
    """How the carved surface smooths a cloud's depth: ``(sigma_pixels, range_metres)``.

    With ``pixels="auto"``: :data:`NOISY_SMOOTHING` pixels and :data:`SMOOTHING_RANGE` times
    the measured noise for a noisy camera's cloud (depth noise above :data:`NOISE_FLOOR`),
    ``(0.0, 0.0)`` (none) for a clean one.  With a number of pixels: that sigma, and
    :data:`SMOOTHING_RANGE` times the noise (at least :data:`NOISE_FLOOR`); 0 is none.

    Parameters
    ----------
    points : (N, 3) float
        Camera frame, the camera at the origin.
    noise : float, optional
        The cloud's :func:`depth_noise`, if already measured.
    pixels : float or "auto"

    Returns
    -------
    tuple of float
    """
    if pixels != "auto":
        if not float(pixels) > 0:
            return 0.0, 0.0
        return float(pixels), SMOOTHING_RANGE * max(_noise(points, noise), NOISE_FLOOR)
    sigma = _noise(points, noise)
    if sigma < NOISE_FLOOR:
        return 0.0, 0.0
    return NOISY_SMOOTHING, SMOOTHING_RANGE * sigma

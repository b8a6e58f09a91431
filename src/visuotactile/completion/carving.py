"""What one depth view proves about space: free in front of the surface, and outside the silhouette.

A depth camera at the origin of the optical frame sees, along each pixel's ray, empty space up
to the first surface and nothing beyond it. So a point that projects onto an observed pixel
but lies nearer than the observed depth is free, and a point that projects outside the
object's silhouette is free too (the segmented view shows no object there). These are the
classical free-space carving and visual-hull constraints (Curless and Levoy 1996, "A
volumetric method for building complex models from range images"; Laurentini 1994, "The
visual hull concept for silhouette-based image understanding"). Here they bound a completion
network's occupancy field from above and below so that its surface passes exactly through
the observed points and never bulges out of the silhouette, while the unseen back is left to
the network.

The view is re-rasterised from the cloud itself in normalised image coordinates
``(x / z, y / z)``, so no camera intrinsics are needed: the pixel pitch is estimated as the
median spacing of the projected points.

In a scene the silhouette proves less: a point outside the object's silhouette is free only
where the camera saw past it.  Where something else stands in front of it (a distractor, a
hand) the view says nothing, and deleting the point there would cut the object behind the
occluder.  :func:`occluder_depth` rasterises the rest of the scene on the object's pixel grid
so that :func:`observation_bounds` lifts the silhouette constraint behind it (the
space-carving rule of Kutulakos and Seitz 2000, "A theory of shape by space carving": only
what a camera sees through is carved).  A known support plane (the table the object stands
on) bounds the object from below: nothing of it lies inside the table.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage
from scipy.spatial import cKDTree

from ..errors import InputError
from ..sensing.free_space import free_space_distance

__all__ = ["DepthImage", "OccluderDepth", "depth_image", "smooth_depth", "occluder_depth",
           "observation_bounds", "touch_bounds", "support_bounds", "sweep_bounds"]

#: projected points used to estimate the pixel pitch (more adds time, not accuracy)
_PITCH_SAMPLES = 2000
#: the longest side of a re-rasterised depth image, pixels: a cloud denser than a camera's
#: own pixels (a fused or resampled one) is rasterised no finer, which bounds the memory
#: and time of the distance transforms
MAX_IMAGE_SIDE = 640


@dataclass(frozen=True)
class DepthImage:
    """A depth cloud re-rasterised as a z-buffer in normalised image coordinates.

    Attributes
    ----------
    z : (H, W) float
        Depth (z, metres) of the nearest point of each pixel; pixels without a point hold
        their nearest observed pixel's depth, so that interpolation near edges stays sane.
    seen : (H, W) bool
        Pixels holding a point (after closing one-pixel gaps between projected points).
    inside : (H, W) float
        Signed distance to the silhouette's edge in pixels, positive inside. The silhouette
        is ``seen`` with its holes filled (a hole is missing depth, not free space).
    lo : (2,) float
        Normalised coordinates ``(x/z, y/z)`` of the centre of pixel ``[0, 0]``.
    pitch : float
        Pixel size in normalised coordinates (radians, near the optical axis).
    """

    z: np.ndarray
    seen: np.ndarray
    inside: np.ndarray
    lo: np.ndarray
    pitch: float

    def pixels(self, points):
        """Fractional pixel coordinates ``(u, v)`` of points on this image's raster."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        return ((p[:, 0] / p[:, 2] - self.lo[0]) / self.pitch,
                (p[:, 1] / p[:, 2] - self.lo[1]) / self.pitch)

    def lookup(self, points):
        """Observed depth, seen flag and silhouette distance along the rays of points.

        Parameters
        ----------
        points : (M, 3) float
            Camera-frame points (z > 0).

        Returns
        -------
        z : (M,) float
            Observed depth along each point's ray (bilinear in the image).
        seen : (M,) bool
            Whether the ray meets an observed pixel (nearest pixel).
        inside : (M,) float
            Signed distance to the silhouette edge in pixels (bilinear), positive inside;
            -inf outside the image.
        """
        H, W = self.z.shape
        u, v = self.pixels(points)
        outside = (u < 0) | (u > H - 1) | (v < 0) | (v > W - 1)
        # Bilinear interpolation by hand: four 1-D gathers per image, several times faster
        # than scipy.ndimage.map_coordinates.
        u0 = np.clip(np.floor(u), 0, H - 2).astype(np.int64)
        v0 = np.clip(np.floor(v), 0, W - 2).astype(np.int64)
        fu = np.clip(u - u0, 0.0, 1.0)
        fv = np.clip(v - v0, 0.0, 1.0)
        i00 = u0 * W + v0
        w = ((1 - fu) * (1 - fv), (1 - fu) * fv, fu * (1 - fv), fu * fv)
        corners = (i00, i00 + 1, i00 + W, i00 + W + 1)

        def bilinear(img):
            flat = img.ravel()
            return sum(wk * flat[ik] for wk, ik in zip(w, corners))

        z, inside = bilinear(self.z), bilinear(self.inside)
        inside[outside] = -np.inf
        ui = np.clip(np.rint(u), 0, H - 1).astype(np.int64)
        vi = np.clip(np.rint(v), 0, W - 1).astype(np.int64)
        seen = self.seen[ui, vi] & ~outside
        return z, seen, inside


def _pitch(ab: np.ndarray, seed=0) -> float:
    """Median nearest-neighbour spacing of projected points: the camera's pixel pitch."""
    rng = np.random.default_rng(seed)
    sample = ab if len(ab) <= _PITCH_SAMPLES else ab[rng.choice(len(ab), _PITCH_SAMPLES, replace=False)]
    d, _ = cKDTree(ab).query(sample, k=2)
    d = d[:, 1]
    d = d[d > 0]
    if len(d) == 0:
        raise InputError("depth points all project onto one pixel; cannot rasterise the view")
    return float(np.median(d))


def depth_image(points, pitch: float | None = None, pad: int = 2) -> DepthImage:
    """Re-rasterise a depth cloud seen from the origin into a z-buffer.

    Parameters
    ----------
    points : (N, 3) float
        Depth cloud in the camera's optical frame (all z > 0), metres.
    pitch : float, optional
        Pixel size in normalised image coordinates; by default the median spacing of the
        projected points, which recovers the camera's own pixel grid.
    pad : int
        Empty pixels kept around the silhouette.

    Returns
    -------
    DepthImage
    """
    pts = np.asarray(points, dtype=np.float64)
    if pts.ndim != 2 or pts.shape[1] != 3 or len(pts) < 2:
        raise InputError(f"depth_image needs an (N >= 2, 3) cloud; got shape {pts.shape}")
    if np.any(pts[:, 2] <= 0):
        raise InputError("depth points must lie in front of the camera (z > 0)")
    ab = pts[:, :2] / pts[:, 2:3]
    if pitch is None:
        pitch = _pitch(ab)
    pitch = max(float(pitch), float(np.ptp(ab, axis=0).max()) / MAX_IMAGE_SIDE)
    lo = ab.min(axis=0) - pad * pitch
    idx = np.rint((ab - lo) / pitch).astype(np.int64)
    shape = tuple(idx.max(axis=0) + pad + 1)
    zbuf = np.full(shape, np.inf)
    np.minimum.at(zbuf, (idx[:, 0], idx[:, 1]), pts[:, 2])
    seen = np.isfinite(zbuf)
    # A pixel pitch estimated from the points leaves isolated empty pixels where the
    # projected grid beats against the raster; one closing step fills them.
    seen = ndimage.binary_closing(seen, structure=np.ones((3, 3), bool)) | seen
    silhouette = ndimage.binary_fill_holes(seen)
    filled = np.isfinite(zbuf)
    _, (ii, jj) = ndimage.distance_transform_edt(~filled, return_indices=True)
    z = zbuf[ii, jj]
    inside = np.where(silhouette,
                      ndimage.distance_transform_edt(silhouette) - 0.5,
                      0.5 - ndimage.distance_transform_edt(~silhouette))
    return DepthImage(z=z, seen=seen, inside=inside, lo=lo, pitch=float(pitch))


def smooth_depth(image: DepthImage, sigma: float, depth_range: float) -> DepthImage:
    """The image with its observed depth smoothed along the surface, not across edges.

    Each observed pixel's depth becomes that of a plane fitted by weighted least squares to
    the observed pixels around it (locally weighted regression, Cleveland 1979, "Robust
    locally weighted regression and smoothing scatterplots"), with the weights of a
    bilateral filter (Tomasi and Manduchi 1998, "Bilateral filtering for gray and color
    images"): a Gaussian of ``sigma`` pixels over the image and a box of ``depth_range``
    metres over depth.  So a noisy camera's depth is averaged along a surface while a step
    in depth (a handle in front of a body) stays a step, and the plane, unlike a plain
    mean, keeps a sloped surface where it is near the outline, where the neighbours lie
    on one side only (a mean would pull the rim of a rounded object towards the camera).
    A pixel whose neighbours do not span a plane gets their weighted mean.  Pixels without
    an observation keep their value.  Written here rather than taken from scikit-image's
    ``denoise_bilateral``, which fits no plane and has no mask of observed pixels.

    Parameters
    ----------
    image : DepthImage
    sigma : float
        Spatial standard deviation, pixels (> 0); the window reaches 2 sigma.
    depth_range : float
        Largest depth difference of a neighbour that is taken in, metres (> 0).

    Returns
    -------
    DepthImage
        The same raster and silhouette, ``z`` smoothed where ``seen``.

    Examples
    --------
    >>> rng = np.random.default_rng(0)
    >>> u, v = np.meshgrid(np.linspace(-0.05, 0.05, 41), np.linspace(-0.05, 0.05, 41))
    >>> z = 1.0 + np.where(u < 0, 0.0, 0.05) + rng.normal(0, 0.003, u.shape)   # a 5 cm step
    >>> img = depth_image(np.c_[u.ravel() * z.ravel(), v.ravel() * z.ravel(), z.ravel()])
    >>> out = smooth_depth(img, 2.0, 0.01)
    >>> flat = img.seen & (np.abs(img.z - 1.0) < 0.02)
    >>> bool(np.std(out.z[flat]) < 0.5 * np.std(img.z[flat]))        # the noise falls ...
    True
    >>> bool(np.abs(out.z[flat] - 1.0).max() < 0.01)                  # ... the step stays
    True
    """
    if not (float(sigma) > 0 and float(depth_range) > 0):
        raise InputError(f"smooth_depth needs sigma > 0 pixels and depth_range > 0 metres; "
                         f"got {sigma} and {depth_range}")
    z, seen = image.z, image.seen
    r = int(np.ceil(2.0 * sigma))
    H, W = z.shape
    zp = np.pad(z, r, mode="edge")
    sp = np.pad(seen, r)
    # the weighted normal equations of z ~ a + b du + c dv at every pixel at once: six
    # moments of the offsets and three of the depth, each an image
    m = {k: np.zeros((H, W)) for k in ("1", "u", "v", "uu", "uv", "vv", "z", "uz", "vz")}
    for du in range(-r, r + 1):
        for dv in range(-r, r + 1):
            zz = zp[r + du:r + du + H, r + dv:r + dv + W]
            w = np.exp(-(du * du + dv * dv) / (2.0 * sigma * sigma)) * (
                sp[r + du:r + du + H, r + dv:r + dv + W] & (np.abs(zz - z) < depth_range))
            wz = w * zz
            m["1"] += w
            m["u"] += du * w
            m["v"] += dv * w
            m["uu"] += du * du * w
            m["uv"] += du * dv * w
            m["vv"] += dv * dv * w
            m["z"] += wz
            m["uz"] += du * wz
            m["vz"] += dv * wz
    # the plane's value at the pixel by Cramer's rule on the symmetric 3 x 3 system
    total, mu, mv, muu, muv, mvv = m["1"], m["u"], m["v"], m["uu"], m["uv"], m["vv"]
    minor = muu * mvv - muv * muv
    det = total * minor - mu * (mu * mvv - muv * mv) + mv * (mu * muv - muu * mv)
    num = (m["z"] * minor - mu * (m["uz"] * mvv - muv * m["vz"])
           + mv * (m["uz"] * muv - muu * m["vz"]))
    mean = m["z"] / np.maximum(total, 1e-300)
    # a plane needs neighbours that span it: the system well away from singular
    spans = det > 1e-3 * np.maximum(total, 1e-300) ** 3
    plane = num / np.where(spans, det, 1.0)
    smoothed = np.where(seen & (total > 0), np.where(spans, plane, mean), z)
    return DepthImage(z=smoothed, seen=seen, inside=image.inside, lo=image.lo, pitch=image.pitch)


@dataclass(frozen=True)
class OccluderDepth:
    """The nearest depth of everything but the object, on the object's pixel grid.

    Attributes
    ----------
    z : (H, W) float
        Nearest occluder depth of each pixel (metres), ``inf`` where nothing else was seen.
    lo : (2,) float
        Normalised coordinates of pixel ``[0, 0]``; the pitch is the object image's.
    pitch : float
    """

    z: np.ndarray
    lo: np.ndarray
    pitch: float

    def lookup(self, points) -> np.ndarray:
        """Occluder depth along each point's ray (nearest pixel), ``inf`` off the raster."""
        p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
        H, W = self.z.shape
        u = np.rint((p[:, 0] / p[:, 2] - self.lo[0]) / self.pitch).astype(np.int64)
        v = np.rint((p[:, 1] / p[:, 2] - self.lo[1]) / self.pitch).astype(np.int64)
        ok = (u >= 0) & (u < H) & (v >= 0) & (v < W)
        out = np.full(len(p), np.inf)
        out[ok] = self.z[u[ok], v[ok]]
        return out


def occluder_depth(occluders, image: DepthImage, bounds=None) -> OccluderDepth | None:
    """Rasterise the rest of a scene (what might hide the object) on the object's pixels.

    Parameters
    ----------
    occluders : (M, 3) float
        Every other point the camera saw (the scene's cloud minus the object's), camera frame.
    image : DepthImage
        The object's view; its pitch is used.
    bounds : (2, 3) float, optional
        A box (camera frame) outside which occluders do not matter (the completion's grid):
        it bounds the raster's size.

    Returns
    -------
    OccluderDepth or None
        None when no occluder projects near the box. Each pixel holds the nearest depth of
        its 3 x 3 neighbourhood, so a one-pixel gap between projected points of an occluder
        does not let the silhouette carve through it.
    """
    pts = np.asarray(occluders, dtype=np.float64).reshape(-1, 3)
    pts = pts[np.isfinite(pts).all(axis=1) & (pts[:, 2] > 0)]
    if bounds is not None:
        b = np.asarray(bounds, dtype=np.float64)
        corners = np.stack(np.meshgrid(*b.T, indexing="ij"), -1).reshape(-1, 3)
        corners = corners[corners[:, 2] > 0]
        if not len(corners):
            return None
        ab_c = corners[:, :2] / corners[:, 2:3]
        # an occluder matters only if it is nearer than the box's far side
        pts = pts[pts[:, 2] < b[1, 2]]
    if not len(pts):
        return None
    ab = pts[:, :2] / pts[:, 2:3]
    pitch = image.pitch
    if bounds is not None:
        lo_ab, hi_ab = ab_c.min(axis=0) - 2 * pitch, ab_c.max(axis=0) + 2 * pitch
        keep = np.all((ab >= lo_ab) & (ab <= hi_ab), axis=1)
        pts, ab = pts[keep], ab[keep]
        if not len(pts):
            return None
        lo = lo_ab
        shape = tuple(np.ceil((hi_ab - lo_ab) / pitch).astype(np.int64) + 1)
    else:
        lo = ab.min(axis=0) - pitch
        shape = tuple(np.ceil((ab.max(axis=0) - lo) / pitch).astype(np.int64) + 2)
    if np.prod(shape) > (4 * MAX_IMAGE_SIDE) ** 2:
        # the box is huge in the image (a camera inside the grid): rasterise coarser
        scale = np.sqrt(np.prod(shape) / (4 * MAX_IMAGE_SIDE) ** 2)
        pitch = pitch * scale
        shape = tuple(np.ceil(np.asarray(shape) / scale).astype(np.int64) + 1)
    idx = np.rint((ab - lo) / pitch).astype(np.int64)
    idx = np.clip(idx, 0, np.asarray(shape) - 1)
    zbuf = np.full(shape, np.inf)
    np.minimum.at(zbuf, (idx[:, 0], idx[:, 1]), pts[:, 2])
    zbuf = ndimage.minimum_filter(zbuf, size=3, mode="nearest")
    return OccluderDepth(z=zbuf, lo=np.asarray(lo, dtype=np.float64), pitch=float(pitch))


def support_bounds(points, plane, width: float) -> np.ndarray:
    """Upper bound on an occupancy field from the plane an object stands on.

    Parameters
    ----------
    points : (M, 3) float
        Sample positions, camera frame.
    plane : (4,) float
        ``n . p + d = 0`` with ``n`` a unit normal pointing out of the support (towards the
        camera), as :func:`visuotactile.segmentation.segment_scene` returns it.
    width : float
        Half-width of the ramp at the plane (metres).

    Returns
    -------
    (M,) float
        0 inside the support, 1 above it, the ramp between: nothing of an object standing on
        a table lies inside the table.
    """
    pl = np.asarray(plane, dtype=np.float64).reshape(4)
    height = np.asarray(points, dtype=np.float64).reshape(-1, 3) @ pl[:3] + pl[3]
    return _ramp(height, width)


def sweep_bounds(points, sweeps, width: float, margin: float = 0.0) -> np.ndarray:
    """Upper bound on an occupancy field from where the hand swept: 0 inside the sweeps.

    The free-space counterpart of a guarded move's contacts
    (:mod:`visuotactile.sensing.free_space`): the palm and fingers passed through that
    volume before they touched, so nothing of the object is there.

    Parameters
    ----------
    points : (M, 3) float
        Sample positions, in the frame of the sweeps.
    sweeps : sequence of HandSweep
    width : float
        Half-width of the ramp across the swept volume's surface (metres).
    margin : float
        Metres by which the swept volume is shrunk first (the hand pose's own error).

    Returns
    -------
    (M,) float
        ``upper``: 0 inside the swept volume, 0.5 on its surface, 1 beyond ``width``.
    """
    d = free_space_distance(sweeps, points, margin=margin, within=width)
    return _ramp(d, width)


def _ramp(s: np.ndarray, width: float) -> np.ndarray:
    """Occupancy-like ramp: 0.5 at s = 0, 0 at s <= -width, 1 at s >= width."""
    return np.clip(0.5 + 0.5 * s / width, 0.0, 1.0)


def observation_bounds(points, image: DepthImage, width: float, slab: float,
                       silhouette: bool = True, occluders: OccluderDepth | None = None,
                       margin: float = 0.0):
    """Bounds that one depth view puts on an occupancy field at given points.

    Parameters
    ----------
    points : (M, 3) float
        Camera-frame sample positions (z > 0).
    image : DepthImage
    width : float
        Half-width of the ramp across a constraint (metres); at least the sample spacing,
        so that marching cubes at 0.5 places the surface exactly on the constraint.
    slab : float
        Depth behind the observed surface forced occupied (metres): the view proves there is
        matter at the surface, and a layer of it keeps thin objects closed.
    silhouette : bool
        Also bound the field to zero outside the silhouette (the visual-hull constraint).
    occluders : OccluderDepth, optional
        The rest of the scene (:func:`occluder_depth`): outside the silhouette, a sample is
        bounded only where the camera saw past it, not behind an occluder.
    margin : float
        Pixels by which the silhouette is widened before it carves: a noisy camera loses
        pixels along an object's outline (the pattern of a structured-light sensor is not
        seen there), so its silhouette is narrower than the object.

    Returns
    -------
    lower, upper : (M,) float
        The field must satisfy ``lower <= p <= upper``; ``upper`` wins where they conflict.
        Both are 0.5 on the observed surface.
    """
    p = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    z_obs, seen, inside = image.lookup(p)
    s = p[:, 2] - z_obs                              # > 0 behind the observed surface
    ramp = _ramp(s, width)
    upper = np.where(seen, ramp, 1.0)
    lower = np.where(seen & (s <= slab), np.where(s <= width, ramp, 1.0), 0.0)
    if silhouette:
        # lateral distance to the silhouette edge, pixels -> metres at each sample's depth
        carve = _ramp((inside + margin) * image.pitch * p[:, 2], width)
        if occluders is not None:
            # behind an occluder the view proves nothing: lift the bound there
            carve = np.where(occluders.lookup(p) < p[:, 2] - width, 1.0, carve)
        upper = np.minimum(upper, carve)
    return lower, upper


def touch_bounds(shape, origin, spacing: float, touches, radius: float, width: float) -> np.ndarray:
    """Lower bound on an occupancy field that a set of contacts imposes: a solid ball at each.

    Parameters
    ----------
    shape : tuple of 3 int
        Samples along x, y, z.
    origin : (3,) float
        Position of sample ``[0, 0, 0]``.
    spacing : float
        Distance between samples.
    touches : (K, 3) float
    radius : float
        Radius of the ball forced occupied around each contact (metres).
    width : float
        Half-width of the ramp at the ball's surface.

    Returns
    -------
    (n_x, n_y, n_z) float
        ``lower`` bound, 0 away from every touch.
    """
    lower = np.zeros(shape)
    pts = np.asarray(touches, dtype=np.float64).reshape(-1, 3)
    if len(pts) == 0:
        return lower
    reach = int(np.ceil((radius + width) / spacing))
    off = np.stack(np.meshgrid(*[np.arange(-reach, reach + 1)] * 3, indexing="ij"), -1).reshape(-1, 3)
    near = np.rint((pts - origin) / spacing).astype(np.int64)
    idx = near[:, None, :] + off[None]                             # (K, W, 3)
    dist = np.linalg.norm(origin + idx * spacing - pts[:, None, :], axis=-1)
    val = _ramp(radius - dist, width)
    ok = np.all((idx >= 0) & (idx < np.asarray(shape)), axis=-1) & (val > 0)
    flat = np.ravel_multi_index(tuple(idx[ok].T), shape)
    np.maximum.at(lower.reshape(-1), flat, val[ok])
    return lower

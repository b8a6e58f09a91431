"""A Kinect-style depth noise model, to simulate the paper's "live" split.

Nguyen, Izadi and Lovell 2012 ("Modeling Kinect sensor noise for improved 3D reconstruction
and tracking", 3DIMPVT) measured the axial noise of a Kinect to grow with range as
``sigma_z(z) = 0.0012 + 0.0019 (z - 0.4)^2`` metres and the lateral noise to be about
0.8 pixel; a structured-light sensor also quantises depth (its disparity is measured in
1/8 pixel steps) and returns nothing at grazing angles and along object silhouettes,
where the projected pattern is not seen by the infrared camera (docs/architecture.md, section 1).

The model is off by default; :func:`kinect_noise` has the signature
:func:`visuotactile.sensing.camera.render_depth` expects of ``noise``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy import ndimage

__all__ = ["KinectNoise", "kinect_noise", "axial_sigma"]


def axial_sigma(z) -> np.ndarray:
    """Axial (depth) noise standard deviation at range z, metres (Nguyen et al. 2012)."""
    z = np.asarray(z, dtype=np.float64)
    return 0.0012 + 0.0019 * (z - 0.4) ** 2


@dataclass(frozen=True)
class KinectNoise:
    """Parameters of the Kinect noise model.

    Parameters
    ----------
    lateral_px : float
        Standard deviation of the lateral (image-plane) noise, pixels.
    baseline : float
        Projector-camera baseline, metres (Kinect v1: 7.5 cm).
    disparity_step : float
        Disparity quantisation, pixels (Kinect v1: 1/8).
    grazing_deg : float
        Surfaces seen more obliquely than this (angle between ray and normal) return nothing.
    edge_dropout : float
        Probability that a pixel on the object's silhouette returns nothing.
    """

    lateral_px: float = 0.8
    baseline: float = 0.075
    disparity_step: float = 1.0 / 8.0
    grazing_deg: float = 78.0
    edge_dropout: float = 0.5

    def __call__(self, points, normals, pixels, camera, rng):
        return kinect_noise(points, normals, pixels, camera, rng, params=self)


def kinect_noise(points, normals, pixels, camera, rng, params: KinectNoise = KinectNoise()):
    """Apply the Kinect model to an ideal depth cloud.

    Parameters
    ----------
    points : (N, 3) float
        Ideal hits, camera frame.
    normals : (N, 3) float
        Surface normals at the hits.
    pixels : (N, 2) int
        Pixel (v, u) of each hit.
    camera : Camera
    rng : numpy.random.Generator
    params : KinectNoise

    Returns
    -------
    points : (M, 3) float
        The noisy cloud (M <= N: dropped pixels removed).
    pixels : (M, 2) int
    """
    pts = np.asarray(points, dtype=np.float64)
    if len(pts) == 0:
        return pts, pixels
    rays = pts / np.linalg.norm(pts, axis=1, keepdims=True)
    cos = np.abs(np.einsum("ij,ij->i", rays, normals))
    keep = cos >= np.cos(np.deg2rad(params.grazing_deg))

    # Silhouette pixels: hits with a missing 4-neighbour in the image.
    mask = np.zeros((camera.height, camera.width), dtype=bool)
    mask[pixels[:, 0], pixels[:, 1]] = True
    interior = ndimage.binary_erosion(mask)
    on_edge = ~interior[pixels[:, 0], pixels[:, 1]]
    keep &= ~(on_edge & (rng.random(len(pts)) < params.edge_dropout))

    z = pts[:, 2]
    # Axial noise, then quantisation of the disparity f b / z to 1/8 px steps.
    z = z + rng.normal(0.0, 1.0, len(z)) * axial_sigma(z)
    fb = camera.focal * params.baseline
    disparity = np.round(fb / np.maximum(z, 1e-6) / params.disparity_step) * params.disparity_step
    z = fb / np.maximum(disparity, params.disparity_step)
    # Lateral noise moves the point within the image plane, at its new depth.
    K = camera.intrinsics
    u = pixels[:, 1] + 0.5 + rng.normal(0.0, params.lateral_px, len(z))
    v = pixels[:, 0] + 0.5 + rng.normal(0.0, params.lateral_px, len(z))
    out = np.stack([(u - K[0, 2]) / K[0, 0] * z, (v - K[1, 2]) / K[1, 1] * z, z], axis=1)
    return out[keep], pixels[keep]

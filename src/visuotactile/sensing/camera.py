"""A virtual depth camera: the simulated Kinect of the paper's dataset.

Varley et al. 2017 rendered their training views in Gazebo with a simulated Kinect
(640 x 480 pixels, horizontal field of view 1.047 rad) placed 1 m from an object sitting
at the world origin, and Watkins-Valls et al. 2019 reused those views
(docs/architecture.md, section 1).  Here the renderer is a ray caster: trimesh with the Embree backend, casting
only the pixels inside the object's projected bounding box, which is where all the time
would otherwise go (an object 1 m away covers a few thousand of the 307,200 pixels).

Frames: the camera's optical frame has +z pointing away from the camera, +x right and +y
down; the camera sits at its origin.  An object is posed in that frame by a roll, pitch,
yaw orientation followed by a translation of ``distance`` along +z.

Examples
--------
>>> import trimesh
>>> cam = Camera()
>>> mesh = trimesh.creation.box((0.1, 0.1, 0.1))
>>> mesh.apply_transform(object_pose((0.0, 0.0, 0.0), cam))  # doctest: +ELLIPSIS
<trimesh.Trimesh(vertices.shape=(8, 3), faces.shape=(12, 3))>
>>> pts = render_depth(mesh, cam)
>>> bool(abs(pts[:, 2].min() - 0.95) < 1e-6)   # the face towards the camera, 5 cm in front
True
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
import trimesh
from scipy.spatial.transform import Rotation

from ..errors import InputError

__all__ = ["Camera", "view_orientations", "sample_views", "object_pose", "render_depth",
           "render_depth_image", "pixel_rays"]


@dataclass(frozen=True)
class Camera:
    """A pinhole depth camera.

    Parameters
    ----------
    width, height : int
        Image size in pixels.
    hfov : float
        Horizontal field of view, radians.
    distance : float
        Distance from the camera to the object's origin along the optical axis, metres.
    near, far : float
        Clipping range, metres.
    """

    width: int = 640
    height: int = 480
    hfov: float = 1.047
    distance: float = 1.0
    near: float = 0.1
    far: float = 100.0

    @property
    def focal(self) -> float:
        """Focal length in pixels (square pixels)."""
        return (self.width / 2.0) / np.tan(self.hfov / 2.0)

    @property
    def intrinsics(self) -> np.ndarray:
        """The 3x3 pinhole matrix K (principal point at the image centre)."""
        f = self.focal
        return np.array([[f, 0.0, self.width / 2.0],
                         [0.0, f, self.height / 2.0],
                         [0.0, 0.0, 1.0]])

    def project(self, points) -> np.ndarray:
        """Pixel coordinates (u, v) of camera-frame points with z > 0."""
        p = np.asarray(points, dtype=np.float64)
        K = self.intrinsics
        return np.stack([K[0, 0] * p[:, 0] / p[:, 2] + K[0, 2],
                         K[1, 1] * p[:, 1] / p[:, 2] + K[1, 2]], axis=1)

    def image_intrinsics(self):
        """The intrinsics of this camera's depth images, as a ROS ``CameraInfo`` has them.

        Pixel ``(u, v)`` of an image is centred on the integer coordinates there (the ROS and
        OpenCV convention), half a pixel from this camera's ray through ``u + 0.5``
        (:func:`pixel_rays`), hence the principal point ``(W - 1) / 2, (H - 1) / 2``.

        Returns
        -------
        visuotactile.depth_image.Intrinsics
        """
        from ..depth_image import Intrinsics

        f = self.focal
        return Intrinsics(fx=f, fy=f, cx=self.width / 2.0 - 0.5, cy=self.height / 2.0 - 0.5,
                          width=self.width, height=self.height)

    def to_dict(self) -> dict:
        return {"width": self.width, "height": self.height, "hfov": self.hfov,
                "distance": self.distance, "near": self.near, "far": self.far}


def view_orientations() -> np.ndarray:
    """The paper's grid of 726 object orientations.

    Roll and yaw in ``arange(0, 2 pi, 0.6)`` (11 values each), pitch in
    ``arange(-pi/2, pi/2, 0.6)`` (6 values), as in the authors' dataset generator
    (docs/architecture.md, section 1).

    Returns
    -------
    (726, 3) float
        Roll, pitch, yaw in radians, roll varying slowest.
    """
    rolls = np.arange(0.0, 2 * np.pi, 0.6)
    pitches = np.arange(-np.pi / 2, np.pi / 2, 0.6)
    yaws = np.arange(0.0, 2 * np.pi, 0.6)
    R, P, Y = np.meshgrid(rolls, pitches, yaws, indexing="ij")
    return np.stack([R.ravel(), P.ravel(), Y.ravel()], axis=1)


def sample_views(n: Optional[int], seed=0) -> np.ndarray:
    """A seeded random subset of :func:`view_orientations`, without repeats.

    Parameters
    ----------
    n : int or None
        Number of views; None or n >= 726 gives all of them, in order.
    seed : int or numpy.random.Generator

    Returns
    -------
    indices : (n,) int
        Indices into :func:`view_orientations`, sorted.
    """
    total = len(view_orientations())
    if n is None or n >= total:
        return np.arange(total)
    if n < 1:
        raise InputError(f"views per mesh must be at least 1; got {n}")
    rng = np.random.default_rng(seed)
    return np.sort(rng.choice(total, size=n, replace=False))


def object_pose(rpy, camera: Camera = Camera()) -> np.ndarray:
    """The 4x4 transform from an object's mesh frame to the camera's optical frame.

    The object is rotated by roll, pitch, yaw (extrinsic x, y, z, as ROS and Gazebo do) about
    its own origin, then placed ``camera.distance`` in front of the camera along +z.

    Parameters
    ----------
    rpy : (3,) float
        Roll, pitch, yaw in radians.
    camera : Camera

    Returns
    -------
    (4, 4) float
    """
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", np.asarray(rpy, dtype=np.float64)).as_matrix()
    T[2, 3] = camera.distance
    return T


def pixel_rays(camera: Camera, u, v) -> np.ndarray:
    """Unit ray directions (camera frame) through pixel centres ``(u + 0.5, v + 0.5)``."""
    K = camera.intrinsics
    d = np.stack([(np.asarray(u) + 0.5 - K[0, 2]) / K[0, 0],
                  (np.asarray(v) + 0.5 - K[1, 2]) / K[1, 1],
                  np.ones(np.shape(u))], axis=-1)
    return d / np.linalg.norm(d, axis=-1, keepdims=True)


def _pixel_window(corners: np.ndarray, camera: Camera):
    """Pixel ranges covering the projection of camera-frame box corners (clipped to the image)."""
    if np.any(corners[:, 2] <= camera.near):
        # part of the box is behind the near plane: the projection is unbounded
        return 0, camera.width, 0, camera.height
    uv = camera.project(corners)
    u0 = int(np.clip(np.floor(uv[:, 0].min()) - 1, 0, camera.width))
    u1 = int(np.clip(np.ceil(uv[:, 0].max()) + 1, 0, camera.width))
    v0 = int(np.clip(np.floor(uv[:, 1].min()) - 1, 0, camera.height))
    v1 = int(np.clip(np.ceil(uv[:, 1].max()) + 1, 0, camera.height))
    return u0, u1, v0, v1


def render_depth(mesh: trimesh.Trimesh, camera: Camera = Camera(), noise=None, seed=None,
                 return_pixels: bool = False, pose=None):
    """Ray-cast a depth view of a mesh.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The object in camera-frame coordinates (see :func:`object_pose`), or in its own
        frame when ``pose`` is given.
    camera : Camera
    noise : callable, optional
        A sensor model ``noise(points, normals, pixels, camera, rng) -> points`` applied to
        the ideal cloud, e.g. :func:`visuotactile.sensing.noise.kinect_noise`. Off by default.
    seed : int or numpy.random.Generator, optional
        Seed for the noise model.
    return_pixels : bool
        Also return the (row, column) pixel of every point.
    pose : (4, 4) float, optional
        Object-to-camera transform of a mesh given in its own frame.  The rays are moved
        into the object's frame instead of the mesh into the camera's, so that one mesh
        (and its ray-tracing acceleration structure, built once) serves every view.

    Returns
    -------
    points : (N, 3) float
        The first hit of each pixel's ray, camera frame, metres; only hits inside the
        clipping range.
    pixels : (N, 2) int, optional
        Pixel (v, u) of each point.
    """
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError("render_depth needs a non-empty trimesh.Trimesh posed in the camera frame")
    corners = trimesh.bounds.corners(mesh.bounds)
    if pose is not None:
        pose = np.asarray(pose, dtype=np.float64)
        corners = corners @ pose[:3, :3].T + pose[:3, 3]
    u0, u1, v0, v1 = _pixel_window(corners, camera)
    if u1 <= u0 or v1 <= v0:
        empty = np.zeros((0, 3))
        return (empty, np.zeros((0, 2), dtype=int)) if return_pixels else empty
    uu, vv = np.meshgrid(np.arange(u0, u1), np.arange(v0, v1))
    uu, vv = uu.ravel(), vv.ravel()
    dirs = pixel_rays(camera, uu, vv)
    origins = np.zeros_like(dirs)
    if pose is not None:
        inv = np.linalg.inv(pose)
        origins = np.broadcast_to(inv[:3, 3], dirs.shape).copy()
        dirs = dirs @ inv[:3, :3].T
    # One hit per ray (the nearest): Embree's intersects_location with multiple_hits=False.
    locs, ray_idx, tri_idx = mesh.ray.intersects_location(origins, dirs, multiple_hits=False)
    if pose is not None:
        locs = locs @ pose[:3, :3].T + pose[:3, 3]
    z = locs[:, 2]
    keep = (z >= camera.near) & (z <= camera.far)
    locs, ray_idx, tri_idx = locs[keep], ray_idx[keep], tri_idx[keep]
    order = np.argsort(ray_idx, kind="stable")
    locs, ray_idx, tri_idx = locs[order], ray_idx[order], tri_idx[order]
    pixels = np.stack([vv[ray_idx], uu[ray_idx]], axis=1)
    if noise is not None:
        rng = np.random.default_rng(seed)
        normals = mesh.face_normals[tri_idx]
        if pose is not None:
            normals = normals @ pose[:3, :3].T
        locs, pixels = noise(locs, normals, pixels, camera, rng)
    if return_pixels:
        return locs, pixels
    return locs


def render_depth_image(mesh: trimesh.Trimesh, camera: Camera = Camera(), noise=None, seed=None,
                       pose=None) -> np.ndarray:
    """Ray-cast a depth *image*: what a depth camera's driver publishes.

    Parameters
    ----------
    mesh, camera, noise, seed, pose
        As for :func:`render_depth`.

    Returns
    -------
    (camera.height, camera.width) float64
        The depth ``z`` of each pixel, metres; NaN where nothing was seen.  With
        :meth:`Camera.image_intrinsics`, :func:`visuotactile.depth_image.cloud_from_depth_image`
        turns it back into the cloud of :func:`render_depth`.
    """
    points, pixels = render_depth(mesh, camera, noise=noise, seed=seed, pose=pose,
                                  return_pixels=True)
    image = np.full((camera.height, camera.width), np.nan)
    inside = ((pixels[:, 0] >= 0) & (pixels[:, 0] < camera.height)
              & (pixels[:, 1] >= 0) & (pixels[:, 1] < camera.width))
    image[pixels[inside, 0], pixels[inside, 1]] = points[inside, 2]
    return image

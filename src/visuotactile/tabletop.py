"""Synthetic table-top scenes: an object resting on a table among distractors, seen by a robot.

The views of the paper's datasets float an object 1 m in front of a level camera.  A robot
sees something else: the object standing on a table in one of its stable poses, other
things beside it, the camera 0.5 to 1.2 m away looking down at 20 to 60 degrees.
:func:`table_scene` builds such a scene and renders the depth image the camera would
publish; :func:`write_table_scene` writes it as a robot's driver would (a 16-bit depth PNG in
millimetres, the intrinsics as JSON, the camera's pose) with the true object beside it, for
tests, the demo and the benchmarks of scene completion and table-top grasping.

World frame: the table top is the plane ``z = 0`` (+z up), the object stands at the origin.
The camera pose is camera-to-world, the camera's optical frame being +z forward, +x right,
+y down.  Stable poses are trimesh's (``compute_stable_poses``: the resting poses of a rigid
body dropped on a plane, with their probabilities).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import trimesh

from .errors import InputError, one_line
from .plane import TABLE_THICKNESS
from .sensing.camera import Camera, render_depth_image

__all__ = ["TableScene", "stable_pose", "camera_looking_at", "table_scene", "write_table_scene",
           "read_camera_pose"]


@dataclass
class TableScene:
    """A table-top scene and its depth image.

    Attributes
    ----------
    name : str
    object_mesh : trimesh.Trimesh
        The object in the world frame, resting on the table.
    distractors : list of trimesh.Trimesh
        Other objects on the table, world frame.
    camera : Camera
    camera_pose : (4, 4) float
        Camera to world.
    depth : (height, width) float
        The depth image, metres (NaN: no return).
    object_mask : (height, width) bool
        Pixels where the object is what the camera sees first (from a clean render).
    meta : dict
    """

    name: str
    object_mesh: trimesh.Trimesh
    distractors: list
    camera: Camera
    camera_pose: np.ndarray
    depth: np.ndarray
    object_mask: np.ndarray
    meta: dict = field(default_factory=dict)

    @property
    def world_to_camera(self) -> np.ndarray:
        return np.linalg.inv(self.camera_pose)


def stable_pose(mesh: trimesh.Trimesh, rng) -> np.ndarray:
    """A resting pose of ``mesh`` on the table: drawn by its probability, at a random yaw,
    its lowest point on ``z = 0`` and its centre over the origin.

    Returns
    -------
    (4, 4) float
        Mesh frame to world.
    """
    try:
        poses, probs = trimesh.poses.compute_stable_poses(mesh, n_samples=1, threshold=0.02)
    except Exception:          # a mesh trimesh cannot drop: stand it as it is
        poses, probs = np.eye(4)[None], np.ones(1)
    if not len(poses):
        poses, probs = np.eye(4)[None], np.ones(1)
    probs = np.asarray(probs, dtype=np.float64)
    k = int(rng.choice(len(poses), p=probs / probs.sum()))
    yaw = trimesh.transformations.rotation_matrix(rng.uniform(0, 2 * np.pi), [0, 0, 1])
    T = yaw @ poses[k]
    v = mesh.vertices @ T[:3, :3].T + T[:3, 3]
    lo, hi = v.min(axis=0), v.max(axis=0)
    T[:3, 3] -= [0.5 * (lo[0] + hi[0]), 0.5 * (lo[1] + hi[1]), lo[2]]
    return T


def camera_looking_at(target, distance: float, elevation: float, azimuth: float) -> np.ndarray:
    """Camera-to-world pose of a camera ``distance`` from ``target``, looking down at it.

    Parameters
    ----------
    target : (3,) float
    distance : float
        Metres.
    elevation : float
        Angle below the horizontal of the line of sight, radians.
    azimuth : float
        Direction the camera stands in, radians about +z.

    Returns
    -------
    (4, 4) float
        Optical frame (+z forward, +x right, +y down) to world.
    """
    target = np.asarray(target, dtype=np.float64)
    back = np.array([np.cos(elevation) * np.cos(azimuth), np.cos(elevation) * np.sin(azimuth),
                     np.sin(elevation)])
    position = target + distance * back
    forward = -back
    right = np.cross(forward, [0.0, 0.0, 1.0])
    right /= np.linalg.norm(right)
    down = np.cross(forward, right)
    T = np.eye(4)
    T[:3, 0], T[:3, 1], T[:3, 2], T[:3, 3] = right, down, forward, position
    return T


def _distractor(rng) -> trimesh.Trimesh:
    if rng.random() < 0.5:
        m = trimesh.creation.box(rng.uniform(0.04, 0.10, size=3))
    else:
        m = trimesh.creation.cylinder(radius=rng.uniform(0.02, 0.045),
                                      height=rng.uniform(0.05, 0.14), sections=32)
    m.apply_translation([0.0, 0.0, -m.bounds[0, 2]])
    return m


def table_scene(mesh: trimesh.Trimesh, seed=0, name: str = "object", n_distractors: int = 2,
                distance=(0.5, 1.2), elevation_deg=(20.0, 60.0), noise=None,
                camera: Camera = Camera(), table_size: float = 1.2,
                min_object_pixels: int = 200, max_tries: int = 10) -> TableScene:
    """An object resting on a table with distractors, and the depth image a robot sees.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The object, metres, in its own frame.
    seed : int or numpy.random.Generator
    name : str
    n_distractors : int
        Boxes and cylinders placed around the object, none touching it.
    distance : (float, float)
        Range of the camera's distance to the object, metres.
    elevation_deg : (float, float)
        Range of the angle the camera looks down at, degrees.
    noise : callable, optional
        A depth noise model (:class:`visuotactile.sensing.noise.KinectNoise`).
    camera : Camera
    table_size : float
        Side of the square table top, metres.
    min_object_pixels : int
        A scene where a distractor hides the object (fewer pixels of it in view) is drawn
        again, up to ``max_tries`` times.
    max_tries : int

    Returns
    -------
    TableScene
    """
    rng = np.random.default_rng(seed)
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError("table_scene needs a non-empty trimesh.Trimesh")
    for _ in range(max(1, int(max_tries))):
        scene = _one_scene(mesh, rng, name, n_distractors, distance, elevation_deg, noise,
                           camera, table_size)
        if scene.object_mask.sum() >= min_object_pixels:
            return scene
    raise InputError(f"{name}: no scene in {max_tries} tries shows {min_object_pixels} pixels "
                     "of the object (too small for the camera's distance?)")


def _one_scene(mesh, rng, name, n_distractors, distance, elevation_deg, noise, camera,
               table_size) -> TableScene:
    T = stable_pose(mesh, rng)
    obj = mesh.copy()
    obj.apply_transform(T)
    r_obj = 0.5 * float(np.hypot(*obj.extents[:2]))
    others = []
    for _ in range(int(n_distractors)):
        for _try in range(20):
            d = _distractor(rng)
            r = 0.5 * float(np.hypot(*d.extents[:2]))
            ang = rng.uniform(0, 2 * np.pi)
            rad = r_obj + r + rng.uniform(0.03, 0.15)
            centre = rad * np.array([np.cos(ang), np.sin(ang), 0.0])
            if all(np.linalg.norm(centre[:2] - o.bounds.mean(axis=0)[:2]) >
                   r + 0.5 * float(np.hypot(*o.extents[:2])) + 0.02 for o in others):
                d.apply_translation(centre)
                others.append(d)
                break
    table = trimesh.creation.box((table_size, table_size, TABLE_THICKNESS))
    table.apply_translation([0.0, 0.0, -TABLE_THICKNESS / 2])
    target = obj.bounds.mean(axis=0)
    dist = float(rng.uniform(*distance))
    elev = np.radians(float(rng.uniform(*elevation_deg)))
    pose = camera_looking_at(target, dist, elev, float(rng.uniform(0, 2 * np.pi)))
    to_cam = np.linalg.inv(pose)
    scene = trimesh.util.concatenate([table, obj] + others)
    scene_cam = scene.copy().apply_transform(to_cam)
    obj_cam = obj.copy().apply_transform(to_cam)
    clean = render_depth_image(scene_cam, camera)
    alone = render_depth_image(obj_cam, camera)
    mask = np.isfinite(alone) & (np.abs(alone - np.nan_to_num(clean, nan=np.inf)) < 1e-6)
    depth = clean if noise is None else render_depth_image(
        scene_cam, camera, noise=noise, seed=int(rng.integers(2**31)))
    meta = {"name": name, "distance_m": dist, "elevation_deg": float(np.degrees(elev)),
            "n_distractors": len(others), "noise": None if noise is None else "kinect"}
    return TableScene(name, obj, others, camera, pose, depth, mask, meta)


def write_table_scene(scene: TableScene, folder) -> dict:
    """Write a scene as a robot's driver would, and its truth beside it.

    Files: ``depth.png`` (16-bit, millimetres; 0 where no return), ``intrinsics.json``
    (``fx fy cx cy width height``), ``camera_pose.txt`` (camera to world, 4 x 4),
    ``object.stl`` (the true object, world frame), ``object_mask.png`` (where the object is
    seen) and ``scene.json`` (how it was made).

    Returns
    -------
    dict
        Name -> path of every file written.
    """
    import imageio.v3 as iio

    from .io import atomic_write, write_json_atomic, write_mesh

    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise InputError(f"{folder} is a file; a scene is written into a folder")
    folder.mkdir(parents=True, exist_ok=True)
    mm = np.where(np.isfinite(scene.depth), np.round(scene.depth * 1000.0), 0)
    paths = {}
    for name, image in (("depth.png", np.clip(mm, 0, 65535).astype(np.uint16)),
                        ("object_mask.png", (scene.object_mask * 255).astype(np.uint8))):
        with atomic_write(folder / name, "wb") as f:
            f.write(iio.imwrite("<bytes>", image, extension=".png"))
        paths[name] = folder / name
    K = scene.camera.image_intrinsics()
    paths["intrinsics.json"] = write_json_atomic(folder / "intrinsics.json", {
        "fx": K.fx, "fy": K.fy, "cx": K.cx, "cy": K.cy, "width": K.width, "height": K.height})
    with atomic_write(folder / "camera_pose.txt", "w") as f:
        np.savetxt(f, scene.camera_pose, fmt="%.9f")
    paths["camera_pose.txt"] = folder / "camera_pose.txt"
    paths["object.stl"] = write_mesh(folder / "object.stl", scene.object_mesh)
    paths["scene.json"] = write_json_atomic(folder / "scene.json", scene.meta)
    return paths


def read_camera_pose(path) -> np.ndarray:
    """A camera-to-world pose from a text file (4 x 4 numbers) or JSON (a 4 x 4 list, or
    ``{"camera_pose": ...}``), checked to be rigid."""
    path = Path(path)
    if not path.is_file():
        raise InputError(f"{path}: no such camera pose file")
    try:
        if path.suffix.lower() == ".json":
            data = json.loads(path.read_text())
            if isinstance(data, dict):
                data = data.get("camera_pose", data.get("pose"))
            T = np.asarray(data, dtype=np.float64)
        else:
            T = np.loadtxt(path, dtype=np.float64)
    except (ValueError, TypeError) as exc:
        raise InputError(f"{path}: cannot read a 4 x 4 pose ({one_line(exc)})") from None
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise InputError(f"{path}: expected a 4 x 4 camera-to-world transform; got shape {T.shape}")
    R = T[:3, :3]
    if not (np.allclose(T[3], [0, 0, 0, 1], atol=1e-6) and np.allclose(R @ R.T, np.eye(3), atol=1e-4)
            and np.linalg.det(R) > 0):
        raise InputError(f"{path}: the camera pose is not a rigid transform")
    return T

"""The table an object stands on, as a plane: its equation, heights above it, its box.

A table top is the plane ``n . p + d = 0`` with the unit normal ``n`` pointing up, in
whatever frame the caller works in (a camera's optical frame, an object's own frame).  The
heights of points above it are ``n . p + d``; a box a few centimetres thick whose top face
lies on the plane stands in for the table where something must collide with it (the hand's
guarded moves of :mod:`visuotactile.sensing.guarded_touch`, the grasp execution and lift
test of :mod:`visuotactile.grasping`).  The table-top protocol of Watkins-Valls et al. 2019
(objects standing on a table) and issue 19 need it at every stage, so it lives below them all.

>>> import numpy as np
>>> floor = check_plane([0.0, 0.0, 2.0, 0.0])      # z = 0, normal scaled to unit length
>>> plane_height(floor, [[0.0, 0.0, 0.3]]).round(3).tolist()
[0.3]
>>> T = np.eye(4); T[2, 3] = 1.0                     # a frame whose origin is 1 m up
>>> plane_in_frame(floor, T).round(3).tolist()       # in that frame the table is z = -1
[0.0, 0.0, 1.0, 1.0]
"""
from __future__ import annotations

import numpy as np
import trimesh

from .errors import InputError

__all__ = ["TABLE_THICKNESS", "TABLE_SIZE", "check_plane", "plane_height", "plane_in_frame",
           "frame_with_z",
           "table_box_pose", "table_slab"]

#: thickness of a simulated table top, metres
TABLE_THICKNESS = 0.02
#: side of a simulated table top, metres
TABLE_SIZE = 1.2


def check_plane(plane) -> np.ndarray:
    """A plane ``n . p + d = 0`` as (4,) floats with a unit normal ``n``.

    Parameters
    ----------
    plane : (4,) float
        ``(n_x, n_y, n_z, d)``, the normal of any non-zero length.

    Returns
    -------
    (4,) float
        The same plane, normalised.
    """
    p = np.asarray(plane, dtype=np.float64).reshape(-1)
    if p.shape != (4,) or not np.isfinite(p).all():
        raise InputError(f"a table plane is 4 finite numbers (n, d with n . p + d = 0); got "
                         f"shape {p.shape}")
    norm = np.linalg.norm(p[:3])
    if norm < 1e-9:
        raise InputError("a table plane needs a non-zero normal")
    return p / norm


def plane_height(plane, points) -> np.ndarray:
    """Signed heights of points above the plane (metres; negative inside the table)."""
    p = check_plane(plane)
    return np.asarray(points, dtype=np.float64) @ p[:3] + p[3]


def plane_in_frame(plane, transform) -> np.ndarray:
    """The plane expressed in another frame.

    Parameters
    ----------
    plane : (4,) float
        The plane in frame A.
    transform : (4, 4) float
        Frame B to frame A (a point ``q`` of B is ``R q + t`` in A).

    Returns
    -------
    (4,) float
        The plane in frame B: ``(R^T n, n . t + d)``.
    """
    p = check_plane(plane)
    T = np.asarray(transform, dtype=np.float64)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise InputError(f"a frame transform is a finite 4x4 matrix; got shape {T.shape}")
    return np.r_[T[:3, :3].T @ p[:3], float(p[:3] @ T[:3, 3] + p[3])]


def frame_with_z(z) -> np.ndarray:
    """A rotation whose third column is the unit vector ``z`` (its first two columns: an
    orthonormal basis of the plane normal to it)."""
    helper = np.array([1.0, 0.0, 0.0]) if abs(z[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    x = np.cross(helper, z)
    x /= np.linalg.norm(x)
    return np.column_stack([x, np.cross(z, x), z])


def table_box_pose(plane, center, thickness: float = TABLE_THICKNESS) -> np.ndarray:
    """Pose (4x4) of a table-top box ``thickness`` thick whose top face lies on the plane,
    centred under ``center`` (a point above the table, e.g. the object's centre); its +z is
    the plane's normal."""
    p = check_plane(plane)
    c = np.asarray(center, dtype=np.float64).reshape(3)
    T = np.eye(4)
    T[:3, :3] = frame_with_z(p[:3])
    T[:3, 3] = c - (float(c @ p[:3] + p[3]) + 0.5 * thickness) * p[:3]
    return T


def table_slab(plane, center, size: float = TABLE_SIZE,
               thickness: float = TABLE_THICKNESS) -> trimesh.Trimesh:
    """The table top as a box mesh, ``size`` square (see :func:`table_box_pose`)."""
    box = trimesh.creation.box((size, size, thickness))
    box.apply_transform(table_box_pose(plane, center, thickness))
    return box

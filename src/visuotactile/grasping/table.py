"""The table under the object: its plane, gravity and box, and the grasps it leaves feasible.

An object a robot grasps stands on a table; a hand pose that would put the palm or a finger
into the table cannot be executed, however good its contacts (Watkins-Valls et al. 2019 grasp
objects standing on a table; issue 19's table-top protocol).  The table is the plane
``n . p + d = 0`` with ``n`` up, in the frame grasps are planned in.  It comes from the
user's cloud by the RANSAC fit that scene completion uses
(:func:`visuotactile.segmentation.segment_scene`), or, in the table-top benchmark
(:mod:`visuotactile.grasping.evaluate`), from the camera's pose: the benchmark plans and
lifts in the camera's optical frame (+z forward, +y down) while the scene is built in a world
frame whose table top is ``z = 0`` with +z up (:mod:`visuotactile.tabletop`), so for a
camera-to-world pose ``T = [R | t]`` a camera point ``p`` stands ``R[2] . p + t_z`` above the
table: ``n = R[2]``, ``d = t_z`` (:func:`plane_from_camera_pose`).  Gravity is then
``-9.81 n``; a camera looking down at ``e`` degrees sees it along ``(0, cos e, sin e)``,
mostly its own +y, partly forward.  The same plane gives the table's box for the kinematic
execution on the true object (an obstacle the hand stops on) and for the MuJoCo lift test
(:mod:`visuotactile.grasping.lift`).

The plane's geometry (its equation, heights, the table's box) is :mod:`visuotactile.plane`;
the hand's height above it is :func:`visuotactile.hand.clearance.hand_clearance`, in closed
form.  Both are re-exported here.

>>> import numpy as np
>>> from visuotactile.tabletop import camera_looking_at
>>> cam = camera_looking_at([0.0, 0.0, 0.05], 0.8, np.radians(40.0), 0.0)
>>> plane = plane_from_camera_pose(cam)            # the table z = 0, in the camera frame
>>> bool(abs(plane_height(plane, [[0.0, 0.0, 0.8]])[0] - 0.05) < 1e-9)   # the target, 5 cm up
True
>>> (gravity_from_plane(plane).round(2) + 0.0).tolist()  # down, for a camera looking down 40 deg
[0.0, 7.51, 6.31]
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..hand.clearance import hand_clearance
from ..hand.kinematics import HandConfig
from ..plane import (TABLE_SIZE, TABLE_THICKNESS, check_plane, plane_height, table_box_pose,
                     table_slab)

__all__ = ["TABLE_TOLERANCE", "GRAVITY", "TABLE_SIZE", "TABLE_THICKNESS", "check_plane",
           "hand_clearance", "table_feasible", "plane_from_camera_pose", "gravity_from_plane",
           "plane_height", "table_box_pose", "table_slab"]

#: how far a link may dip below the fitted plane before the grasp counts as colliding with
#: the table, metres: the plane of a noisy cloud is a few millimetres thick, and a fingertip
#: that grazes the table as it closes is stopped by it, not blocked from the grasp
TABLE_TOLERANCE = 0.003
#: standard gravity, m/s^2
GRAVITY = 9.81


def table_feasible(hand, pose, config, plane, tolerance: float = TABLE_TOLERANCE,
                   preshape=None) -> bool:
    """Whether a grasp stays clear of the table, both with the hand as it arrives at the
    pose (open, or pre-shaped) and closed (as it holds).

    Parameters
    ----------
    hand, pose, config, plane
        As in :func:`hand_clearance`; ``config`` is the closed grasp.
    tolerance : float
        Metres a link may dip below the plane (:data:`TABLE_TOLERANCE`).
    preshape : visuotactile.hand.HandConfig, optional
        The posture the hand approached with; the open hand at ``config``'s spread if
        omitted.
    """
    open_hand = HandConfig(spread=config.spread) if preshape is None else preshape
    return (hand_clearance(hand, pose, open_hand, plane) >= -tolerance
            and hand_clearance(hand, pose, config, plane) >= -tolerance)


def plane_from_camera_pose(camera_pose, table_height: float = 0.0) -> np.ndarray:
    """The world plane ``z = table_height`` (+z up) in a camera's optical frame.

    Parameters
    ----------
    camera_pose : (4, 4) float
        Camera to world.
    table_height : float
        World height of the table top, metres.

    Returns
    -------
    (4,) float
        ``(n, d)`` with ``n . p + d`` the height of a camera-frame point above the table.
    """
    T = np.asarray(camera_pose, dtype=np.float64)
    if T.shape != (4, 4) or not np.isfinite(T).all():
        raise InputError(f"a camera pose is a finite 4x4 transform; got shape {T.shape}")
    R = T[:3, :3]
    if not np.allclose(R @ R.T, np.eye(3), atol=1e-6):
        raise InputError("the camera pose's rotation is not orthonormal")
    return np.r_[R[2], T[2, 3] - float(table_height)]


def gravity_from_plane(plane, g: float = GRAVITY) -> np.ndarray:
    """Gravity in the plane's frame: ``g`` m/s^2 straight down into the table."""
    return -float(g) * check_plane(plane)[:3]

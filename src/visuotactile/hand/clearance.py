"""How far the hand stays above a plane (a table), in closed form.

Each of the hand's collision primitives (a box palm and knuckles, capsule fingers,
:mod:`visuotactile.hand.kinematics`) is tested against the half-space below the plane: a box
reaches ``c . n + d - sum_i h_i |a_i . n|`` from its centre ``c``, half extents ``h_i`` and
axes ``a_i``; a capsule the lower of its segment's ends minus its radius.  Both the guarded
moves of :mod:`visuotactile.sensing.guarded_touch` (a move starts with the open hand above
the table) and the grasp planner of :mod:`visuotactile.grasping` (a grasp that enters the
table is infeasible) ask it, so it lives with the hand, below both.

>>> import numpy as np
>>> from visuotactile.hand import BarrettHand, HandConfig
>>> floor = np.array([0.0, 0.0, 1.0, 0.0])                  # z = 0, the hand above it
>>> up = np.eye(4); up[2, 3] = 0.2                           # palm 20 cm up, facing up
>>> bool(hand_clearance(BarrettHand(), up, HandConfig(), floor) > 0.1)
True
"""
from __future__ import annotations

import numpy as np

from ..plane import check_plane

__all__ = ["hand_clearance"]


def hand_clearance(hand, pose, config, plane) -> float:
    """Signed distance of the lowest point of the hand above a plane.

    Parameters
    ----------
    hand : visuotactile.hand.BarrettHand
    pose : (4, 4) float
        Palm pose, the plane's frame.
    config : visuotactile.hand.HandConfig
    plane : (4,) float
        ``n . p + d = 0``; the hand is meant to stay on the side ``n`` points to.

    Returns
    -------
    float
        Metres; negative where a link reaches below the plane.
    """
    plane = check_plane(plane)
    n, d = plane[:3], plane[3]
    poses = hand.link_poses(config, np.asarray(pose, np.float64))
    shapes = hand.link_shapes()
    height = poses[:, :3, 3] @ n + d
    # each primitive's axes projected on the normal (rows: links, columns: axes)
    along = np.abs(np.einsum("lij,i->lj", poses[:, :3, :3], n))
    low = np.empty(len(shapes))
    for i, s in enumerate(shapes):
        if s.kind == "box":
            low[i] = height[i] - 0.5 * float(np.dot(s.size, along[i]))
        else:
            radius, length = s.size
            low[i] = height[i] - 0.5 * length * along[i, 2] - radius
    return float(low.min())

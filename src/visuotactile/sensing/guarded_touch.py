"""Touches from guarded moves of a simulated Barrett hand, the paper's live protocol.

For its *Holdout Live* data Watkins-Valls et al. 2019 placed the Barrett hand behind the
fixed object (on the side the camera cannot see) and made "6 exploratory guarded motions
where the fingers closed towards the object.  Each finger stopped independently when
contact was made"; the contact points form the tactile cloud (REFERENCE.md section 3).
:func:`guarded_touch` repeats this in simulation with the hand model of
:mod:`visuotactile.grasping`: each move approaches the object from behind, towards the
camera, until the hand touches, then closes every finger until it touches (no breakaway:
a finger stops at its first contact).  It is the alternative to Algorithm 1
(:func:`visuotactile.sensing.touch.algorithm1`) that ``visuotactile evaluate --touch hand``
uses.
"""
from __future__ import annotations

import numpy as np

from ..errors import InputError
from ..grasping.autograsp import approach_to_contact, auto_grasp
from ..grasping.collision import ObjectCollider
from ..grasping.hand import HandConfig, palm_pose_from_approach

__all__ = ["guarded_touch", "N_MOVES"]

#: guarded moves per object in the paper's live experiments
N_MOVES = 6
#: clearance between the object's bounding sphere and the open hand at each start, metres
_STANDOFF = 0.06
#: fraction of the object's projected extent over which the moves' axes are spread
_SPREAD_FRACTION = 0.6


def guarded_touch(mesh, camera_position=(0.0, 0.0, 0.0), n_moves: int = N_MOVES, seed=0,
                  collider: ObjectCollider | None = None) -> np.ndarray:
    """Contact points of guarded moves of the hand behind an object.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The object in the camera frame (metres).
    camera_position : (3,) float
        Where the camera is, in the same frame (the optical frame's origin by default);
        the hand works on the object's far side and moves towards the camera.
    n_moves : int
        Guarded moves (6 in the paper).
    seed : int or numpy.random.Generator
        Draws each move's axis offset, hand roll and finger spread.
    collider : ObjectCollider, optional
        A collider already built for ``mesh``.

    Returns
    -------
    (K, 3) float
        Contact points on the object's surface, in the mesh's frame; moves that miss the
        object add none.

    Examples
    --------
    >>> import trimesh
    >>> ball = trimesh.creation.icosphere(3, radius=0.05)
    >>> _ = ball.apply_translation([0.0, 0.0, 1.0])
    >>> pts = guarded_touch(ball, seed=0)
    >>> bool(pts[:, 2].max() > 1.049)       # the palm met the back of the ball
    True
    """
    if int(n_moves) < 1:
        raise InputError(f"need at least one guarded move; got n_moves={n_moves}")
    collider = collider if collider is not None else ObjectCollider(mesh)
    mesh = collider.mesh
    rng = np.random.default_rng(seed)
    camera = np.asarray(camera_position, dtype=np.float64).reshape(3)
    center = collider.center
    towards = camera - center
    dist = np.linalg.norm(towards)
    if not dist > collider.radius:
        raise InputError(f"the camera at {camera.tolist()} is inside the object's bounding sphere "
                         f"(radius {collider.radius:.3f} m around {center.round(3).tolist()}); "
                         f"guarded moves need it outside")
    towards /= dist
    # the plane of the hand's approach axes, and the object's extent in it
    frame = palm_pose_from_approach(center, towards)
    e1, e2 = frame[:3, 0], frame[:3, 1]
    rel = mesh.vertices - center
    half1 = 0.5 * float(np.ptp(rel @ e1))
    half2 = 0.5 * float(np.ptp(rel @ e2))
    mid1 = 0.5 * float((rel @ e1).max() + (rel @ e1).min())
    mid2 = 0.5 * float((rel @ e2).max() + (rel @ e2).min())
    behind = collider.radius + _STANDOFF
    points = []
    for _ in range(int(n_moves)):
        a, b = rng.uniform(-_SPREAD_FRACTION, _SPREAD_FRACTION, size=2)
        roll = rng.uniform(0.0, np.pi)
        spread = rng.uniform(0.0, np.pi / 2.0)
        start_at = center + (mid1 + a * half1) * e1 + (mid2 + b * half2) * e2 - behind * towards
        start = palm_pose_from_approach(start_at, towards, roll)
        open_hand = HandConfig(spread=spread)
        pose, touched = approach_to_contact(collider, start, open_hand,
                                            max_distance=2.0 * behind)
        if not touched:
            continue
        config = auto_grasp(collider, pose, open_hand, breakaway=False)
        contacts = collider.contacts(collider.hand.link_poses(config, pose))
        points.append(contacts.points)
    if not points:
        return np.zeros((0, 3))
    return np.vstack(points)

"""Touches from guarded moves of a simulated Barrett hand, the paper's live protocol.

For its *Holdout Live* data Watkins-Valls et al. 2019 placed the Barrett hand behind the
fixed object (on the side the camera cannot see) and made "6 exploratory guarded motions
where the fingers closed towards the object.  Each finger stopped independently when
contact was made"; the contact points form the tactile cloud (docs/architecture.md, section 3).
:func:`guarded_touch` repeats this in simulation with the hand model of
:mod:`visuotactile.grasping`: each move approaches the object from behind, towards the
camera, until the hand touches, then closes every finger until it touches (no breakaway:
a finger stops at its first contact).  It is the alternative to Algorithm 1
(:func:`visuotactile.sensing.touch.algorithm1`) that ``visuotactile evaluate --touch hand``
and ``visuotactile dataset build --touch-model hand`` use.

Two things make it cheap enough to run for every view of a dataset: the collider is built
once per object in the object's own frame (only the camera's position changes between
views), and the fingers close in steps of :data:`TOUCH_JOINT_STEP`, four times GraspIt!'s,
each colliding step being bisected to the 0.2 mm contact threshold as before, so the
contacts are as exact and only thin features narrower than one step can be missed.
"""
from __future__ import annotations

import numpy as np
import trimesh

from ..errors import InputError
from ..hand.collision import ObjectCollider
from ..hand.kinematics import HandConfig, palm_pose_from_approach
from ..hand.motion import approach_to_contact, auto_grasp

__all__ = ["guarded_touch", "guarded_moves", "N_MOVES", "TOUCH_JOINT_STEP"]

#: guarded moves per object in the paper's live experiments
N_MOVES = 6
#: finger closing step of a guarded move, radians (GraspIt!'s autoGrasp uses 0.01; the
#: colliding step is bisected to the contact threshold either way)
TOUCH_JOINT_STEP = 0.04
#: clearance between the object's bounding sphere and the open hand at each start, metres
_STANDOFF = 0.06
#: fraction of the object's projected extent over which the moves' axes are spread
_SPREAD_FRACTION = 0.6
#: how often a start pose that already touches the object is moved back by the standoff
_BACK_OFF_TRIES = 3
#: a contact farther than this from the object's surface is dropped, metres: the extreme
#: points of a flat palm's contact patch on a curved surface can lie off the surface
MAX_CONTACT_GAP = 0.001


def guarded_moves(mesh, camera_position=(0.0, 0.0, 0.0), n_moves: int = N_MOVES, seed=0,
                  collider: ObjectCollider | None = None,
                  joint_step: float = TOUCH_JOINT_STEP) -> tuple[np.ndarray, np.ndarray]:
    """Contact points of guarded moves behind an object, and the move that made each.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The object (metres), in any frame; ``camera_position`` is given in the same frame.
    camera_position : (3,) float
        Where the camera is; the hand works on the object's far side and moves towards it.
    n_moves : int
        Guarded moves (6 in the paper); 0 gives no contacts.
    seed : int or numpy.random.Generator
        Draws each move's axis offset, hand roll and finger spread.
    collider : ObjectCollider, optional
        A collider already built for ``mesh`` (build it once per object: it does not
        depend on the camera).
    joint_step : float
        Finger closing step, radians (module docstring).

    Returns
    -------
    points : (K, 3) float
        Contact points on the object's surface (within :data:`MAX_CONTACT_GAP`), in the
        mesh's frame.
    moves : (K,) int
        The move (0 to ``n_moves - 1``) of each contact; moves that miss add none.
    """
    if int(n_moves) < 0:
        raise InputError(f"the number of guarded moves must be >= 0; got n_moves={n_moves}")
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
    points, moves = [], []
    for move in range(int(n_moves)):
        a, b = rng.uniform(-_SPREAD_FRACTION, _SPREAD_FRACTION, size=2)
        roll = rng.uniform(0.0, np.pi)
        spread = rng.uniform(0.0, np.pi / 2.0)
        open_hand = HandConfig(spread=spread)
        local = collider.hand.link_poses(open_hand)
        start_at = center + (mid1 + a * half1) * e1 + (mid2 + b * half2) * e2 - behind * towards
        # A start that already touches (a wide hand behind a long object) would report
        # contacts inside the object: such a move starts farther back instead.
        for _ in range(_BACK_OFF_TRIES):
            start = palm_pose_from_approach(start_at, towards, roll)
            if not collider.any_collision(start @ local):
                break
            start_at = start_at - _STANDOFF * towards
        else:
            continue
        travel = float(np.dot(center - start_at, towards)) + behind
        pose, touched = approach_to_contact(collider, start, open_hand, max_distance=travel)
        if not touched:
            continue
        config = auto_grasp(collider, pose, open_hand, breakaway=False, step=joint_step)
        found = collider.contacts(collider.hand.link_poses(config, pose)).points
        if len(found):
            _, gap, _ = trimesh.proximity.closest_point(mesh, found)
            found = found[gap <= MAX_CONTACT_GAP]
        points.append(found)
        moves.append(np.full(len(found), move, dtype=np.int64))
    if not points:
        return np.zeros((0, 3)), np.zeros(0, dtype=np.int64)
    return np.vstack(points), np.concatenate(moves)


def guarded_touch(mesh, camera_position=(0.0, 0.0, 0.0), n_moves: int = N_MOVES, seed=0,
                  collider: ObjectCollider | None = None,
                  joint_step: float = TOUCH_JOINT_STEP) -> np.ndarray:
    """Contact points of guarded moves of the hand behind an object.

    The points of :func:`guarded_moves`, without the move of each.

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
    joint_step : float
        Finger closing step, radians.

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
    return guarded_moves(mesh, camera_position, n_moves, seed, collider, joint_step)[0]

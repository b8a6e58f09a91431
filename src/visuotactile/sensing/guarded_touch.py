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

Three things make it cheap enough to run for every view of a dataset: the collider is built
once per object in the object's own frame (only the camera's position changes between
views); the fingers close in steps of :data:`TOUCH_JOINT_STEP`, four times GraspIt!'s,
each colliding step being bisected to the 0.2 mm contact threshold as before, so the
contacts are as exact and only thin features narrower than one step can be missed; and
each finger's closing is swept in one batch (:func:`visuotactile.hand.motion.guarded_close`,
autoGrasp without breakaway, to within the bisection's tolerance), which asks fcl only
where a clearance bound cannot rule a contact out.

On a table (``table=``, the plane of :mod:`visuotactile.plane`) a robot cannot reach under
the object: the line of sight of a camera looking down at it comes from below the table
top on the far side.  The moves then approach horizontally, along the line of sight
projected on the table, each start raised until the open hand clears the table top by
:data:`TABLE_CLEARANCE`, and the hand stops on the table as on the object (a finger closing
onto the table top stops there); only the contacts on the object are kept.
"""
from __future__ import annotations

from dataclasses import dataclass, replace

import numpy as np

from ..errors import InputError
from ..hand.clearance import hand_clearance
from ..hand.collision import ObjectCollider
from ..hand.kinematics import HandConfig, palm_pose_from_approach
from ..hand.motion import approach_to_contact, guarded_close
from ..plane import check_plane, table_slab
from .free_space import HandSweep

__all__ = ["guarded_touch", "guarded_moves", "random_moves", "execute_move", "GuardedMove",
           "MoveResult", "N_MOVES", "TOUCH_JOINT_STEP", "TABLE_CLEARANCE", "table_obstacles",
           "level_approach", "raise_above_table"]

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
#: how far above the table top the open hand starts a move, metres
TABLE_CLEARANCE = 0.005


@dataclass(frozen=True, eq=False)
class GuardedMove:
    """One guarded move of the hand, as a robot would execute it.

    The palm starts at ``start`` with the fingers open at ``spread``, moves along its
    approach axis (``start[:3, 2]``) until a link touches, at most ``travel`` metres, then
    closes every finger until it touches (:func:`execute_move`).

    Attributes
    ----------
    start : (4, 4) float
        Palm-to-frame transform at the start (the frame of the object or camera it was
        planned in).
    spread : float
        Finger spread, radians.
    travel : float
        Longest approach, metres.
    roll : float
        The hand's roll about the approach axis, radians (already part of ``start``; kept
        to describe the move).
    """

    start: np.ndarray
    spread: float
    travel: float
    roll: float = 0.0

    @property
    def direction(self) -> np.ndarray:
        """Unit approach direction."""
        return self.start[:3, 2].copy()

    @property
    def position(self) -> np.ndarray:
        """Palm-face centre at the start."""
        return self.start[:3, 3].copy()

    def transformed(self, T) -> "GuardedMove":
        """The same move expressed in another frame (``T`` maps this frame to it)."""
        return replace(self, start=np.asarray(T, dtype=np.float64) @ self.start)

    def to_dict(self) -> dict:
        """JSON-ready: the start pose as a 4x4 nested list, direction, spread, roll, travel."""
        return {"start_pose": self.start.tolist(), "direction": self.direction.tolist(),
                "spread_rad": float(self.spread), "roll_rad": float(self.roll),
                "travel_m": float(self.travel)}


@dataclass
class MoveResult:
    """What one executed guarded move felt.

    Attributes
    ----------
    points : (K, 3) float
        Contacts on the object's surface (within :data:`MAX_CONTACT_GAP`), in the move's frame.
    touched : bool
        Whether the approach touched anything (the object, or the table of
        :func:`table_obstacles`: a move stopped by the table has no points).
    palm_pose : (4, 4) float or None
        Where the palm stopped (None if the move could not start clear of the object).
    config : HandConfig or None
        The closed fingers.
    start : (4, 4) float or None
        Where the palm started (after any back-off; None if it could not start clear).
    """

    points: np.ndarray
    touched: bool
    palm_pose: np.ndarray | None = None
    config: HandConfig | None = None
    start: np.ndarray | None = None

    def sweep(self, spread: float) -> HandSweep | None:
        """The volume the move swept (:class:`~.free_space.HandSweep`), or None if it never
        started; ``spread`` is the move's finger spread."""
        if self.start is None or self.palm_pose is None:
            return None
        closed = self.config.to_array() if self.touched and self.config is not None else None
        return HandSweep(self.start, self.palm_pose, spread, closed)


def level_approach(towards, table) -> np.ndarray:
    """A unit approach along the table: ``towards`` projected on the table's plane.

    Parameters
    ----------
    towards : (3,) float
        The wanted direction (e.g. from the object to the camera).
    table : (4,) float
        The table plane (:func:`visuotactile.plane.check_plane`).

    Returns
    -------
    (3,) float
        Unit and level; for a ``towards`` straight up or down, any level direction.
    """
    up = check_plane(table)[:3]
    d = np.asarray(towards, dtype=np.float64).reshape(3)
    d = d - float(d @ up) * up
    if np.linalg.norm(d) < 1e-9:
        d = np.cross(up, [1.0, 0.0, 0.0] if abs(up[0]) < 0.9 else [0.0, 1.0, 0.0])
    return d / np.linalg.norm(d)


def raise_above_table(hand, start, spread: float, table,
                      clearance: float = TABLE_CLEARANCE) -> np.ndarray:
    """The start pose moved straight up until the open hand clears the table top.

    Parameters
    ----------
    hand : visuotactile.hand.BarrettHand
    start : (4, 4) float
        Palm pose, the table's frame.
    spread : float
        Finger spread of the open hand, radians.
    table : (4,) float
        The table plane.
    clearance : float
        Least height of the open hand above the table, metres.

    Returns
    -------
    (4, 4) float
        ``start`` if already clear, else raised by the shortfall (the hand's height is
        linear in a vertical translation, so one step is exact).
    """
    plane = check_plane(table)
    start = np.array(start, dtype=np.float64)
    short = clearance - hand_clearance(hand, start, HandConfig(spread=spread), plane)
    if short > 0:
        start[:3, 3] += short * plane[:3]
    return start


def table_obstacles(collider: ObjectCollider, table) -> ObjectCollider:
    """The object and the table top together, for the hand to stop on both.

    Parameters
    ----------
    collider : ObjectCollider
        The object.
    table : (4,) float
        The table plane in the collider's frame.

    Returns
    -------
    ObjectCollider
        Of the object's mesh and a table slab under it (:func:`visuotactile.plane.table_slab`).
    """
    slab = table_slab(check_plane(table), collider.center)
    return ObjectCollider([collider.mesh, slab], collider.hand)


def random_moves(collider: ObjectCollider, camera_position, n_moves: int, rng,
                 table=None) -> list:
    """The paper's random guarded moves behind an object (not yet executed).

    Each move approaches along the camera's line of sight (from the far side towards the
    camera), its axis offset uniformly over :data:`_SPREAD_FRACTION` of the object's extent
    across that line, with a uniform roll in [0, pi) and spread in [0, pi/2].  On a table
    the approach is the line of sight made level (:func:`level_approach`) and each start is
    raised until the open hand clears the table (:func:`raise_above_table`).

    Parameters
    ----------
    collider : ObjectCollider
        The object (its mesh gives the extent).
    camera_position : (3,) float
        In the collider's frame.
    n_moves : int
    rng : numpy.random.Generator
        Draws, per move: the two offsets, the roll, the spread.
    table : (4,) float, optional
        The table plane the object stands on, in the collider's frame.

    Returns
    -------
    list of GuardedMove
        In the collider's frame.
    """
    mesh = collider.mesh
    camera = np.asarray(camera_position, dtype=np.float64).reshape(3)
    center = collider.center
    towards = camera - center
    dist = np.linalg.norm(towards)
    if not dist > collider.radius:
        raise InputError(f"the camera at {camera.tolist()} is inside the object's bounding sphere "
                         f"(radius {collider.radius:.3f} m around {center.round(3).tolist()}); "
                         f"guarded moves need it outside")
    towards /= dist
    if table is not None:
        towards = level_approach(towards, table)
    # the plane of the hand's approach axes, and the object's extent in it
    frame = palm_pose_from_approach(center, towards)
    e1, e2 = frame[:3, 0], frame[:3, 1]
    rel = mesh.vertices - center
    half1 = 0.5 * float(np.ptp(rel @ e1))
    half2 = 0.5 * float(np.ptp(rel @ e2))
    mid1 = 0.5 * float((rel @ e1).max() + (rel @ e1).min())
    mid2 = 0.5 * float((rel @ e2).max() + (rel @ e2).min())
    behind = collider.radius + _STANDOFF
    out = []
    for _ in range(int(n_moves)):
        a, b = rng.uniform(-_SPREAD_FRACTION, _SPREAD_FRACTION, size=2)
        roll = rng.uniform(0.0, np.pi)
        spread = rng.uniform(0.0, np.pi / 2.0)
        start_at = center + (mid1 + a * half1) * e1 + (mid2 + b * half2) * e2 - behind * towards
        start = palm_pose_from_approach(start_at, towards, roll)
        if table is not None:
            start = raise_above_table(collider.hand, start, spread, table)
        travel = float(np.dot(center - start_at, towards)) + behind
        out.append(GuardedMove(start, float(spread), travel, float(roll)))
    return out


def execute_move(collider: ObjectCollider, move: GuardedMove,
                 joint_step: float = TOUCH_JOINT_STEP,
                 obstacles: ObjectCollider | None = None) -> MoveResult:
    """Execute one guarded move on an object: approach to contact, then close the fingers.

    A start that already touches the object (a wide hand behind a long object) would
    report contacts inside it: such a move starts :data:`_STANDOFF` farther back, up to
    :data:`_BACK_OFF_TRIES` times, travelling as much farther.

    Parameters
    ----------
    collider : ObjectCollider
        The object, in the move's frame.
    move : GuardedMove
    joint_step : float
        Finger closing step, radians (module docstring).
    obstacles : ObjectCollider, optional
        What the hand stops on, if more than the object (the object and its table,
        :func:`table_obstacles`); the contacts kept are those on ``collider``'s object.

    Returns
    -------
    MoveResult
    """
    stops = collider if obstacles is None else obstacles
    open_hand = HandConfig(spread=move.spread)
    local = collider.hand.link_poses(open_hand)
    start = np.array(move.start, dtype=np.float64)
    axis = start[:3, 2].copy()
    travel = float(move.travel)
    for _ in range(_BACK_OFF_TRIES):
        if not stops.any_collision(start @ local):
            break
        start[:3, 3] = start[:3, 3] - _STANDOFF * axis
        travel += _STANDOFF
    else:
        return MoveResult(np.zeros((0, 3)), False)
    pose, touched = approach_to_contact(stops, start, open_hand, max_distance=travel)
    if not touched:
        return MoveResult(np.zeros((0, 3)), False, pose, open_hand, start)
    config = guarded_close(stops, pose, open_hand, step=joint_step)
    found = stops.contacts(collider.hand.link_poses(config, pose)).points
    if len(found):
        found = found[collider.surface_distance(found) <= MAX_CONTACT_GAP]
    return MoveResult(np.asarray(found, dtype=np.float64).reshape(-1, 3), True, pose, config,
                      start)


def guarded_moves(mesh, camera_position=(0.0, 0.0, 0.0), n_moves: int = N_MOVES, seed=0,
                  collider: ObjectCollider | None = None,
                  joint_step: float = TOUCH_JOINT_STEP,
                  table=None, return_sweeps: bool = False) -> tuple:
    """Contact points of guarded moves behind an object, and the move that made each.

    The moves of :func:`random_moves`, each executed by :func:`execute_move`.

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
    table : (4,) float, optional
        The plane of the table the object stands on, in the mesh's frame: moves are level
        and start above it, and the hand stops on it (module docstring).
    return_sweeps : bool
        Also return what each move swept.

    Returns
    -------
    points : (K, 3) float
        Contact points on the object's surface (within :data:`MAX_CONTACT_GAP`), in the
        mesh's frame.
    moves : (K,) int
        The move (0 to ``n_moves - 1``) of each contact; moves that miss add none.
    sweeps : list of HandSweep or None
        With ``return_sweeps``: the volume each move swept, in the mesh's frame, one per
        move in order (None for a move that could not start clear of the object); a move
        that missed swept free space too.
    """
    if int(n_moves) < 0:
        raise InputError(f"the number of guarded moves must be >= 0; got n_moves={n_moves}")
    collider = collider if collider is not None else ObjectCollider(mesh)
    rng = np.random.default_rng(seed)
    plans = random_moves(collider, camera_position, int(n_moves), rng, table=table)
    stops = table_obstacles(collider, table) if table is not None and plans else None
    points, moves, sweeps = [], [], []
    for move, plan in enumerate(plans):
        done = execute_move(collider, plan, joint_step, obstacles=stops)
        sweeps.append(done.sweep(plan.spread))
        if not done.touched:
            continue
        points.append(done.points)
        moves.append(np.full(len(done.points), move, dtype=np.int64))
    out = ((np.vstack(points), np.concatenate(moves)) if points
           else (np.zeros((0, 3)), np.zeros(0, dtype=np.int64)))
    return out + (sweeps,) if return_sweeps else out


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

"""Active touch: the next guarded move goes where the completion is least sure.

The paper's live touches are random guarded moves behind the object (Watkins-Valls et al.
2019, Section VI; :func:`visuotactile.sensing.guarded_touch.random_moves`).  A real touch
costs a robot seconds, so each should go where it changes the shape most.  Peers pick the
next touch by uncertainty: Act-VH (Rustler et al. 2022) the voxel of highest variance
across implicit-surface snapshots, VISHAC (Rustler et al. 2023) the largest eikonal
residual; Smith et al. 2021 ("Active 3D shape reconstruction from vision and touch") learn
a policy.  A completion that runs in some 100 ms lets the choice weigh many whole moves of
the hand instead of single points:

* :func:`candidate_moves` draws guarded moves over the far side of the object as the
  completion sees it (its occupied voxels; no true mesh): approach axes within a cone
  about the camera's line of sight, offsets across it, hand roll and finger spread;
* :func:`score_moves` sweeps the open hand (points sampled on the palm face and the finger
  links) along each approach through the completion's grid, one voxel a step, all
  candidates at once.  With ``p`` the occupancy probability and ``H`` its entropy of a
  voxel the hand covers, the hand reaches step ``j`` only if nothing before it was
  occupied, ``reach_j = prod_{i<j} prod_h (1 - p_{h,i})``.  The ``swept`` score (the
  default) is the entropy the move is expected to test, ``sum_j reach_j sum_h H_{h,j}``:
  uncertain voxels swept on the way (each either stops the hand, a contact, or is found
  empty) and where it lands.  After the palm is expected to land (the step where contact
  becomes more likely than not) the three fingers close as in a guarded move, each until
  its own first contact, sweeping more of the grid; what they test is added, weighted by
  the chance that the palm touched at all (``fingers``).  The ``contact`` score counts
  only what the contacts inform, since the network takes contacts and not the free space
  the hand crossed: ``sum_j reach_j sum_h p_{h,j} N_{h,j}``, each contact (hand point
  ``h`` meeting an occupied voxel at step ``j``, probability ``reach_j p_{h,j}``) valued by
  ``N``, the entropy at the contact and over :data:`LOOKAHEAD` voxels beyond it towards
  the camera, which the network fills between a contact and the visible surface
  (:func:`contact_value`).  On procedural objects (not the YCB holdout) swept-with-fingers
  and contact-with-fingers chose equally well (docs/results/completion/active_touch.md),
  and the fingers were what helped.  Voxels next to contacts already made count no more
  (``touched``).  A ``focus`` weighs every voxel's worth, e.g. towards where the robot's
  grasp will put its fingers (:mod:`visuotactile.grasping.touch_focus` makes one).
* :func:`choose_move` applies a policy: ``uncertainty`` (the best score), ``candidates``
  (a uniformly random candidate of the same set: the baseline that differs from
  ``uncertainty`` only by the score) or ``random`` (here also a uniformly random
  candidate; the simulation loop gives ``random`` the paper's own moves instead).  The
  ``oracle`` (greedy on the true Jaccard gain) needs the true object and lives with the
  simulation loop, in :mod:`visuotactile.completion.active_touch`.
* :func:`next_move` is the two together for a real robot: the move to make next after a
  completion (``visuotactile complete --next-move``), above the table when it is known.

This module sees only arrays (a grid, probabilities, entropies) or any object carrying
them (``grid``, ``probabilities``, ``uncertainty``, e.g. a
:class:`visuotactile.completion.Completion`), so it stays below the completion layer.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from ..errors import InputError
from ..hand.kinematics import BarrettHand, palm_pose_from_approach
from ..metrics import binary_entropy
from ..plane import check_plane, plane_height
from .guarded_touch import GuardedMove, level_approach, raise_above_table

__all__ = ["POLICIES", "SCORES", "N_CANDIDATES", "MAX_TILT", "LOOKAHEAD", "MoveScores",
           "candidate_moves", "hand_sample_points", "finger_closing_points", "contact_value",
           "score_moves", "choose_move", "check_policy", "next_move", "ROBOT_POLICIES"]

#: the touch policies; ``oracle`` needs the true object (the simulation loop's)
POLICIES = ("random", "candidates", "uncertainty", "oracle")
#: the policies a real robot can follow (no true object): :func:`next_move`'s
ROBOT_POLICIES = ("uncertainty", "candidates")
#: the move scores of :func:`score_moves`
SCORES = ("swept", "contact")
#: voxels beyond a contact, towards the camera, whose entropy the contact informs (the
#: ``contact`` score)
LOOKAHEAD = 4
#: proximal-joint step of the fingers' closing sweep, radians (the tip moves about 1.5 cm)
FINGER_STEP = 0.12
#: candidate moves weighed per touch by default
N_CANDIDATES = 64
#: largest angle between a candidate's approach and the camera's line of sight, radians
MAX_TILT = np.deg2rad(35.0)
#: clearance between the completion's bounding sphere and the open hand at the start, metres
STANDOFF = 0.06
#: fraction of the completion's extent across the approach over which offsets are drawn
SPREAD_FRACTION = 0.6
#: spacing of the hand's sample points, in voxels (and at least :data:`MIN_SPACING` metres)
SPACING_VOXELS = 2.0
MIN_SPACING = 0.010
#: a voxel this likely occupied stops the hand for sure (keeps log(1 - p) finite)
P_MAX = 0.999
#: steps swept at once; a move whose chance to go on falls below exp(_LOG_STOPPED) stops
_CHUNK = 6
_LOG_STOPPED = np.log(1e-4)
_LOG_HALF = np.log(0.5)


def check_policy(policy: str) -> str:
    """``policy`` if it is one of :data:`POLICIES`, else :class:`InputError`.

    >>> check_policy("uncertainty")
    'uncertainty'
    >>> check_policy("greedy")
    Traceback (most recent call last):
    ...
    visuotactile.errors.InputError: unknown touch policy 'greedy'; expected one of random, candidates, uncertainty, oracle
    """
    if policy not in POLICIES:
        raise InputError(f"unknown touch policy {policy!r}; expected one of "
                         f"{', '.join(POLICIES)}")
    return policy


def _arrays(completion=None, grid=None, probabilities=None, uncertainty=None):
    # a duck-typed completion or the arrays themselves
    if completion is not None:
        grid = completion.grid if grid is None else grid
        probabilities = completion.probabilities if probabilities is None else probabilities
        uncertainty = getattr(completion, "uncertainty", None) if uncertainty is None else uncertainty
    if grid is None or probabilities is None:
        raise InputError("active touch needs the completion's grid and occupancy probabilities "
                         "(a network method such as cnn); got none")
    p = np.asarray(probabilities, dtype=np.float32)
    if p.shape != tuple(grid.shape):
        raise InputError(f"probabilities must have the grid's shape {grid.shape}; got {p.shape}")
    h = binary_entropy(p) if uncertainty is None else np.asarray(uncertainty, dtype=np.float32)
    if h.shape != p.shape:
        raise InputError(f"uncertainty must have the grid's shape {grid.shape}; got {h.shape}")
    return grid, p, h


def candidate_moves(completion=None, n: int = N_CANDIDATES, seed=0, camera_position=(0.0, 0.0, 0.0),
                    *, grid=None, probabilities=None, max_tilt: float = MAX_TILT,
                    threshold: float = 0.5, table=None) -> list:
    """Guarded moves over the far side of the object as the completion sees it.

    Parameters
    ----------
    completion : object with ``grid`` and ``probabilities``, optional
        Or give ``grid`` and ``probabilities`` directly.
    n : int
        Candidates (>= 1).
    seed : int or numpy.random.Generator
        Draws, per candidate: the tilt and azimuth of the approach, the two offsets, the
        roll, the spread.  The same seed gives the same candidates.
    camera_position : (3,) float
        In the grid's (camera) frame: the optical frame's origin by default.
    max_tilt : float
        Largest angle between an approach and the line from the object to the camera.
    threshold : float
        Probability above which a voxel counts as the object.
    table : (4,) float, optional
        The plane of the table the object stands on, in the grid's frame: the approaches
        then tilt about the line of sight made level
        (:func:`visuotactile.sensing.guarded_touch.level_approach`), downwards only (an
        upward tilt is mirrored), and each start is raised until the open hand clears the
        table (:func:`visuotactile.sensing.guarded_touch.raise_above_table`).

    Returns
    -------
    list of GuardedMove
        In the grid's frame; each starts behind the object (beyond the completion's
        bounding sphere by :data:`STANDOFF`) and moves towards the camera side.
    """
    grid, p, _ = _arrays(completion, grid, probabilities)
    if int(n) < 1:
        raise InputError(f"need at least one candidate move; got n={n}")
    occupied = np.argwhere(p > threshold)
    if len(occupied) == 0:
        raise InputError(f"the completion has no voxel above probability {threshold}; "
                         "there is no object to place moves around")
    pts = grid.indices_to_points(occupied)
    lo, hi = pts.min(axis=0), pts.max(axis=0)
    center = 0.5 * (lo + hi)
    radius = float(np.linalg.norm(pts - center, axis=1).max()) + grid.voxel_size
    camera = np.asarray(camera_position, dtype=np.float64).reshape(3)
    towards = camera - center
    dist = float(np.linalg.norm(towards))
    if not dist > radius:
        raise InputError(f"the camera at {camera.tolist()} is inside the completion's bounding "
                         f"sphere (radius {radius:.3f} m); moves need it outside")
    towards /= dist
    if table is not None:
        towards = level_approach(towards, table)
    axis_frame = palm_pose_from_approach(center, towards)
    u1, u2 = axis_frame[:3, 0], axis_frame[:3, 1]
    rng = np.random.default_rng(seed)
    behind = radius + STANDOFF
    n = int(n)
    # per candidate, in this order: tilt, azimuth, two offsets, roll, spread
    draws = rng.random((n, 6))
    # uniform over the spherical cap of half-angle max_tilt
    cos_t = 1.0 - draws[:, 0] * (1.0 - np.cos(max_tilt))
    sin_t = np.sqrt(np.maximum(0.0, 1.0 - cos_t ** 2))
    phi = 2.0 * np.pi * draws[:, 1]
    d = (cos_t[:, None] * towards
         + sin_t[:, None] * (np.cos(phi)[:, None] * u1 + np.sin(phi)[:, None] * u2))
    if table is not None:
        # on a table the cone keeps its lower half (an upward tilt mirrored down): a move
        # tilted up starts low behind the object, is raised above the table, and from
        # there rises over what it was meant to touch
        up = check_plane(table)[:3]
        d = d - 2.0 * np.maximum(d @ up, 0.0)[:, None] * up
    roll = np.pi * draws[:, 4]
    spread = 0.5 * np.pi * draws[:, 5]
    frames = _palm_frames(d, roll)                               # (n, 3, 3)
    # the completion's extent across each approach: its hull's vertices suffice
    rel = _hull_points(pts) - center
    x = np.matmul(rel, frames[:, :, :2])                         # (n, P, 2)
    half = 0.5 * (x.max(axis=1) - x.min(axis=1))
    mid = 0.5 * (x.max(axis=1) + x.min(axis=1))
    ab = SPREAD_FRACTION * (2.0 * draws[:, 2:4] - 1.0)
    across = mid + ab * half                                     # (n, 2)
    start_at = (center + across[:, :1] * frames[:, :, 0] + across[:, 1:] * frames[:, :, 1]
                - behind * d)
    hand = BarrettHand() if table is not None else None
    out = []
    for i in range(n):
        start = np.eye(4)
        start[:3, :3] = frames[i]
        start[:3, 3] = start_at[i]
        if table is not None:
            start = raise_above_table(hand, start, float(spread[i]), table)
        out.append(GuardedMove(start, float(spread[i]), 2.0 * behind, float(roll[i])))
    return out


def _palm_frames(z: np.ndarray, roll: np.ndarray) -> np.ndarray:
    """Rotations of :func:`visuotactile.hand.kinematics.palm_pose_from_approach` for many
    approaches ``z`` (unit, (n, 3)) and rolls at once: (n, 3, 3), columns x, y, z."""
    seed = np.where((np.abs(z[:, 0]) < 0.9)[:, None], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0])
    x = np.cross(seed, z)
    x /= np.linalg.norm(x, axis=1, keepdims=True)
    y = np.cross(z, x)
    c, s = np.cos(roll)[:, None], np.sin(roll)[:, None]
    return np.stack([c * x + s * y, -s * x + c * y, z], axis=2)


def _hull_points(pts: np.ndarray) -> np.ndarray:
    """The vertices of the points' convex hull (all points if it cannot be built)."""
    from scipy.spatial import ConvexHull, QhullError

    try:
        return pts[ConvexHull(pts).vertices]
    except (QhullError, ValueError):
        return pts


def hand_sample_points(spread, spacing: float, hand: BarrettHand = BarrettHand()) -> np.ndarray:
    """Points on the open hand's palm face and finger links, in the palm frame.

    A cheap stand-in for the hand's volume: the palm face (the palm box's +z side) on a
    grid of ``spacing``, and each finger's two links along their axes, open (proximal and
    distal flexion 0, the distal link at its rest angle).

    Parameters
    ----------
    spread : float or (C,) float
        Finger spreads; one set of points each.
    spacing : float
        Metres between neighbouring points.
    hand : BarrettHand

    Returns
    -------
    (M, 3) or (C, M, 3) float
        M depends on ``spacing`` only, not on ``spread``.
    """
    spreads = np.atleast_1d(np.asarray(spread, dtype=np.float64))
    px, py, _ = hand.palm_size
    xs = np.linspace(-px / 2, px / 2, int(np.ceil(px / spacing)) + 1)
    ys = np.linspace(-py / 2, py / 2, int(np.ceil(py / spacing)) + 1)
    X, Y = np.meshgrid(xs, ys, indexing="ij")
    palm = np.column_stack([X.ravel(), Y.ravel(), np.zeros(X.size)])
    # an open finger's points are joint + alpha * outward + beta * z: the proximal link
    # along its outward direction, the distal link raised by its rest angle
    t_prox = np.linspace(0.0, 1.0, int(np.ceil(hand.proximal_link / spacing)) + 1)
    t_dist = np.linspace(0.0, 1.0, int(np.ceil(hand.distal_link / spacing)) + 1)[1:]
    alpha = np.concatenate([t_prox * hand.proximal_link,
                            hand.proximal_link + t_dist * hand.distal_link * np.cos(hand.distal_rest)])
    beta = np.concatenate([np.zeros_like(t_prox), t_dist * hand.distal_link * np.sin(hand.distal_rest)])
    nf = len(alpha)
    out = np.empty((len(spreads), len(palm) + 3 * nf, 3))
    out[:, :len(palm)] = palm
    lift = beta[:, None] * np.array([0.0, 0.0, 1.0])
    joint, u = _finger_bases(spreads, hand)
    for f in range(3):
        out[:, len(palm) + f * nf:len(palm) + (f + 1) * nf] = (
            joint[:, f, None] + alpha[None, :, None] * u[:, f, None] + lift[None])
    return out[0] if np.ndim(spread) == 0 else out


def _finger_bases(spreads: np.ndarray, hand: BarrettHand) -> tuple:
    """Each finger's proximal joint and outward direction, palm frame, for many spreads at
    once: two (C, 3, 3) arrays, :meth:`BarrettHand.finger_base` vectorised (fingers 1 and
    2 turn with the spread, finger 3 does not)."""
    joint = np.empty((len(spreads), 3, 3))
    u = np.empty((len(spreads), 3, 3))
    sn, cs = np.sin(spreads), np.cos(spreads)
    for f, sign in ((0, 1.0), (1, -1.0)):
        u[:, f] = np.column_stack([sign * sn, cs, np.zeros_like(sn)])
        joint[:, f] = (np.array([sign * hand.spread_offset, 0.0, hand.joint_height])
                       + hand.spread_link * u[:, f])
    joint[:, 2], u[:, 2] = hand.finger_base(2, 0.0)
    return joint, u


def finger_closing_points(spread, spacing: float, step: float = FINGER_STEP,
                          hand: BarrettHand = BarrettHand()) -> np.ndarray:
    """Points on each finger's two links as it closes, in the palm frame.

    The fingers close as in a guarded move (:func:`visuotactile.hand.motion.guarded_close`,
    autoGrasp without breakaway): the proximal joint from 0 to its limit in steps of ``step``, the
    distal joint following at the 1/3 coupling.

    Parameters
    ----------
    spread : (C,) float
        Finger spreads.
    spacing : float
        Metres between neighbouring points along a link.
    step : float
        Proximal-joint step, radians.
    hand : BarrettHand

    Returns
    -------
    (C, 3, A, P, 3) float
        Per spread, finger, closing step (A of them, the open finger first) and point.
    """
    spreads = np.atleast_1d(np.asarray(spread, dtype=np.float64))
    a = np.arange(0.0, hand.proximal_limits[1] + 1e-9, float(step))           # (A,)
    b = a + np.minimum(a * hand.coupling, hand.distal_limits[1]) + hand.distal_rest
    t1 = np.linspace(0.0, 1.0, int(np.ceil(hand.proximal_link / spacing)) + 1)
    t2 = np.linspace(0.0, 1.0, int(np.ceil(hand.distal_link / spacing)) + 1)[1:]
    joint, u = _finger_bases(spreads, hand)                                # (C, 3, 3) each
    z = np.array([0.0, 0.0, 1.0])
    # a link's direction at closing step k: cos(angle) * outward + sin(angle) * z
    d1 = np.cos(a)[None, None, :, None] * u[:, :, None] + np.sin(a)[None, None, :, None] * z
    d2 = np.cos(b)[None, None, :, None] * u[:, :, None] + np.sin(b)[None, None, :, None] * z
    knee = joint[:, :, None] + hand.proximal_link * d1                       # (C, 3, A, 3)
    prox = joint[:, :, None, None] + (t1[:, None] * hand.proximal_link) * d1[:, :, :, None]
    dist = knee[:, :, :, None] + (t2[:, None] * hand.distal_link) * d2[:, :, :, None]
    out = np.concatenate([prox, dist], axis=3)
    return out


def contact_value(grid, probabilities, uncertainty, camera_position=(0.0, 0.0, 0.0),
                  lookahead: int = LOOKAHEAD) -> np.ndarray:
    """Per voxel: the expected entropy a contact there informs, ``p * N``.

    ``N`` sums the entropy at the voxel and at ``lookahead`` voxels beyond it along the
    line towards the camera (the nearest voxel, one voxel apart): a contact on the back
    of the object tells the network where the back is, and it fills the object between
    that contact and the visible surface (Watkins-Valls et al. 2019, Section V: the
    tactile cloud enters the same occupancy grid as the depth).  ``p`` is the chance
    that the hand meets the voxel occupied.

    Parameters
    ----------
    grid : VoxelGrid
    probabilities, uncertainty : (D, D, D) float
        Occupancy probabilities and per-voxel entropy (bits).
    camera_position : (3,) float
        In the grid's frame.
    lookahead : int
        Voxels beyond the contact (>= 0).

    Returns
    -------
    (D, D, D) float32
    """
    if int(lookahead) < 0:
        raise InputError(f"lookahead must be >= 0 voxels; got {lookahead}")
    p = np.asarray(probabilities, dtype=np.float32)
    h = np.asarray(uncertainty, dtype=np.float32)
    n = h.copy()
    if int(lookahead) > 0:
        dim = grid.dim
        idx = np.indices(grid.shape, dtype=np.float32).reshape(3, -1).T
        towards = (np.asarray(camera_position, dtype=np.float64).reshape(3)
                   - grid.indices_to_points(idx)).astype(np.float32)
        towards /= np.maximum(np.linalg.norm(towards, axis=1, keepdims=True), 1e-12)
        # the grid's axes are its frame's, so a step of one voxel is ``towards`` in index
        # units; reads beyond the grid land on a zero border
        padded = np.zeros((dim + 2,) * 3, np.float32)
        padded[1:-1, 1:-1, 1:-1] = h
        flat_h = padded.ravel()
        stride = np.array([(dim + 2) ** 2, dim + 2, 1], dtype=np.int64)
        acc = n.ravel()
        for step in range(1, int(lookahead) + 1):
            at = np.clip(np.rint(idx + step * towards) + 1, 0, dim + 1).astype(np.int64)
            acc += flat_h[at @ stride]
        n = acc.reshape(grid.shape)
    return (p * n).astype(np.float32)


@dataclass
class MoveScores:
    """The scores of candidate moves on one completion.

    Attributes
    ----------
    score : (C,) float
        Expected entropy (bits) the move tests (``swept``) or its contacts inform
        (``contact``), fingers included if asked (module docstring).
    contact : (C,) float
        Probability, under the completion, that the move touches the object at all.
    landing : (C, 3) float
        Where the hand is expected to touch first (the probability-weighted mean of the
        hand's points at the step where contact becomes more likely than not; NaN for a
        move expected to miss), in the grid's frame.
    """

    score: np.ndarray
    contact: np.ndarray
    landing: np.ndarray


def score_moves(moves, completion=None, *, grid=None, probabilities=None, uncertainty=None,
                touched=None, touched_radius: float = 2.0, score_kind: str = "swept",
                lookahead: int = LOOKAHEAD, fingers: bool = True,
                camera_position=(0.0, 0.0, 0.0),
                hand: BarrettHand = BarrettHand(), table=None, focus=None) -> MoveScores:
    """Score guarded moves by the uncertainty the hand is expected to test.

    No true object is used: the hand's sample points (:func:`hand_sample_points`) are
    swept along each approach one voxel a step through the completion's grid, every
    candidate and step at once (module docstring for the score).

    Parameters
    ----------
    moves : sequence of GuardedMove
        In the grid's frame.
    completion : object with ``grid``, ``probabilities`` (and ``uncertainty``), optional
        Or the arrays: ``grid``, ``probabilities`` and optionally ``uncertainty`` (per-voxel
        bits, e.g. the network's entropy or the spread of its mirror images; the entropy
        of ``probabilities`` by default).
    touched : (K, 3) float, optional
        Contacts already made (grid frame): voxels within ``touched_radius`` voxels of
        them count as known.
    score_kind : {"swept", "contact"}
        What a move is worth (module docstring): the entropy it tests on its way to and at
        contact (the default), or the entropy its contacts inform.
    lookahead : int
        ``contact``: voxels beyond a contact whose entropy it informs (:func:`contact_value`).
    fingers : bool
        Also sweep the fingers closing where the palm is expected to land, each until its
        own first contact, and add what they inform (``contact``) or test (``swept``),
        weighted by the chance the palm touches.
    camera_position : (3,) float
        ``contact``: where the camera is, grid frame (the direction of "beyond").
    hand : BarrettHand
    table : (4,) float, optional
        The plane of the table the object stands on, the grid's frame: voxels below its top
        stop the hand and are worth nothing, whatever the network's probabilities there.
    focus : (D, D, D) float, optional
        Non-negative weights of the voxels' worth, the grid's shape: what a move tests or
        informs counts as much as the focus there (e.g. near the contacts of the grasps the
        robot means to make, :func:`visuotactile.grasping.touch_focus.grasp_focus`); every
        voxel counts fully by default.

    Returns
    -------
    MoveScores
    """
    grid, p, h = _arrays(completion, grid, probabilities, uncertainty)
    if focus is not None:
        focus = np.asarray(focus, dtype=np.float32)
        if focus.shape != p.shape or not np.all(np.isfinite(focus)) or np.any(focus < 0):
            raise InputError(f"focus must be non-negative finite weights of the grid's shape "
                             f"{tuple(grid.shape)}; got shape {focus.shape}")
    moves = list(moves)
    if not moves:
        raise InputError("no candidate moves to score")
    below = None
    if table is not None:
        # the table is known: the hand stops on it and learns nothing there, whatever the
        # network's probabilities below its top say
        below = (plane_height(table, grid.centers().reshape(-1, 3)) < 0.0).reshape(p.shape)
        p = np.where(below, 1.0, p)
        h = np.where(below, 0.0, h)
    if score_kind not in SCORES:
        raise InputError(f"unknown move score {score_kind!r}; expected one of "
                         f"{', '.join(SCORES)}")
    dim = grid.dim
    h = h.copy()
    if touched is not None and len(touched):
        h[_near(grid, np.asarray(touched, dtype=np.float64).reshape(-1, 3), touched_radius)] = 0.0
    vs = grid.voxel_size
    spacing = max(SPACING_VOXELS * vs, MIN_SPACING)
    # log(1 - p) and H with a zero border: indices clipped onto it read "empty, certain"
    pad = np.zeros((dim + 2,) * 3, np.float32)
    logq_grid, h_grid = pad.copy(), pad.copy()
    logq_grid[1:-1, 1:-1, 1:-1] = np.log1p(-np.minimum(p, P_MAX))
    value = h if score_kind == "swept" else contact_value(grid, p, h, camera_position, lookahead)
    if below is not None:
        value = np.where(below, 0.0, value)
    if focus is not None:
        value = value * focus
    h_grid[1:-1, 1:-1, 1:-1] = value
    logq_flat, h_flat = logq_grid.ravel(), h_grid.ravel()
    local = hand_sample_points(np.array([m.spread for m in moves]), spacing, hand)
    R = np.stack([m.start[:3, :3] for m in moves])
    t = np.stack([m.start[:3, 3] for m in moves])
    # rotate each candidate's points (batched matmul: several times faster than einsum)
    starts = np.matmul(local, R.transpose(0, 2, 1)) + t[:, None, :]  # (C, M, 3) metres
    dirs = np.stack([m.direction for m in moves])               # (C, 3)
    travel = max(float(m.travel) for m in moves)
    n_steps = int(np.ceil(travel / vs)) + 1
    # in voxel units, offset by the border: index = floor(a + j d)
    a = ((starts - grid.origin) / vs + 1.0).astype(np.float32)
    d = dirs.astype(np.float32)
    # only the steps at which some point is inside the grid read anything but the border
    j0, j1 = _steps_inside(a, d, dim, n_steps)
    if j1 <= j0:
        zeros = np.zeros(len(moves))
        return MoveScores(zeros, zeros.copy(), np.full((len(moves), 3), np.nan))
    travels = np.array([m.travel for m in moves])
    C = len(moves)
    cum = np.zeros(C)                 # log of the chance the hand got this far
    score = np.zeros(C)
    landing = np.full((C, 3), np.nan)
    land_step = np.full(C, -1.0)
    alive = np.arange(C)
    stride = np.array([(dim + 2) ** 2, dim + 2, 1], dtype=np.int32)
    # steps in chunks, dropping the moves that have surely stopped: most of a sweep lies
    # past the object's back, where nothing is left to read
    for c0 in range(j0, j1, _CHUNK):
        j = np.arange(c0, min(c0 + _CHUNK, j1), dtype=np.float32)
        flat = np.zeros((len(alive), a.shape[1], len(j)), dtype=np.int32)
        for axis in range(3):
            # one axis at a time: no (C, M, T, 3) array
            v = a[alive, :, None, axis] + j[None, None, :] * d[alive, None, None, axis]
            np.floor(v, out=v)
            np.clip(v, 0, dim + 1, out=v)
            flat += v.astype(np.int32) * stride[axis]                # (C', M, T)
        logq = logq_flat[flat].sum(axis=1)                              # (C', T)
        hs = h_flat[flat].sum(axis=1)
        # steps beyond a move's own travel do not happen
        within = j[None, :] * vs <= travels[alive, None] + 1e-9
        logq = np.where(within, logq, 0.0)
        hs = np.where(within, hs, 0.0)
        # the hand reaches step j if nothing it covered at steps before j was occupied
        before = cum[alive, None] + np.concatenate(
            [np.zeros((len(alive), 1)), np.cumsum(logq, axis=1)[:, :-1]], axis=1)
        score[alive] += (np.exp(before) * hs).sum(axis=1)
        after = before + logq
        # where contact first becomes more likely than not: the expected landing
        lands = (after < _LOG_HALF) & np.isnan(landing[alive, 0])[:, None]
        rows = np.flatnonzero(lands.any(axis=1))
        if len(rows):
            # every move landing in this chunk at once: the hand's points weighted by their
            # chance of contact at the landing step
            js = np.argmax(lands[rows], axis=1)
            c = alive[rows]
            w = 1.0 - np.exp(logq_flat[flat[rows, :, js]])                  # (R, M)
            ws = w.sum(axis=1)
            ok = ws > 0
            pos = starts[c] + (j[js].astype(np.float64) * vs)[:, None, None] * dirs[c][:, None, :]
            landing[c[ok]] = ((w[:, :, None] * pos).sum(axis=1)[ok] / ws[ok, None])
            land_step[c[ok]] = j[js[ok]]
        cum[alive] = after[:, -1]
        alive = alive[cum[alive] > _LOG_STOPPED]
        if len(alive) == 0:
            break
    contact = 1.0 - np.exp(cum)
    if fingers:
        landed = np.flatnonzero(land_step >= 0)
        if len(landed):
            score[landed] += contact[landed] * _finger_scores(
                [moves[i] for i in landed], land_step[landed] * vs, grid, logq_flat, h_flat,
                spacing, hand)
    return MoveScores(score.astype(np.float64), contact.astype(np.float64), landing)


def _finger_scores(moves, advance, grid, logq_flat, value_flat, spacing, hand) -> np.ndarray:
    """What the fingers test (or their contacts inform: ``value_flat``) as they close, the
    palm where it is expected to land.

    Each finger stops at its own first contact (no breakaway), so it reaches closing step
    ``k`` with the chance that nothing it covered at the steps before was occupied."""
    dim = grid.dim
    local = finger_closing_points(np.array([m.spread for m in moves]), spacing, FINGER_STEP,
                                  hand)                                   # (C, 3, A, P, 3)
    R = np.stack([m.start[:3, :3] for m in moves])
    t = np.stack([m.start[:3, 3] + a * m.direction for m, a in zip(moves, advance)])
    C = len(moves)
    pts = (np.matmul(local.reshape(C, -1, 3), R.transpose(0, 2, 1)).reshape(local.shape)
           + t[:, None, None, None, :])
    v = np.clip(np.floor((pts - grid.origin) / grid.voxel_size + 1.0), 0, dim + 1).astype(np.int64)
    flat = (v[..., 0] * (dim + 2) + v[..., 1]) * (dim + 2) + v[..., 2]
    logq = logq_flat[flat].sum(axis=-1)                                   # (C, 3, A)
    val = value_flat[flat].sum(axis=-1)
    before = np.cumsum(logq, axis=-1) - logq                              # exclusive
    # the open fingers (step 0) were part of the approach's sweep already
    return (np.exp(before[..., 1:]) * val[..., 1:]).sum(axis=(1, 2))


def _steps_inside(a: np.ndarray, d: np.ndarray, dim: int, n_steps: int) -> tuple:
    """First and one-past-last step at which any point ``a + j d`` lies in ``[1, dim + 1)^3``
    (the slab test of Kay and Kajiya 1986, for every point and candidate at once)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        inv = 1.0 / d[:, None, :].astype(np.float64)
        t1 = (1.0 - a) * inv
        t2 = (dim + 1.0 - a) * inv
    # a zero direction component: inside for all steps or for none
    flat = d[:, None, :] == 0
    inside = (a >= 1.0) & (a < dim + 1.0)
    lo = np.where(flat, np.where(inside, -np.inf, np.inf), np.minimum(t1, t2)).max(axis=2)
    hi = np.where(flat, np.where(inside, np.inf, -np.inf), np.maximum(t1, t2)).min(axis=2)
    hit = hi > np.maximum(lo, 0.0)
    if not hit.any():
        return 0, 0
    j0 = int(np.floor(max(0.0, float(lo[hit].min()))))
    j1 = int(min(n_steps, np.ceil(float(hi[hit].max())) + 1))
    return j0, j1


def _near(grid, points: np.ndarray, radius: float) -> np.ndarray:
    """Voxels whose centres lie within ``radius`` voxels of any of ``points``."""
    from scipy.ndimage import distance_transform_edt

    seeds = np.ones(grid.shape, dtype=bool)
    idx = grid.points_to_indices(points)
    if len(idx) == 0:
        return np.zeros(grid.shape, dtype=bool)
    seeds[idx[:, 0], idx[:, 1], idx[:, 2]] = False
    return distance_transform_edt(seeds) <= radius


def choose_move(policy: str, moves, completion=None, seed=0, touched=None, **options) -> tuple:
    """The index of the candidate a policy picks, and the candidates' scores.

    Parameters
    ----------
    policy : {"random", "candidates", "uncertainty"}
        ``uncertainty``: the best score; ``candidates`` and ``random``: a uniformly random
        candidate.  ``oracle`` needs the true object: see
        :func:`visuotactile.completion.active_touch.explore_view`.
    moves : sequence of GuardedMove
    completion : object with ``grid`` and ``probabilities``, optional
        Or ``grid=``, ``probabilities=``, ``uncertainty=`` keywords.
    seed : int or numpy.random.Generator
        The random draw of ``candidates`` and ``random``.
    touched : (K, 3) float, optional
        Contacts made so far (:func:`score_moves`).
    **options
        Further keywords of :func:`score_moves` (the arrays, ``score_kind``,
        ``lookahead``, ``fingers``, ``camera_position``, ``focus``).

    Returns
    -------
    index : int
    scores : MoveScores or None
        None for ``random`` and ``candidates``.
    """
    check_policy(policy)
    moves = list(moves)
    if not moves:
        raise InputError("no candidate moves to choose from")
    if policy in ("random", "candidates"):
        return int(np.random.default_rng(seed).integers(len(moves))), None
    if policy == "oracle":
        raise InputError("the oracle policy needs the true object; use "
                         "visuotactile.completion.active_touch.explore_view")
    scores = score_moves(moves, completion, touched=touched, **options)
    return int(np.argmax(scores.score)), scores


def next_move(completion, touched=None, policy: str = "uncertainty",
              n_candidates: int = N_CANDIDATES, seed=0, table=None,
              camera_position=(0.0, 0.0, 0.0), **options):
    """The guarded move a robot should make next, from a completion alone.

    The candidates of :func:`candidate_moves` (above the table when ``table`` is given)
    and the pick of :func:`choose_move`: what a real robot executes, adds the contacts it
    felt to its touches, and completes again.

    Parameters
    ----------
    completion : object with ``grid``, ``probabilities`` (and ``uncertainty``)
        E.g. a :class:`visuotactile.completion.Completion` of a network method.
    touched : (K, 3) float, optional
        Contacts made so far, the completion's frame.
    policy : {"uncertainty", "candidates"}
        :data:`ROBOT_POLICIES`.
    n_candidates : int
        Candidate moves drawn.
    seed : int or numpy.random.Generator
        Seeds the candidates (and the pick of ``candidates``).
    table : (4,) float, optional
        The plane of the table the object stands on, the completion's frame.
    camera_position : (3,) float
        In the completion's frame: the optical frame's origin by default.
    **options
        Further keywords of :func:`score_moves` (``score_kind``, ``lookahead``, ``fingers``,
        ``focus``).

    Returns
    -------
    move : GuardedMove
        In the completion's frame.
    score : float or None
        Its score (``uncertainty``), None for ``candidates``.

    Examples
    --------
    >>> from visuotactile.grid import VoxelGrid
    >>> grid = VoxelGrid(center=np.array([0.0, 0.0, 1.0]), voxel_size=0.003)
    >>> p = np.zeros(grid.shape, np.float32); p[8:32, 8:32, 10:30] = 0.7
    >>> move, score = next_move(None, grid=grid, probabilities=p, n_candidates=16)
    >>> bool(move.direction[2] < 0 and move.position[2] > 1.0)   # from behind, towards the camera
    True
    """
    if policy not in ROBOT_POLICIES:
        raise InputError(f"a robot's next move is chosen by one of {', '.join(ROBOT_POLICIES)}; "
                         f"got {policy!r}")
    arrays = {k: options.pop(k) for k in ("grid", "probabilities", "uncertainty")
              if k in options}
    rng = np.random.default_rng(seed)
    moves = candidate_moves(completion, int(n_candidates), seed=rng,
                            camera_position=camera_position, table=table,
                            **{k: v for k, v in arrays.items() if k != "uncertainty"})
    i, scores = choose_move(policy, moves, completion, seed=rng, touched=touched,
                            camera_position=camera_position, table=table, **arrays, **options)
    return moves[i], None if scores is None else float(scores.score[i])

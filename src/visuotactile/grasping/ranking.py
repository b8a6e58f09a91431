"""Robust grasp ranking: quality that survives what the robot does not know.

GraspIt!'s energy ``-(30 volume + 100 epsilon)`` trusts the completed mesh and the palm pose
exactly.  Neither is exact: part of a completion is the network's guess of surface nobody saw
or touched, and a robot places its hand with millimetres and degrees of error.  This module
re-ranks the planner's candidates with *levers*, each switchable by name so that an
ablation can measure what each buys (``docs/results/grasping/ranking_ablation.md``):

``energy``
    GraspIt!'s energy alone (the planner's ranking before this module; the reference).
``confidence``
    The score ``30 volume + 100 epsilon`` times the grasp's *confidence*, the weakest of its
    contacts' (:func:`contact_confidences`): a contact on surface the depth view saw or a
    touch felt is trusted; elsewhere it is trusted as far as the network is sure of the
    surface there (a sharp occupancy step across the contact, the same answer from the
    grid's mirror images).  The product is the grasp's expected quality if a contact's
    confidence is the chance that its surface is real and a grasp with a phantom contact
    has none, the view Lundell et al. ("Robust grasp planning over uncertain shape
    completions", IROS 2019) take of uncertain completions.
``robust``
    The palm pose resampled ``n_samples`` times by up to +-5 mm (each axis) and +-5 degrees
    (about the approach axis), the hand re-approaching and re-closing on the completion from
    each (as the execution protocol does), and the grasp scored by its mean quality over the
    samples (a grasp without force closure counts as epsilon 0): GraspIt!'s pose-error
    robust quality (Weisz and Allen, "Pose error robust grasping from contact wrench space
    metrics", ICRA 2012).  It is spent on the ``top_k`` best candidates only, the ones that
    can be executed; the same perturbations (common random numbers, seeded) serve every
    grasp, so that grasps are compared on the same errors.

    The approach axis is not tilted by default (``tilt``, :data:`TILT_ERROR`): the guarded
    approach of a compliant wrist seats the palm on the face it meets, whereas the rigid
    quasi-static model would turn every tilted palm on a flat face into a contact along one
    palm edge.  Tilted by 5 degrees, a centred power grasp of a 3 cm bar or cylinder, whose
    epsilon is 0.14 and 0.08, kept a mean of 0.00 over the samples (no force closure left
    once the palm rests on an edge), so every palm grasp of a box or can scored alike.

``lift``
    A lift on the shape planned on: the best candidates (after the other levers) are lifted
    in the MuJoCo test of :mod:`visuotactile.grasping.lift` from the planned-on mesh itself
    (never the true object), simplified and split into convex pieces by CoACD at a concavity
    threshold scaled to its size (:func:`lift_check_threshold`), weighing its volume
    times :data:`LIFT_CHECK_DENSITY` (the robot does not know the mass), on the table where
    one is known: down the
    ranking, :data:`LIFT_CHECKS` of them, at the lowest friction of the benchmark's
    range until :data:`LIFT_ENOUGH` have held, then those that failed at the middle one
    (:data:`LIFT_CHECK_FRICTIONS`); where fewer than :data:`LIFT_ENOUGH` of them held (a
    heavy lid, a low bar), the next :data:`LIFT_CHECKS_MORE` the same way, so that the
    objects with few grasps that hold get a deeper search and the others the same verdicts
    at the same cost.  Grasps that held at the lowest friction go first, then
    those that held at the middle one, then the ones not lifted, then those that failed,
    each group in the order it had.  Friction decides many table-top pinches: fingertips that
    meet a low object below its middle push it up along their normals, and the squeeze
    itself drives it out of the hand when those normals lean out of the friction cone.
    Item (c) of issue 19: a lift-like check on the completion itself.

Names join levers with ``+`` (``confidence+robust``); ``combined`` is both.  The default,
:data:`DEFAULT_RANKING`, is ``lift``: on the table-top benchmark it held more lifts than
``energy`` for every method, 176 against 145 of 297 paired trials over the three completion
methods (47 held only with it, 16 only with ``energy``, McNemar p = 0.0001), where no other
lever did; with the sliding pinches and the deeper check ``cnn`` holds 71 of 99 live lifts
with it against ``energy``'s 62, ``confidence``'s 59 and ``robust``'s 52, and 71 with
``confidence+lift`` (``docs/results/grasping/ranking_ablation_tabletop.md``).  It needs the
physics extra (MuJoCo and CoACD); without it the default is ``energy``
(:func:`default_ranking`), and naming ``lift`` is refused.  Force-closure grasps always come first.

>>> parse_ranking("confidence+robust")
('confidence', 'robust')
>>> parse_ranking("combined")
('confidence', 'robust')
"""
from __future__ import annotations

import dataclasses
import importlib.util
from typing import Optional

import numpy as np
from scipy.ndimage import map_coordinates
from scipy.spatial import cKDTree
from scipy.spatial.transform import Rotation

from ..errors import InputError
from ..hand.collision import ObjectCollider
from ..hand.kinematics import DISTAL_LINKS, PROXIMAL_LINKS, HandConfig
from ..hand.motion import approach_to_contact, auto_grasp
from .mass import DENSITY, mesh_volume
from .quality import grasp_quality

__all__ = ["LEVERS", "RANKINGS", "DEFAULT_RANKING", "FALLBACK_RANKING", "default_ranking",
           "physics_available", "parse_ranking", "contact_confidences",
           "grasp_confidence", "perturbations", "robust_quality", "rank_grasps",
           "TRANSLATION_ERROR", "ROTATION_ERROR", "TILT_ERROR", "N_SAMPLES", "TOP_K",
           "NO_NETWORK_PRIOR", "LIFT_CHECKS", "LIFT_CHECKS_MORE", "LIFT_ENOUGH",
           "lift_check_pieces", "lift_checks", "lift_check_threshold"]

#: the levers a ranking is made of
LEVERS = ("energy", "confidence", "robust", "lift")
#: names accepted by :func:`parse_ranking` besides ``+``-joined levers
RANKINGS = {"energy": ("energy",), "confidence": ("confidence",), "robust": ("robust",),
            "lift": ("lift",), "confidence+robust": ("confidence", "robust"),
            "combined": ("confidence", "robust")}
#: the ranking used when none is named (module docstring), where the physics extra is installed
DEFAULT_RANKING = "lift"
#: the default without the physics extra: GraspIt!'s energy
FALLBACK_RANKING = "energy"
#: palm position error per axis, metres (+-5 mm, Lundell et al. 2019's and GraspIt!'s scale)
TRANSLATION_ERROR = 0.005
#: palm orientation error about the approach axis, radians (+-5 degrees)
ROTATION_ERROR = np.deg2rad(5.0)
#: tilt of the approach axis, radians: none by default (see the module's notes)
TILT_ERROR = 0.0
#: perturbed poses per grasp
N_SAMPLES = 8
#: best candidates the robust lever re-closes (more than ``grasp evaluate`` executes)
TOP_K = 12
#: confidence of surface nobody observed on a completion without a network (convex hull,
#: partial, GPIS): unknown, neither trusted nor ruled out
NO_NETWORK_PRIOR = 0.5
#: best candidates the lift lever may lift on the planned-on shape
LIFT_CHECKS = 16
#: further candidates the lift lever lifts where fewer than :data:`LIFT_ENOUGH` of the first
#: :data:`LIFT_CHECKS` held
LIFT_CHECKS_MORE = 16
#: the lift lever stops once this many grasps have held (``grasp evaluate`` executes 5)
LIFT_ENOUGH = 5
#: frictions of the lift lever's checks, tried in turn: the low end and the middle of the
#: benchmark's 0.3 to 0.6
LIFT_CHECK_FRICTIONS = (0.3, 0.45)
#: the density of the lift check's guessed mass, kg/m^3: the robot knows the shape, not the
#: mass, and the check weighs it as the lift test weighs objects without a published mass
#: (:data:`visuotactile.grasping.mass.DENSITY`), about the median of the YCB training
#: objects' published masses over their volumes (494).  Checking at 1000 kg/m^3, a safety
#: factor for the dense metal tools, held 13 more of 297 design-set lifts over three methods
#: (p 0.066) but 4 more of 936 on the holdout, and made planning 5.5 % slower, taking the
#: five-method benchmark over its 15 minutes (docs/results/grasping/failure_analysis.md,
#: ninth pass): ``lift_checks(..., density=)`` keeps it as an option
LIFT_CHECK_DENSITY = DENSITY
#: faces the planned-on mesh is simplified to before its convex split for the lift check
LIFT_CHECK_FACES = 2000
#: CoACD settings of the lift check: coarser than the truth's, a second instead of tens; the
#: concavity threshold is the one of :func:`lift_check_threshold` for the mesh at hand
LIFT_CHECK_COACD = dict(threshold=0.2, max_convex_hull=8, preprocess_resolution=20,
                        resolution=500, mcts_iterations=20, mcts_nodes=10, mcts_max_depth=2)
#: the concavity the lift check's pieces may fill, as a length (metres): CoACD's threshold
#: is relative to the object's size, and a fixed 0.2 let a 20 cm screwdriver be lifted as
#: its convex hull
LIFT_CHECK_TOLERANCE = 0.02
#: the range :func:`lift_check_threshold` keeps CoACD's relative threshold in: CoACD's own
#: default (finer costs seconds more) to the coarse setting small objects have always had
LIFT_CHECK_THRESHOLDS = (0.05, 0.2)
#: how far back along the approach a perturbed hand starts before its guarded approach,
#: metres: farther than a 5 mm, 5 degree error can push the hand into the object
_BACKOFF = 0.02
#: proximal flexion short of the nominal grasp from which a perturbed hand closes, radians
_PRECLOSE = 0.3
#: the finger links (proximal and distal), which the pre-closed start must keep clear
_FINGER_LINKS = PROXIMAL_LINKS + DISTAL_LINKS


def physics_available() -> bool:
    """Whether MuJoCo and CoACD (the ``physics`` extra) can be imported."""
    return all(importlib.util.find_spec(m) is not None for m in ("mujoco", "coacd"))


def default_ranking() -> str:
    """:data:`DEFAULT_RANKING` where the physics extra is installed, else
    :data:`FALLBACK_RANKING`."""
    return DEFAULT_RANKING if physics_available() else FALLBACK_RANKING


def parse_ranking(name) -> tuple:
    """The levers of a ranking name.

    Parameters
    ----------
    name : str or None
        One of :data:`RANKINGS` or levers joined by ``+``; None for
        :func:`default_ranking`.

    Returns
    -------
    tuple of str
        Levers in :data:`LEVERS` order (``("energy",)`` for the plain energy).

    Raises
    ------
    InputError
        An unknown name (the message lists the valid ones), or ``lift`` without the
        physics extra.
    """
    if name is None:
        name = default_ranking()
    key = str(name).strip().lower()
    levers = None
    if key in RANKINGS:
        levers = RANKINGS[key]
    else:
        parts = [p.strip() for p in key.split("+")]
        if parts and all(p in LEVERS for p in parts):
            levers = tuple(lv for lv in LEVERS if lv in parts and lv != "energy") or ("energy",)
    if levers is not None:
        if "lift" in levers and not physics_available():
            raise InputError("the lift ranking simulates lifts in MuJoCo: install the physics "
                             "extra (pip install 'visuotactile[physics]') or choose another "
                             f"ranking ({', '.join(k for k in RANKINGS if k != 'lift')})")
        return levers
    raise InputError(f"unknown grasp ranking {name!r}; expected one of "
                     f"{', '.join(RANKINGS)} (or levers {', '.join(LEVERS)} joined by '+')")


# ---------------------------------------------------------------------- confidence
def _sample(volume: np.ndarray, grid, points: np.ndarray) -> np.ndarray:
    """Trilinear samples of a grid volume at points (voxel centres at integers, clamped)."""
    coords = (points - grid.origin) / grid.voxel_size - 0.5
    return map_coordinates(np.asarray(volume, np.float64), coords.T, order=1, mode="nearest")


def contact_confidences(points, normals, completion=None, observed=None,
                        tolerance: Optional[float] = None) -> np.ndarray:
    """How much each contact can be trusted to lie on real surface, in [0, 1].

    A contact is *observed* as far as a depth point or a touch lies near it:
    ``exp(-d^2 / 2 tolerance^2)`` for the distance ``d`` to the nearest one.  Where nothing
    was observed the network's own certainty stands in: the step of its occupancy
    probability across the contact, one voxel inside minus one voxel outside along the
    normal (near 1 where it is sure of a surface there, near 0 where it hedges), times
    ``1 - 2 s`` for the spread ``s`` of the grid's mirror images (``symmetric=True``),
    which is large where the answer depends on how the network looks at the view.  The
    contact's confidence is the larger of the two.

    Parameters
    ----------
    points, normals : (n, 3) float
        Contacts on the completion and their outward normals, the completion's frame.
    completion : visuotactile.completion.Completion, optional
        Its ``grid``, ``probabilities`` and ``mirror_spread``; without probabilities (or
        without a completion) the network term is :data:`NO_NETWORK_PRIOR`.
    observed : (m, 3) float, optional
        The depth cloud and the touches, the completion's frame.
    tolerance : float, optional
        Metres; the completion's voxel size by default (5 mm without a grid).

    Returns
    -------
    (n,) float
    """
    points = np.asarray(points, np.float64).reshape(-1, 3)
    normals = np.asarray(normals, np.float64).reshape(-1, 3)
    if len(points) != len(normals):
        raise InputError(f"need one normal per contact; got {len(points)} points and "
                         f"{len(normals)} normals")
    if len(points) == 0:
        return np.zeros(0)
    grid = None if completion is None else getattr(completion, "grid", None)
    probs = None if completion is None else getattr(completion, "probabilities", None)
    if tolerance is None:
        tolerance = grid.voxel_size if grid is not None else 0.005
    if probs is not None and grid is not None:
        step = grid.voxel_size * normals / np.maximum(
            np.linalg.norm(normals, axis=1, keepdims=True), 1e-12)
        inside = _sample(probs, grid, points - step)
        outside = _sample(probs, grid, points + step)
        network = np.clip(inside - outside, 0.0, 1.0)
        spread = getattr(completion, "mirror_spread", None)
        if spread is not None:
            network *= np.clip(1.0 - 2.0 * _sample(spread, grid, points), 0.0, 1.0)
    else:
        network = np.full(len(points), NO_NETWORK_PRIOR)
    seen = np.zeros(len(points))
    if observed is not None:
        obs = np.asarray(observed, np.float64).reshape(-1, 3)
        obs = obs[np.isfinite(obs).all(axis=1)]
        if len(obs):
            d, _ = cKDTree(obs).query(points)
            seen = np.exp(-0.5 * (d / tolerance) ** 2)
    return np.maximum(seen, network)


def grasp_confidence(confidences) -> float:
    """A grasp's confidence: its weakest contact's (one phantom contact loses the grasp);
    0 for a grasp without contacts."""
    c = np.asarray(confidences, np.float64)
    return float(c.min()) if c.size else 0.0


# ---------------------------------------------------------------------- pose robustness
def perturbations(n: int = N_SAMPLES, seed=0, translation: float = TRANSLATION_ERROR,
                  rotation: float = ROTATION_ERROR, tilt: float = TILT_ERROR) -> np.ndarray:
    """Small rigid motions of the palm, in the palm's frame.

    Parameters
    ----------
    n : int
        How many.
    seed : int or numpy.random.Generator
    translation : float
        Each coordinate uniform in ``[-translation, translation]``, metres.
    rotation : float
        A turn about the approach axis (the palm's z) uniform in ``[-rotation, rotation]``,
        radians.
    tilt : float
        A tilt of the approach axis, about a uniformly random axis in the palm plane, uniform
        in ``[-tilt, tilt]`` radians (applied after the turn).

    Returns
    -------
    (n, 4, 4) float
        Right-multiply a palm pose by each.
    """
    if int(n) < 1:
        raise InputError(f"need at least 1 perturbed pose; got {n}")
    if not (translation >= 0 and rotation >= 0 and tilt >= 0):
        raise InputError(f"pose errors must be >= 0; got {translation} m, {rotation} rad and "
                         f"{tilt} rad")
    rng = np.random.default_rng(seed)
    n = int(n)
    turn = rng.uniform(-rotation, rotation, size=n)
    phi = rng.uniform(0.0, 2.0 * np.pi, size=n)
    lean = rng.uniform(-tilt, tilt, size=(n, 1))
    axis = np.column_stack([np.cos(phi), np.sin(phi), np.zeros(n)])
    R = (Rotation.from_rotvec(axis * lean) * Rotation.from_rotvec(
        np.column_stack([np.zeros(n), np.zeros(n), turn]))).as_matrix()
    out = np.tile(np.eye(4), (n, 1, 1))
    out[:, :3, :3] = R
    out[:, :3, 3] = rng.uniform(-translation, translation, size=(n, 3))
    return out


def robust_quality(collider: ObjectCollider, grasp, deltas: np.ndarray, center, radius: float):
    """Epsilon and volume of a grasp re-made from perturbed palm poses on the same mesh.

    From each perturbed pose the open hand (the grasp's spread) backs off 2 cm along its
    approach, approaches until it touches, and closes with autoGrasp: what the robot does
    when it executes the grasp with that pose error.

    Parameters
    ----------
    collider : ObjectCollider
        The mesh planned on.
    grasp : visuotactile.grasping.planner.Grasp
    deltas : (n, 4, 4) float
        :func:`perturbations`.
    center, radius
        The object's torque frame (:func:`visuotactile.grasping.quality.object_frame`).

    Returns
    -------
    epsilon, volume : (n,) float
        Per sample; epsilon 0 where the re-made grasp has no force closure or no contact.
    """
    hand = collider.hand
    # the hand approaches as the grasp was planned: open, or in its pre-shape
    open_hand = grasp.approach_config
    # the fingers sweep freely most of the way to where they closed on the nominal pose: they
    # start closing from _PRECLOSE short of it (a tenth of the steps from fully open) unless
    # that already collides at the perturbed pose
    preclosed = HandConfig.coupled(grasp.config.spread,
                                   np.maximum(grasp.config.proximal - _PRECLOSE,
                                              open_hand.proximal))
    poses = grasp.pose @ np.asarray(deltas, np.float64)
    eps, vol = np.zeros(len(poses)), np.zeros(len(poses))
    for k, pose in enumerate(poses):
        start = pose.copy()
        start[:3, 3] -= _BACKOFF * pose[:3, 2]
        reached, touched = approach_to_contact(collider, start, open_hand,
                                               max_distance=2.0 * _BACKOFF)
        if not touched:
            continue
        begin = preclosed
        if collider.any_collision(hand.link_poses(preclosed, reached), _FINGER_LINKS):
            begin = open_hand
        config = auto_grasp(collider, reached, begin)
        contacts = collider.contacts(collider.hand.link_poses(config, reached))
        q = grasp_quality(contacts.points, contacts.normals, center, radius)
        eps[k], vol[k] = max(q.epsilon, 0.0), q.volume
    return eps, vol


# ---------------------------------------------------------------------- ranking
# ---------------------------------------------------------------------- lift
def lift_check_threshold(mesh) -> float:
    """CoACD's concavity threshold for the lift check's pieces of ``mesh``.

    CoACD (Wei et al., "Approximate convex decomposition for 3D meshes with collision-aware
    concavity and tree search", SIGGRAPH 2022) measures concavity relative to the object's
    size, so one threshold leaves a long object far bulkier pieces than a small one: at 0.2
    a 20 cm screwdriver was one piece, its convex hull, on which the fingers close where the
    true handle and shaft are not.  The threshold here is :data:`LIFT_CHECK_TOLERANCE` over
    the object's largest extent, kept within :data:`LIFT_CHECK_THRESHOLDS`.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        Metres.

    Returns
    -------
    float

    Examples
    --------
    >>> import trimesh
    >>> round(lift_check_threshold(trimesh.creation.box((0.2, 0.03, 0.03))), 3)
    0.1
    >>> lift_check_threshold(trimesh.creation.box((0.05, 0.05, 0.05)))
    0.2
    """
    extent = float(np.max(mesh.extents)) if len(mesh.vertices) else 0.0
    lo, hi = LIFT_CHECK_THRESHOLDS
    if not extent > 0:
        return hi
    return float(np.clip(LIFT_CHECK_TOLERANCE / extent, lo, hi))


def lift_check_pieces(mesh, coacd_options: Optional[dict] = None) -> list:
    """Convex pieces of a planned-on mesh for the ``lift`` lever's simulated lift.

    The mesh is simplified to :data:`LIFT_CHECK_FACES` faces (quadric decimation, Garland and
    Heckbert 1997, through trimesh) and split by CoACD at coarse settings
    (:data:`LIFT_CHECK_COACD`) with a concavity threshold scaled to the object's size
    (:func:`lift_check_threshold`); a mesh the split fails on is lifted as its convex hull, and
    slivers without volume are dropped (:func:`visuotactile.grasping.lift.solid_pieces`).

    Parameters
    ----------
    mesh : trimesh.Trimesh
    coacd_options : dict, optional
        CoACD options instead of the check's own (``benchmarks/bench_lift_check.py``
        compares splits with them).

    Returns
    -------
    list of trimesh.Trimesh
        Empty if the mesh encloses no volume (nothing to lift).
    """
    from .lift import convex_pieces, solid_pieces

    settings = (dict(LIFT_CHECK_COACD, threshold=lift_check_threshold(mesh))
                if coacd_options is None else coacd_options)
    if len(mesh.faces) > LIFT_CHECK_FACES:
        try:
            mesh = mesh.simplify_quadric_decimation(face_count=LIFT_CHECK_FACES)
        except (ImportError, ValueError):            # no simplifier: the full mesh
            pass
    try:
        pieces = convex_pieces(mesh, cache_dir=False, **settings)
    except Exception:                                # noqa: BLE001 - CoACD's own errors
        pieces = []
    try:
        return solid_pieces(pieces or [mesh.convex_hull])
    except InputError:
        return []


def lift_checks(grasps, mesh, table=None, n: int = LIFT_CHECKS,
                frictions=LIFT_CHECK_FRICTIONS, enough: int = LIFT_ENOUGH,
                more: int = 0, density: Optional[float] = None) -> list:
    """The lowest friction at which each of the first ``n`` grasps lifts its planned-on shape.

    Down the list at the first friction, then the failed grasps at the next, and so on,
    stopping once ``enough`` grasps have held; where fewer than ``enough`` of the first
    ``n`` held, the next ``more`` the same way.

    Parameters
    ----------
    grasps : sequence of Grasp
        Candidates, best first.
    mesh : trimesh.Trimesh
        The shape planned on (a completion, or the truth for the reference row).
    table : (4,) float, optional
        The support plane; the lift starts from it under world gravity.
    n : int
    frictions : sequence of float
        Friction coefficients tried in turn, lowest first.
    enough : int
        Stop once this many grasps have held.
    more : int
        Grasps after the first ``n`` lifted where fewer than ``enough`` of those held.
    density : float, optional
        kg/m^3: the shape is lifted as if it weighed its volume times this (the robot knows
        the shape, not the mass); default :data:`LIFT_CHECK_DENSITY`.

    Returns
    -------
    list of float or None
        Per grasp of the first ``n + more``: the first of ``frictions`` at which it held,
        ``inf`` if it failed at every friction it was lifted at, None if it was not lifted
        (enough had held before its turn).
    """
    from .lift import lift_test

    n = max(int(n), 0)
    head = list(grasps)[:n + max(int(more), 0)]
    if not head:
        return []
    pieces = lift_check_pieces(mesh)
    if not pieces:                           # nothing solid to lift: no verdicts
        return [None] * len(head)
    density = LIFT_CHECK_DENSITY if density is None else float(density)
    if not (np.isfinite(density) and density > 0):
        raise InputError(f"the lift check's density must be a positive number of kg/m^3; "
                         f"got {density}")
    mass = max(mesh_volume(mesh)[0] * density, 1e-3)
    out, held = [None] * len(head), 0
    # the first n at every friction, then the next ones the same way; the loop returns as
    # soon as ``enough`` have held, so only an object with few grasps that hold (a heavy
    # lid, a thin bar) gets the deeper search, the others the same verdicts at the same cost
    first = min(n, len(head))
    for block in (range(first), range(first, len(head))):
        for f in frictions:
            for i in block:
                if held >= int(enough):
                    return out
                if out[i] is not None and np.isfinite(out[i]):
                    continue                                 # held at a lower friction
                g = head[i]
                try:
                    ok = lift_test(pieces, g.pose, g.config, mass=mass, friction=float(f),
                                   table=table, preshape=g.preshape,
                                   slide=getattr(g, "slide", None) is not None).success
                except ValueError:
                    # MuJoCo could not build this hand and shape (InputError is a ValueError
                    # too): no verdict, the grasp keeps its place after the checked ones
                    continue
                if ok:
                    out[i], held = float(f), held + 1
                else:
                    out[i] = np.inf
    return out


def _score(epsilon, volume) -> np.ndarray:
    """The negated GraspIt! energy of force-closure grasps, ``30 volume + 100 epsilon``."""
    return 30.0 * np.asarray(volume) + 100.0 * np.maximum(np.asarray(epsilon), 0.0)


def rank_grasps(grasps, ranking=None, collider: Optional[ObjectCollider] = None,
                completion=None, observed=None, center=None, radius: Optional[float] = None,
                n_samples: int = N_SAMPLES, top_k: int = TOP_K, seed=0, table=None,
                n_lift_checks: int = LIFT_CHECKS, n_lift_more: Optional[int] = None) -> list:
    """Order candidate grasps, best first, by the levers of ``ranking``.

    Parameters
    ----------
    grasps : sequence of Grasp
        The planner's candidates (any order).
    ranking : str, optional
        A name for :func:`parse_ranking` (default :data:`DEFAULT_RANKING`).
    collider : ObjectCollider
        The mesh planned on (needed by ``robust``).
    completion : Completion, optional
        The network's probabilities for ``confidence``.
    observed : (m, 3) float, optional
        Depth points and touches for ``confidence``.
    center, radius
        The torque frame of the mesh (``robust``).
    n_samples, top_k : int
        Perturbed poses per grasp and how many of the best candidates get them.
    seed : int
        Seed of the perturbations.
    table : (4,) float, optional
        The support plane, for the ``lift`` lever's check.
    n_lift_checks : int
        How many of the best candidates the ``lift`` lever lifts.
    n_lift_more : int, optional
        How many more it lifts where fewer than :data:`LIFT_ENOUGH` of those held (default
        :data:`LIFT_CHECKS_MORE`).

    Returns
    -------
    list of Grasp
        Copies carrying ``score`` (the ranking key, higher is better), ``confidence`` (with
        the ``confidence`` lever) and ``robust_epsilon`` (the mean epsilon over the
        perturbed poses, for the ``top_k`` grasps the ``robust`` lever scored); force-closure
        grasps first (by the robust samples' mean epsilon for those scored), the sampling
        order kept among equal scores.
    """
    levers = parse_ranking(ranking)
    grasps = list(grasps)
    if not grasps:
        return []
    eps = np.array([g.epsilon for g in grasps])
    score = _score(eps, [g.volume for g in grasps])
    closure = eps > 0
    conf = None
    if "confidence" in levers:
        # every candidate's contacts in one batch: one k-d tree, one interpolation pass
        counts = np.array([len(g.contacts) for g in grasps])
        c = contact_confidences(np.vstack([g.contacts.points for g in grasps]),
                                np.vstack([g.contacts.normals for g in grasps]),
                                completion, observed)
        ends = np.cumsum(counts)
        conf = np.array([grasp_confidence(c[e - n:e]) for n, e in zip(counts, ends)])
        score = score * conf
    # stable: the sampling order decides among equal keys
    order = sorted(range(len(grasps)), key=lambda k: (not closure[k], -score[k]))
    robust = {}
    if "robust" in levers:
        if collider is None or center is None or radius is None:
            raise InputError("the robust ranking needs the collider and torque frame of the "
                             "mesh planned on")
        if int(top_k) < 1:
            raise InputError(f"need top_k >= 1 grasps to re-close; got {top_k}")
        deltas = perturbations(n_samples, seed)
        head, tail = order[:int(top_k)], order[int(top_k):]
        for k in head:
            e, v = robust_quality(collider, grasps[k], deltas, center, radius)
            robust[k] = float(e.mean())
            score[k] = float(_score(e, v).mean()) * (1.0 if conf is None else conf[k])
            closure[k] = robust[k] > 0
        head = sorted(head, key=lambda k: -score[k])
        # a grasp whose closure does not survive the pose errors goes after every unscored
        # force-closure grasp: keep the grasps whose quality holds
        order = ([k for k in head if closure[k]] + [k for k in tail if closure[k]]
                 + [k for k in head if not closure[k]] + [k for k in tail if not closure[k]])
    checked = {}
    if "lift" in levers:
        if collider is None:
            raise InputError("the lift ranking needs the collider of the mesh planned on")
        more = LIFT_CHECKS_MORE if n_lift_more is None else int(n_lift_more)
        head = order[:int(n_lift_checks) + more]
        verdicts = lift_checks([grasps[k] for k in head], collider.mesh, table=table,
                               n=int(n_lift_checks), more=more)
        checked = {k: v for k, v in zip(head, verdicts) if v is not None}

        def group(k):
            # held (by friction), not lifted, failed; a stable sort keeps the order within
            v = checked.get(k)
            return (0, v) if v is not None and np.isfinite(v) else (1 if v is None else 2, 0.0)

        order = sorted(head, key=group) + order[len(head):]
    return [dataclasses.replace(grasps[k], score=float(score[k]),
                                confidence=None if conf is None else float(conf[k]),
                                robust_epsilon=robust.get(k), lift_check=checked.get(k))
            for k in order]

"""A GraspIt!-style grasp planner: sampled approaches, guarded closing, ranked by quality.

Watkins-Valls et al. 2019 plan grasps on each completed mesh with GraspIt! "by uniformly
sampling different approach directions".  Each candidate here is made the way GraspIt!
makes a grasp from a hand pose (docs/architecture.md, section 8):

1. an approach direction from a Fibonacci lattice, nearly uniform on the sphere around the
   object's centre of mass, times a roll of the hand about it, times a spread of fingers
   1 and 2, times a pre-shape of the fingers;
2. the pre-shaped hand (open, by default) is placed outside the object's bounding sphere,
   its palm facing the centre, and moved along its approach axis until it touches
   (:func:`approach_to_contact`);
3. the fingers close from the pre-shape with autoGrasp and breakaway (:func:`auto_grasp`);
4. the contacts' wrench space gives epsilon and volume, and the grasps are ranked by
   GraspIt!'s energy ``-(30 volume + 100 epsilon)``, best first, or by the robust levers of
   :mod:`visuotactile.grasping.ranking` (the network's confidence at the contacts, quality
   under pose errors); with a table plane the table stops the hand as the object does, and
   grasps whose hand would enter it are dropped first (:mod:`visuotactile.grasping.table`).

On a table the hand is shaped as a Barrett user shapes it there (GraspIt!'s pre-grasp
postures, Miller and Allen, "GraspIt!", IEEE RAM 2004; the eigengrasp pre-shapes of
Ciocarlie and Allen, "Hand posture subspaces for dexterous robotic grasping", IJRR 2009):

* **pre-shapes** (:data:`TABLE_PRESHAPES`): the proximal joints are partly closed before the
  approach.  The open Barrett hand's distal links stand 42 degrees up from the palm plane,
  so its fingertips lead the palm by 36 mm and, once they rest on the table, closing drives
  them further down into it: the table stops every finger before it reaches an object
  lower than about 4 cm.  At a proximal flexion near 1 rad the fingertip's closing motion
  is parallel to the palm face (the proximal link's rise is cancelled by the distal link's
  turn past the vertical; :func:`fingertip_closing_rise`), and beyond it the tips lift away
  from the palm's plane, so a top-down hand whose tips land on the table sweeps them in
  along it and pinches a low object's sides;
* **table-referenced rolls** (:func:`table_roll`): roll 0 turns the hand about its approach
  so that the fingers' closing plane is as nearly parallel to the table as the approach
  allows (the palm's x axis, normal to that plane, points up), roll pi/2 stands it upright;
  without a table the rolls are measured from an arbitrary frame about the approach;
* **the approach from straight above** the table, at rolls 30 degrees apart, besides the
  lattice's (:func:`candidate_hands`): a robot's first choice for an object lying flat;
* **aims along an elongated object** (:func:`aim_points`): from straight above, the hand is
  also aimed at points along the long axis of the object's footprint on the table, not
  only at its centre of mass, with the fingers closing across that axis.  A long tool's
  centre of mass can lie where no pinch holds it (on a spatula's wide, thin blade), while
  its handle can be pinched; GraspIt!'s own planner searches the hand's position as well as its
  direction (Miller and Allen 2004), and samplers of antipodal grasps aim at points all
  over the surface (ten Pas et al., "Grasp pose detection in point clouds", IJRR 2017);
* the start moves back by as far as a pre-shaped finger reaches ahead of the palm
  (:func:`standoff`), so no link starts inside the object;
* **sliding pinches** (:data:`TABLE_SLIDES`): at these pre-shapes each approach whose
  fingertips come to rest on the table is also closed a second way, the palm following the
  tips down as they close (:func:`visuotactile.hand.motion.slide_grasp`, a robot arm's
  compliant descent), so the tips sweep in along the table top and meet a low object at its
  base instead of above its middle, where they pinch it down and out of the hand.  The
  ranking picks between the two ways; the execution and the lift test replay the one picked
  (:attr:`Grasp.slide`).

The execution on the true object (:mod:`visuotactile.grasping.execution`) replays the
pre-shape: the hand approaches with it and closes from it.  Without a table only the open
hand is tried (:data:`DEFAULT_PRESHAPES`), as GraspIt!'s planner does for the paper's floating
objects.
"""
from __future__ import annotations

from dataclasses import dataclass
from typing import Optional

import numpy as np
import trimesh

from ..errors import InputError
from ..hand.motion import approach_to_contact, auto_grasp, can_slide, slide_grasp
from ..hand.collision import Contacts, ObjectCollider
from ..hand.kinematics import BarrettHand, HandConfig, palm_pose_from_approach
from ..plane import frame_with_z
from .quality import GraspQuality, grasp_quality, object_frame
from .ranking import parse_ranking, rank_grasps
from .table import TABLE_TOLERANCE, check_plane, hand_clearance, table_feasible, table_slab

__all__ = ["Grasp", "fibonacci_sphere", "plan_grasps", "grasp_from_approach", "candidate_hands",
           "table_roll", "fingertip_closing_rise", "preshape_config", "standoff",
           "DEFAULT_SPREADS", "DEFAULT_ROLLS", "DEFAULT_PRESHAPES", "TABLE_PRESHAPES",
           "TABLE_SLIDES", "SLIDE_SPREADS", "aim_points", "AIM_SPACING", "AIM_STEPS",
           "AIM_ELONGATION"]

#: spreads of fingers 1 and 2 tried at every approach: opposed, spherical, 45 degrees, T
DEFAULT_SPREADS = (0.0, np.pi / 4.0, np.pi / 3.0, np.pi / 2.0)
#: rolls of the hand about each approach direction
DEFAULT_ROLLS = (0.0, np.pi / 2.0)
#: pre-shapes (proximal flexion of every finger before the approach, radians) tried without
#: a table: the open hand, GraspIt!'s and the paper's
DEFAULT_PRESHAPES = (0.0,)
#: pre-shapes tried on a table: open (the palm leads; power grasps of objects taller than the
#: fingertips' 36 mm lead), and two postures past the one whose fingertips close parallel to
#: the palm face (1.02 rad, :func:`fingertip_closing_rise`), so that tips resting on the table
#: lift off it as they close (25 and 63 mm per radian) and pinch a low object's sides
TABLE_PRESHAPES = (0.0, 1.2, 1.5)
#: the pre-shapes at which an approach that lands the fingertips on the table is also closed
#: sliding them along it (module docstring): the open hand, whose tips land 16 cm out from
#: the palm's centre and sweep in under a rising palm (a slab wider than the pre-shaped
#: hand), and 1.2 rad, whose tips land 2 to 5 cm out and sweep in under a descending palm (a
#: marker, a bar); at 1.5 rad they land within a centimetre of the centre, on the object
TABLE_SLIDES = (0.0, 1.2)
#: the spreads at which they are tried: on 11 training meshes on a table (3 views each, the
#: grasps planned on the true mesh, every spread tried), 40 of the 43 sliding grasps the
#: ranking lifted, and all 20 that held, were at spreads 0 and 45 degrees
SLIDE_SPREADS = (0.0, np.pi / 4.0)
#: sliding grasps are tried from approaches within 15 degrees of straight down: of the
#: force-closure sliding grasps on a 2 cm box, a 19 mm marker and a 15 mm slab (every
#: approach within 60 degrees tried), all but 2 of 45 came from straight above, those 2 from
#: 10 degrees off it
_SLIDE_COS = float(np.cos(np.radians(15.0)))
#: spacing of the aim points along an elongated object's long axis (:func:`aim_points`),
#: metres: about a fingertip's width, so neighbouring aims put the fingers on different parts
AIM_SPACING = 0.03
#: aim points on each side of the centre of mass, at most
AIM_STEPS = 2
#: a footprint at least this many times as long as it is wide is aimed along
AIM_ELONGATION = 2.0
#: an aim point stays this far inside the footprint's ends, metres (a fingertip's radius and
#: a finger's half width: the fingers close on the object, not past its end)
_AIM_MARGIN = 0.02
#: rolls tried at an aim point, from the one whose fingers close straight across the long
#: axis: a pinch holds a bar within its friction cone (about 20 degrees at mu 0.4)
_AIM_ROLLS = (-np.pi / 6.0, 0.0, np.pi / 6.0)
#: an approach within this sine of the table normal is "from above": no roll turns its
#: closing plane towards the table, and the rolls keep the arbitrary frame
_VERTICAL_SINE = 0.1
#: rolls tried for the approach from straight above a table (every 180/_TOP_ROLLS degrees)
_TOP_ROLLS = 6
#: clearance between the object's bounding sphere and the open hand at the start, metres
_STANDOFF = 0.06
#: least gap between the bounding sphere and the hand's leading link at the start, metres
_LEAD_GAP = 0.01


@dataclass(frozen=True)
class Grasp:
    """A grasp: where the hand is, how it is closed, and how good it is.

    Parameters
    ----------
    pose : (4, 4) float
        Palm pose in the object mesh's frame; its +z column is the approach direction.
    config : HandConfig
        Joint values.
    contacts : Contacts
        Contacts with the mesh the grasp was made on.
    quality : GraspQuality
        Epsilon and volume on that mesh.
    score : float
        The ranking key of :func:`visuotactile.grasping.ranking.rank_grasps` (higher is
        better; NaN before ranking).
    confidence : float or None
        The grasp's confidence (its weakest contact's), where the ranking used it.
    robust_epsilon : float or None
        Mean epsilon over perturbed palm poses, where the ranking measured it.
    lift_check : float or None
        The lowest friction at which the grasp held the planned-on shape in the ranking's
        simulated lift (``inf``: at none it was lifted at), where the ``lift`` lever lifted
        it.
    preshape : HandConfig or None
        The finger posture the hand approached with and closed from (module docstring);
        None: the open hand.
    slide : (4,) float or None
        The table plane the palm followed down while the fingers closed
        (:func:`visuotactile.hand.motion.slide_grasp`); None: the palm held still where
        the approach ended, as in GraspIt!.  ``pose`` is where the palm ended.
    """

    pose: np.ndarray
    config: HandConfig
    contacts: Contacts
    quality: GraspQuality
    score: float = float("nan")
    confidence: Optional[float] = None
    robust_epsilon: Optional[float] = None
    preshape: Optional[HandConfig] = None
    lift_check: Optional[float] = None
    slide: Optional[np.ndarray] = None

    @property
    def approach_config(self) -> HandConfig:
        """The posture the hand approached with: ``preshape``, or the open hand at the
        grasp's spread where it has none."""
        if self.preshape is not None:
            return self.preshape
        return HandConfig(spread=self.config.spread)

    @property
    def approach(self) -> np.ndarray:
        """Unit approach direction (the palm's +z)."""
        return self.pose[:3, 2].copy()

    @property
    def epsilon(self) -> float:
        return self.quality.epsilon

    @property
    def volume(self) -> float:
        return self.quality.volume

    @property
    def energy(self) -> float:
        """GraspIt!'s energy ``-(30 volume + 100 epsilon)``; lower is better."""
        return self.quality.energy


def fibonacci_sphere(n: int) -> np.ndarray:
    """``n`` nearly uniformly spread unit vectors (the Fibonacci lattice).

    Parameters
    ----------
    n : int

    Returns
    -------
    (n, 3) float
    """
    if int(n) < 1:
        raise InputError(f"need at least 1 approach direction; got {n}")
    i = np.arange(int(n)) + 0.5
    z = 1.0 - 2.0 * i / n
    r = np.sqrt(np.clip(1.0 - z * z, 0.0, 1.0))
    phi = np.pi * (3.0 - np.sqrt(5.0)) * i          # the golden angle
    return np.column_stack([r * np.cos(phi), r * np.sin(phi), z])


def preshape_config(spread: float, proximal: float = 0.0) -> HandConfig:
    """The pre-shape posture: every proximal joint at ``proximal``, the distal joints coupled
    to it (GraspIt!'s closing of the Barrett hand), fingers 1 and 2 at ``spread``."""
    return HandConfig.coupled(spread, np.full(3, float(proximal)))


def fingertip_closing_rise(hand: BarrettHand, proximal) -> np.ndarray:
    """How fast a fingertip moves along the approach axis as the coupled finger closes.

    Parameters
    ----------
    hand : BarrettHand
    proximal : float or array
        Proximal flexion, radians.

    Returns
    -------
    float or array
        ``d tip_z / d proximal``, metres per radian: positive while closing drives the tip
        further along the approach (into a table the tip rests on), negative once it lifts
        the tip back towards the palm.

    Examples
    --------
    >>> hand = BarrettHand()
    >>> bool(fingertip_closing_rise(hand, 0.0) > 0.05), bool(fingertip_closing_rise(hand, 1.2) < 0)
    (True, True)
    """
    a = np.asarray(proximal, dtype=np.float64)
    k = 1.0 + hand.coupling
    return (hand.proximal_link * np.cos(a)
            + hand.distal_link * k * np.cos(k * a + hand.distal_rest))


def standoff(hand: BarrettHand, config: HandConfig) -> float:
    """How far outside the object's bounding sphere the palm starts its approach.

    The open hand's raised distal links reach less than 5 cm above the palm face, so
    :data:`_STANDOFF` keeps it outside the sphere; a pre-shaped finger reaches further
    along the approach (11.6 cm at 1.2 rad), and its start moves back by as much, so no
    link starts inside the object (where a mesh collision test would not see it).

    Returns
    -------
    float
        Metres.
    """
    lead = max(float(hand.finger_points(f, config.spread, config.proximal[f],
                                        config.distal[f])[0][:, 2].max())
               for f in range(3)) + max(hand.proximal_radius, hand.distal_radius)
    return max(_STANDOFF, lead + _LEAD_GAP)


def table_roll(direction, plane) -> float:
    """The roll about an approach that makes the fingers close parallel to the table.

    The fingers of the Barrett hand at spread 0 flex in the palm's y-z plane; the roll turns
    the palm's x axis (that plane's normal) to the table normal's component across the
    approach, so the closing plane is the one through the approach most nearly parallel to
    the table.

    Parameters
    ----------
    direction : (3,) float
        Unit vector from the object towards where the hand comes from (the approach is
        ``-direction``, as in :func:`grasp_from_approach`).
    plane : (4,) float
        The table ``n . p + d = 0``, unit ``n`` up.

    Returns
    -------
    float
        Radians, for :func:`visuotactile.hand.kinematics.palm_pose_from_approach`; 0 for an
        approach within :data:`_VERTICAL_SINE` of the table normal (from straight above, no
        roll faces the table more than another).
    """
    z = -np.asarray(direction, dtype=np.float64)
    z = z / np.linalg.norm(z)
    n = np.asarray(plane, dtype=np.float64)[:3]
    across = n - (n @ z) * z
    norm = float(np.linalg.norm(across))
    if norm < _VERTICAL_SINE:
        return 0.0
    return _roll_towards(z, across)


def _roll_towards(approach, vector) -> float:
    """The roll about ``approach`` (the palm's +z) that turns the palm's x axis, the normal
    of the fingers' closing plane at spread 0, towards ``vector``
    (:func:`visuotactile.hand.kinematics.palm_pose_from_approach`'s rolls)."""
    frame = palm_pose_from_approach(np.zeros(3), approach, 0.0)
    return float(np.arctan2(vector @ frame[:3, 1], vector @ frame[:3, 0]))


def grasp_from_approach(collider: ObjectCollider, direction, roll: float, spread: float,
                        center=None, radius: float | None = None,
                        obstacles: ObjectCollider | None = None,
                        preshape: float = 0.0, slide=None) -> Grasp | None:
    """Make one grasp: approach the object's centre from ``direction`` and close the hand.

    Parameters
    ----------
    collider : ObjectCollider
        The mesh planned on.
    direction : (3,) float
        Unit vector from the object's centre towards where the hand comes from.
    roll, spread : float
        Roll of the hand about the approach axis and spread of fingers 1, 2 (radians).
    center, radius : optional
        The object's centre of mass and largest radius (computed if omitted).
    obstacles : ObjectCollider, optional
        Everything the moving hand stops on (the object and its table); the object alone if
        omitted.  The contacts and quality are the object's alone.
    preshape : float
        Proximal flexion of the fingers during the approach (:func:`preshape_config`),
        radians; 0, the open hand.
    slide : (4,) float, optional
        A table plane: close with the palm following the fingertips down to it
        (:func:`visuotactile.hand.motion.slide_grasp`; ``obstacles`` should hold the table).

    Returns
    -------
    Grasp or None
        None if the hand passes the object without touching it, or, with ``slide``, if the
        palm did not descend (the grasp is then the one made without it).
    """
    return _grasps_from_approach(collider, direction, roll, spread, center, radius, obstacles,
                                 preshape, [slide])[0]


def _grasps_from_approach(collider, direction, roll, spread, center, radius, obstacles,
                          preshape, slides, aim=None) -> list:
    """:func:`grasp_from_approach` for each of ``slides`` (None: the palm held still), the
    approach made once for all of them: ``[Grasp or None]``, one per entry.  ``aim``: the
    point the approach is aimed at and the object's largest distance from it, if not its
    centre of mass (:func:`aim_points`); the quality is the centre of mass's either way."""
    if center is None or radius is None:
        center, radius = object_frame(collider.mesh)
    target, reach = (center, radius) if aim is None else aim
    direction = np.asarray(direction, dtype=np.float64)
    direction = direction / np.linalg.norm(direction)
    shaped = preshape_config(spread, preshape)
    # the whole hand starts outside the sphere of the object's largest radius
    back = standoff(collider.hand, shaped)
    start = palm_pose_from_approach(target + direction * (reach + back), -direction, roll)
    moving = collider if obstacles is None else obstacles
    pose, touched = approach_to_contact(moving, start, shaped,
                                        max_distance=2.0 * reach + back)
    if not touched:
        return [None] * len(slides)
    landed, out = pose, []
    for slide in slides:
        if slide is None:
            pose, config = landed, auto_grasp(moving, landed, shaped)
        else:
            # a hand that does not rest on the table after the approach would close as it
            # does with the palm held still: no second grasp to make
            if not can_slide(moving, landed, shaped, slide):
                out.append(None)
                continue
            pose, config = slide_grasp(moving, landed, shaped, slide)
            if np.array_equal(pose, landed):
                out.append(None)
                continue
            slide = np.asarray(slide, dtype=np.float64).copy()
        contacts = collider.contacts(collider.hand.link_poses(config, pose))
        quality = grasp_quality(contacts.points, contacts.normals, center, radius)
        out.append(Grasp(pose, config, contacts, quality,
                         preshape=shaped if float(preshape) != 0.0 else None, slide=slide))
    return out


def aim_points(mesh, plane, center=None, spacing: float = AIM_SPACING,
               steps: int = AIM_STEPS, elongation: float = AIM_ELONGATION):
    """Points along an elongated object's long axis that a hand from above is aimed at.

    The object's footprint is its vertices projected on the table; its long axis is that of
    the footprint's smallest enclosing rectangle (trimesh's ``oriented_bounds_2D``).  Where
    the rectangle is at least ``elongation`` times as long as it is wide, the points lie on
    the line through the centre of mass along that axis, ``spacing`` apart on either side of
    it (``steps`` at most on each), and no nearer the footprint's ends than a finger's half
    width and a fingertip's radius.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The object planned on.
    plane : (4,) float
        The table ``n . p + d = 0``, unit ``n`` up.
    center : (3,) float, optional
        The object's centre of mass (:func:`visuotactile.grasping.quality.object_frame`).
    spacing : float
        Metres between neighbouring points.
    steps : int
        Points on each side of the centre of mass, at most.
    elongation : float
        Length over width of the footprint below which there are none.

    Returns
    -------
    points : (k, 3) float
        The aim points (the centre of mass itself is not among them; ``k`` may be 0).
    axis : (3,) float
        The long axis, a unit vector in the table plane.

    Examples
    --------
    >>> import trimesh
    >>> bar = trimesh.creation.box([0.20, 0.02, 0.02])
    >>> bar = bar.apply_translation([0.0, 0.0, 0.01])
    >>> pts, axis = aim_points(bar, np.array([0.0, 0.0, 1.0, 0.0]))
    >>> np.round(pts[:, 0], 3).tolist(), np.round(np.abs(axis), 3).tolist()
    ([-0.06, -0.03, 0.03, 0.06], [1.0, 0.0, 0.0])
    """
    plane = check_plane(plane)
    if center is None:
        center, _ = object_frame(mesh)
    center = np.asarray(center, dtype=np.float64)
    # an orthonormal basis of the table plane (negated: the basis the benchmarks of
    # docs/results/grasping were run with, to the last bit; the axis's sign is fixed below)
    e1, e2 = -frame_with_z(plane[:3])[:, :2].T
    flat = (np.asarray(mesh.vertices, dtype=np.float64) - center) @ np.stack([e1, e2], 1)
    none = np.zeros((0, 3)), e1
    if len(flat) < 3:
        return none
    try:
        transform, extents = trimesh.bounds.oriented_bounds_2D(flat)
    except Exception:             # a degenerate footprint (every vertex on one line)
        return none
    long_side = int(np.argmax(extents))
    if extents[long_side] < elongation * max(float(extents[1 - long_side]), 1e-9):
        return none
    # the rectangle's long side, back in the plane's basis (the transform rotates into it)
    u2 = np.asarray(transform, dtype=np.float64)[long_side, :2]
    u2 = u2 / np.linalg.norm(u2)
    axis = u2[0] * e1 + u2[1] * e2
    if axis[np.argmax(np.abs(axis))] < 0:       # one sign for either way along the axis
        axis, u2 = -axis, -u2
    along = flat @ u2
    lo, hi = float(along.min()) + _AIM_MARGIN, float(along.max()) - _AIM_MARGIN
    ts = [k * spacing for k in range(-int(steps), int(steps) + 1)
          if k != 0 and lo <= k * spacing <= hi]
    return center + np.outer(ts, axis), axis


def _aimed_hands(mesh, center, plane, spreads, preshapes, slides):
    """The approaches from straight above aimed at :func:`aim_points`: ``(aim, roll,
    spread, preshape)``, ``aim`` the point and the object's largest distance from it.

    They are the pinches' postures only: the spreads of :data:`SLIDE_SPREADS` and the
    pre-shapes of ``slides``.  Aimed every 15 mm along 6 training meshes lying on a table (a
    knife, a screwdriver, a spoon, a spatula, a wrench and scissors; 2 stable poses each,
    every spread and pre-shape tried, every force-closure grasp lifted at friction 0.6), 187
    of the 195 grasps that held were at spreads 0 and 45 degrees and none at the 1.5 rad
    pre-shape (docs/results/grasping/failure_analysis.md, seventh pass)."""
    spreads = [s for s in spreads if any(np.isclose(s, t) for t in SLIDE_SPREADS)]
    preshapes = [p for p in preshapes if any(np.isclose(p, t) for t in slides)]
    points, axis = aim_points(mesh, plane, center, AIM_SPACING, AIM_STEPS, AIM_ELONGATION)
    if not len(points) or not spreads or not preshapes:
        return
    # the roll whose palm x axis (the closing plane's normal) lies along the long axis
    across = _roll_towards(-plane[:3], axis)
    vertices = np.asarray(mesh.vertices, dtype=np.float64)
    for point in points:
        reach = float(np.linalg.norm(vertices - point, axis=1).max())
        for roll in _AIM_ROLLS:
            for spread in spreads:
                for preshape in preshapes:
                    yield (point, reach), across + roll, spread, preshape


def candidate_hands(center, radius: float, n_directions: int, rolls, spreads, preshapes,
                    hand: BarrettHand, plane=None):
    """The hand poses the planner starts from: every approach, roll, spread and pre-shape.

    Parameters
    ----------
    center, radius
        The object's centre of mass and largest radius.
    n_directions : int
        Approach directions (:func:`fibonacci_sphere`); with a ``plane``, straight down
        onto it as well, at rolls 30 degrees apart (not ``rolls``).
    rolls, spreads, preshapes : sequence of float
        Radians; with a ``plane`` the rolls count from :func:`table_roll`.
    hand : BarrettHand
    plane : (4,) float, optional
        The table (unit normal up).  A start whose pre-shaped hand reaches below it is left
        out: the approach is a straight line, clear at both ends, clear throughout.

    Yields
    ------
    direction : (3,) float
    roll, spread, preshape : float
    skipped : bool
        True for a start under the table (yielded so a benchmark can count it; the planner
        passes over it).
    """
    directions = fibonacci_sphere(n_directions)
    if plane is not None:
        # straight down onto the table, the approach a robot takes to an object lying flat
        # on it, is in no lattice of a few dozen directions (the nearest lies 10 to 20
        # degrees off), and tilted that far the lower fingertips meet the table first
        directions = np.vstack([directions, plane[:3]])
    for k, direction in enumerate(directions):
        offset = 0.0 if plane is None else table_roll(direction, plane)
        # from straight above, the rolls turn the closing direction about the object lying
        # there; a pinch holds a bar only within the friction cone (about 20 degrees at
        # mu 0.4) of its cross-section, so the rolls are spaced 30 degrees apart
        top = plane is not None and k == len(directions) - 1
        for roll in (np.arange(_TOP_ROLLS) * np.pi / _TOP_ROLLS if top else rolls):
            for spread in spreads:
                for preshape in preshapes:
                    shaped = preshape_config(spread, preshape)
                    skipped = plane is not None and hand_clearance(
                        hand, palm_pose_from_approach(
                            center + direction * (radius + standoff(hand, shaped)),
                            -direction, offset + roll),
                        shaped, plane) < -TABLE_TOLERANCE
                    yield direction, offset + roll, spread, preshape, skipped


def plan_grasps(mesh, n_directions: int = 32, spreads=DEFAULT_SPREADS, rolls=DEFAULT_ROLLS,
                hand: BarrettHand | None = None, collider: ObjectCollider | None = None,
                ranking: Optional[str] = None, observed=None, table=None, seed=0,
                preshapes=None, slides=None, aim: bool = True):
    """Plan grasps on a mesh or a completion and rank them, best first.

    Parameters
    ----------
    mesh : trimesh.Trimesh or visuotactile.completion.Completion
        The object to plan on (a completion, or the true mesh), metres.  A
        :class:`~visuotactile.completion.Completion` lends its network probabilities to the
        ``confidence`` lever.
    n_directions : int
        Approach directions sampled on the sphere.
    spreads, rolls : sequence of float
        Spreads and hand rolls tried at each direction, radians; with a ``table`` the rolls
        count from the one whose fingers close parallel to it (:func:`table_roll`).
    hand : BarrettHand, optional
    collider : ObjectCollider, optional
        A collider already built for ``mesh`` (saves rebuilding its BVH).
    ranking : str, optional
        A ranking of :mod:`visuotactile.grasping.ranking` (``energy``, ``confidence``,
        ``robust``, ``lift``, ``combined`` or levers joined by ``+``); default
        :func:`~visuotactile.grasping.ranking.default_ranking`.
    observed : (m, 3) float, optional
        The depth cloud and touches the completion was made from (its frame), which the
        ``confidence`` lever trusts.
    table : (4,) float, optional
        The support plane ``n . p + d = 0`` (``n`` towards the object).  The table is an
        obstacle, as in the execution on the true object: the approach and the fingers stop
        on it; an approach whose open hand starts below the table, a grasp whose hand
        reaches into it, and one that touches the table but not the object are dropped.
    seed : int
        Seed of the ``robust`` lever's pose perturbations.
    preshapes : sequence of float, optional
        Proximal flexions the fingers are pre-shaped to before the approach (radians);
        default :data:`TABLE_PRESHAPES` with a table, :data:`DEFAULT_PRESHAPES` (the open
        hand) without.
    slides : sequence of float, optional
        The pre-shapes at which approaches are also closed sliding the fingertips along the
        table (module docstring); default :data:`TABLE_SLIDES`; ignored without a table.
    aim : bool
        With a table, also approach from straight above aimed at points along an elongated
        object's long axis (:func:`aim_points`; module docstring).

    Returns
    -------
    list of Grasp
        Every candidate that touched the object (and cleared the table), best first; with
        the default ``energy`` ranking sorted by GraspIt!'s energy
        ``-(30 volume + 100 epsilon)`` (lowest first); grasps without force closure come
        after all force-closure grasps.
    """
    parse_ranking(ranking)                  # an unknown name fails before the planning
    completion = None
    if hasattr(mesh, "mesh") and hasattr(mesh, "method"):        # a Completion
        completion, mesh = mesh, mesh.mesh
    if collider is None:
        collider = ObjectCollider(mesh, hand)
    plane = None if table is None else check_plane(table)
    if preshapes is None:
        preshapes = DEFAULT_PRESHAPES if plane is None else TABLE_PRESHAPES
    slides = TABLE_SLIDES if slides is None else tuple(float(s) for s in slides)
    if len(spreads) == 0 or len(rolls) == 0 or len(preshapes) == 0:
        raise InputError("need at least one spread, one roll and one pre-shape to plan with")
    hand = collider.hand
    for s in spreads:
        if not hand.spread_limits[0] <= s <= hand.spread_limits[1]:
            raise InputError(f"spread {s} rad is outside [0, pi]")
    for p in preshapes:
        if not hand.proximal_limits[0] <= p <= hand.proximal_limits[1]:
            raise InputError(f"pre-shape {p} rad is outside the proximal joints' limits "
                             f"[0, {hand.proximal_limits[1]:.2f}]")
    center, radius = object_frame(collider.mesh)
    obstacles = None
    if plane is not None:
        obstacles = ObjectCollider([collider.mesh, table_slab(plane, center)], hand)
    starts = [(direction, roll, spread, preshape, None) for direction, roll, spread, preshape,
              skipped in candidate_hands(center, radius, n_directions, rolls, spreads,
                                         preshapes, hand, plane) if not skipped]
    if plane is not None and aim:
        starts += [(plane[:3], roll, spread, preshape, target) for target, roll, spread, preshape
                   in _aimed_hands(collider.mesh, center, plane, spreads, preshapes, slides)]
    grasps = []
    for direction, roll, spread, preshape, target in starts:
        ways = [None]
        if (plane is not None and float(np.dot(direction, plane[:3])) >= _SLIDE_COS
                and any(np.isclose(spread, s) for s in SLIDE_SPREADS)
                and any(np.isclose(preshape, s) for s in slides)):
            ways.append(plane)
        for g in _grasps_from_approach(collider, direction, roll, spread, center, radius,
                                       obstacles, preshape, ways, aim=target):
            # the table stops the hand as the object does: fingertips that come to rest on
            # the table and then close onto the object make a grasp a robot makes (fingers
            # sliding in along the table top); one that touches only the table is none.  A
            # sliding grasp's pre-shape was clear of the table where it landed (the palm
            # then descended), so only its closed hand is checked where it ended
            if g is None or (plane is not None and len(g.contacts) == 0):
                continue
            if plane is None or (table_feasible(hand, g.pose, g.config, plane,
                                                preshape=g.approach_config)
                                 if g.slide is None else
                                 hand_clearance(hand, g.pose, g.config, plane)
                                 >= -TABLE_TOLERANCE):
                grasps.append(g)
    return rank_grasps(grasps, ranking, collider=collider, completion=completion,
                       observed=observed, center=center, radius=radius, seed=seed,
                       table=plane)

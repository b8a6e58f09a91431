"""A physics lift test of an executed grasp (MuJoCo), the simulated twin of Table V.

Watkins-Valls et al. 2019 (Table V) count a grasp a success when the real Barrett hand lifts
the object and it stays in the hand.  This module repeats that in MuJoCo:

1. the object is split into convex pieces with CoACD (Wei et al., "Approximate convex
   decomposition for 3D meshes with collision-aware concavity and tree search", SIGGRAPH
   2022), because MuJoCo collides every mesh as its convex hull (docs/architecture.md, section 9);
   the split is slow, so it is cached on disk per mesh;
2. the hand is built from the same primitives as the kinematic model; the palm is a free
   body welded to a kinematic target (a mocap body, which alone would move without a
   velocity and so could not drag the object by friction); each finger joint is a position
   servo with a torque limit;
3. the hand re-approaches and closes kinematically on the convex pieces, so the simulation
   starts with the fingers touching and nothing interpenetrating;
4. on a table (``table``, the plane ``n . p + d = 0`` of :mod:`visuotactile.grasping.table`;
   the table-top benchmark) the object stands on a static box under world gravity from the
   first step, and the servos squeeze past the contact while it stands there: a grasp that
   pushes or tips the object does so here.  Without a table (the paper's floating views)
   the squeeze happens without gravity, as if the object were held while the hand closes,
   and gravity is switched on after it;
5. the hand lifts the object 20 cm against gravity and holds it; the grasp succeeds, as in
   the paper, if the object came up with the hand (its centre rose at least half the lift)
   and is still in the hand at the end.  How far it slid in the hand is measured beside
   the verdict (``slip``; ``max_slip`` makes a stricter test that also fails a grasp the
   object slid in).  The result also says what happened before the lift (how many of the
   palm and fingers touched the object, how far it was pushed or tipped), for the failure
   analysis.

Three settings of the simulation are physical choices that every method's lifts share:

- contacts are stiff (:data:`CONTACT_SOLREF`): MuJoCo's default soft contact has a time
  constant of 0.02 s, which makes its stiffness scale with the mass it moves, and a 100 g
  pear squeezed by 12 N fingertips sank 6 mm into them, a spring whose release flung it;
  at 0.004 s (twice the time step, the stiffest MuJoCo advises) and an impedance of 0.95
  to 0.99 the fingertips press in by a fraction of a millimetre, as a rubber pad on rigid
  plastic does;
- the grip builds up (``squeeze_rate``): the servos' aim moves from contact to its squeeze
  at 1 rad/s, as a real Barrett finger closes at finite speed, instead of jumping there;
- the object's body frame is at its centre of mass (a numerical matter: a free body whose
  frame lies a metre from its mass integrates a fast spin as a drift of that frame).

The simulation is deterministic.  ``mujoco`` and ``coacd`` are imported only inside the
functions that need them, so the rest of the package works without the physics extra.
"""
from __future__ import annotations

import hashlib
import json
import os
import tempfile
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import trimesh

from ..errors import InputError
from ..hand.motion import SLIDE_REACH, approach_to_contact, auto_grasp, clear_start, slide_grasp
from ..hand.collision import ObjectCollider
from ..hand.kinematics import KNUCKLES, PALM, BarrettHand, HandConfig
from .quality import FRICTION
from .table import check_plane, gravity_from_plane, plane_height, table_box_pose, table_slab

__all__ = ["LiftResult", "convex_pieces", "default_cache_dir", "lift_test", "hand_object_spec",
           "hand_object_mjcf", "resting_table", "rest_on_table", "settle_on_table",
           "CONTACT_SOLREF", "CONTACT_SOLIMP", "SQUEEZE_RATE", "MIN_RISE", "solid_pieces"]

#: half the depth of the simulated table's block, metres
TABLE_HALF_DEPTH = 0.25
#: rolling resistance of an object on the table, metres (the lever arm of the resisting
#: torque per newton of load): millimetres for soft or uneven bodies on wood; without it a
#: round fruit whose convex pieces are smooth rolls for ever on the slightest slope of a
#: contact
TABLE_ROLLING = 0.002
#: MuJoCo ``solref`` (time constant s, damping ratio) of every contact: stiff, see the module
#: docstring
CONTACT_SOLREF = (0.004, 1.0)
#: MuJoCo ``solimp`` of every contact: impedance 0.95 to 0.99 (MuJoCo's 0.9 to 0.95 lets a
#: squeezed 50 g ball sink 1.1 mm into the fingertips at the stiff time constant, this 0.6)
CONTACT_SOLIMP = (0.95, 0.99, 0.001, 0.5, 2.0)
#: how fast the servos' aim closes from contact to the squeeze, rad/s (module docstring)
SQUEEZE_RATE = 1.0
#: the object must rise at least this fraction of the lift for a grasp to count as held
MIN_RISE = 0.5
#: CoACD settings: coarse enough to take seconds, not minutes, on a 16k-triangle scan
COACD_PARAMS = dict(threshold=0.1, max_convex_hull=16, preprocess_resolution=30,
                    resolution=1000, mcts_iterations=60, mcts_nodes=15, mcts_max_depth=2)


@dataclass(frozen=True)
class LiftResult:
    """Outcome of one lift trial.

    Parameters
    ----------
    success : bool
        The object stayed in the hand.
    slip : float
        Displacement of the object relative to the palm from the start of the lift to the
        end of the hold, metres.
    rise : float
        How far the object's centre of mass rose against gravity, metres.
    in_contact : bool
        Whether the hand still touched the object at the end.
    touching : int
        How many of the palm and the three fingers touched the object just before the lift
        (-1: not measured).
    shift : float
        How far the object's centre of mass moved from the start to just before the lift
        (pushed by the closing hand), metres.
    tilt : float
        How far the object turned over the same time, radians.
    """

    success: bool
    slip: float
    rise: float
    in_contact: bool
    touching: int = -1
    shift: float = float("nan")
    tilt: float = float("nan")


def default_cache_dir() -> Path:
    """Where convex decompositions are cached: ``$VISUOTACTILE_CACHE/coacd`` or
    ``~/.cache/visuotactile/coacd``."""
    root = os.environ.get("VISUOTACTILE_CACHE")
    base = Path(root) if root else Path.home() / ".cache" / "visuotactile"
    return base / "coacd"


def _mesh_key(mesh: trimesh.Trimesh, params: dict) -> str:
    h = hashlib.sha1()
    h.update(np.ascontiguousarray(mesh.vertices, dtype=np.float64).tobytes())
    h.update(np.ascontiguousarray(mesh.faces, dtype=np.int64).tobytes())
    h.update(json.dumps(params, sort_keys=True).encode())
    return h.hexdigest()


def convex_pieces(mesh, cache_dir=None, seed: int = 0, **params) -> list:
    """Split a mesh into convex pieces with CoACD, cached on disk.

    Parameters
    ----------
    mesh : trimesh.Trimesh
        The object (need not be watertight), in its own frame: decompose it once and move
        the pieces with the object, so every view of it reuses the cache.
    cache_dir : path, optional
        Cache folder (default :func:`default_cache_dir`); ``False`` disables the cache.
    seed : int
        CoACD's random seed (the split is deterministic for a given seed).
    **params
        CoACD options overriding ``COACD_PARAMS``.

    Returns
    -------
    list of trimesh.Trimesh
        Convex pieces.  A mesh that is already convex is returned as its own hull without
        calling CoACD.
    """
    if not isinstance(mesh, trimesh.Trimesh) or len(mesh.faces) == 0:
        raise InputError("need a non-empty trimesh.Trimesh to decompose")
    if mesh.is_watertight and mesh.is_convex:
        return [mesh.convex_hull]
    settings = {**COACD_PARAMS, **params, "seed": int(seed)}
    path = None
    if cache_dir is not False:
        folder = Path(cache_dir) if cache_dir is not None else default_cache_dir()
        path = folder / f"{_mesh_key(mesh, settings)}.npz"
        if path.exists():
            with np.load(path) as data:
                n = int(data["n"])
                return [trimesh.Trimesh(data[f"v{i}"], data[f"f{i}"], process=False)
                        for i in range(n)]
    import coacd

    coacd.set_log_level("error")
    parts = coacd.run_coacd(coacd.Mesh(np.asarray(mesh.vertices, dtype=np.float64),
                                       np.asarray(mesh.faces, dtype=np.int32)), **settings)
    pieces = [trimesh.Trimesh(np.asarray(v), np.asarray(f), process=False) for v, f in parts]
    if path is not None:
        path.parent.mkdir(parents=True, exist_ok=True)
        arrays = {"n": np.array(len(pieces))}
        for i, p in enumerate(pieces):
            arrays[f"v{i}"], arrays[f"f{i}"] = p.vertices, p.faces
        # written under a temporary name, then renamed: a reader never sees half a file
        fd, tmp = tempfile.mkstemp(dir=path.parent, suffix=".npz.tmp")
        with os.fdopen(fd, "wb") as fh:
            np.savez(fh, **arrays)
        os.replace(tmp, path)
    return pieces


# ---------------------------------------------------------------------- the MuJoCo model
def _quat(R: np.ndarray) -> np.ndarray:
    """MuJoCo quaternion (w, x, y, z) of a rotation matrix."""
    import mujoco

    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=np.float64).ravel())
    return q


#: convex pieces enclosing less than this are dropped, m^3 (a cubic millimetre): MuJoCo
#: refuses to compile a mesh with (almost) no volume, and such a sliver adds no contact the
#: pieces around it do not make
MIN_PIECE_VOLUME = 1e-9


def solid_pieces(pieces) -> list:
    """The convex pieces that MuJoCo can collide: flat slivers dropped.

    A convex split of a scan or a completion can leave a piece that is a sliver (coplanar
    points, a hull of no volume), which MuJoCo refuses to compile.  If every piece is such,
    the pieces' joint convex hull stands in, unless it has no volume either.

    Parameters
    ----------
    pieces : sequence of trimesh.Trimesh

    Returns
    -------
    list of trimesh.Trimesh

    Raises
    ------
    InputError
        The pieces together enclose no volume (a flat or empty object).
    """
    pieces = [p for p in pieces if p is not None and len(p.vertices) >= 4]

    def volume(mesh) -> float:
        try:
            # a flat hull's mass properties divide by its zero volume
            with np.errstate(invalid="ignore", divide="ignore"):
                return float(mesh.convex_hull.volume)
        except Exception:                   # noqa: BLE001 - qhull fails on flat input
            return 0.0

    kept = [p for p in pieces if volume(p) > MIN_PIECE_VOLUME]
    if kept:
        return kept
    if pieces:
        whole = trimesh.util.concatenate(pieces)
        if volume(whole) > MIN_PIECE_VOLUME:
            return [whole.convex_hull]
    raise InputError("the object's convex pieces enclose no volume; a lift needs a solid object")


#: what the lift test derives from the last few sets of pieces it lifted alone (their joint
#: hull, the collider the fingers re-close on), newest last: the lift check tries a
#: completion's grasps one after another on the same pieces, and building these again for
#: each was a tenth of its time
_RECENT_PIECES: dict = {}
_RECENT_KEPT = 4


def _derived(pieces, name, build):
    """``build()``, kept while the same pieces (the same objects, unchanged) come back."""
    # an entry holds the pieces themselves, so their ids cannot be reused while it lasts;
    # their hashes change if they are edited in place
    key = tuple((id(p), hash(p)) for p in pieces)
    entry = _RECENT_PIECES.pop(key, None) or {"pieces": list(pieces)}
    _RECENT_PIECES[key] = entry
    while len(_RECENT_PIECES) > _RECENT_KEPT:
        del _RECENT_PIECES[next(iter(_RECENT_PIECES))]
    if name not in entry:
        entry[name] = build()
    return entry[name]


def hand_object_spec(hand: BarrettHand, pieces, pose, config: HandConfig, mass: float = 0.25,
                     friction: float = FRICTION, finger_torque: float = 1.5,
                     table=None, gravity=(0.0, 0.0, 0.0)):
    """The MuJoCo model of the hand at ``pose`` / ``config`` and a free object of ``pieces``.

    Built in code with ``mujoco.MjSpec`` (its MJCF is ``spec.to_xml()``), not assembled as
    text: the model it compiles is the one the MJCF text of earlier versions gave, field for
    field, and the lift tests give the same verdicts (12 of 12 lifts of boxes, cans and balls
    compared, slips within 0.05 mm: the text rounded numbers to 9 digits).

    Parameters
    ----------
    hand : BarrettHand
    pieces : list of trimesh.Trimesh
        Convex pieces of the object, in the world frame.
    pose : (4, 4) float
        Palm pose.
    config : HandConfig
        Initial joint values (the spread is fixed).
    mass : float
        Object mass, kg (its inertia is that of the pieces' hull at uniform density).
    friction : float
        Sliding friction coefficient of the hand-object contacts.
    finger_torque : float
        Torque limit of each proximal servo, N m (the distal servos get a third).
    table : (4,) float, optional
        A table top ``n . p + d = 0`` (``n`` up): a static 1.2 m square block half a metre
        deep, its top on the plane, under the object; it touches both the hand and the object (with
        the same friction).
    gravity : (3,) float
        The model's gravity at the start, m/s^2.

    Returns
    -------
    mujoco.MjSpec
    """
    import mujoco

    pieces = solid_pieces(pieces)
    hull = _derived(pieces, "hull", lambda: trimesh.util.concatenate(pieces).convex_hull)
    if hull.volume > 1e-12:
        com = hull.center_mass
        inertia = hull.moment_inertia * (mass / hull.mass)
    else:
        # a flat object has no volume to integrate: take a solid ball as wide as it is
        com = hull.bounds.mean(axis=0)
        inertia = np.eye(3) * 0.4 * mass * (0.5 * float(hull.extents.max())) ** 2
    spec = mujoco.MjSpec()
    spec.modelname = "barrett_lift"
    spec.compiler.degree = False
    spec.compiler.autolimits = True
    opt = spec.option
    opt.timestep, opt.gravity = 0.002, [float(v) for v in np.asarray(gravity).reshape(3)]
    opt.cone, opt.impratio = mujoco.mjtCone.mjCONE_ELLIPTIC, 10.0
    opt.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    top = spec.default
    top.joint.damping, top.joint.armature = [0.05, 0.0, 0.0], 0.001
    top.joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
    hand_class = spec.add_default("hand", top)
    object_class = spec.add_default("object", top)
    for cls, contype, conaffinity, density in ((hand_class, 1, 2, 1000.0),
                                               (object_class, 2, 1, 0.0)):
        cls.geom.contype, cls.geom.conaffinity, cls.geom.condim = contype, conaffinity, 4
        cls.geom.friction = [friction, 0.01, 0.0001]
        cls.geom.solref, cls.geom.solimp = list(CONTACT_SOLREF), list(CONTACT_SOLIMP)
        cls.geom.density = density
    # the object's body frame sits at its centre of mass: a free body whose frame is far
    # from its mass (the camera frame's origin, a metre away) integrates a spin as a drift
    # of its origin, w^2 r dt^2 a step, and a small object turning fast in a squeeze was
    # flung metres by the integrator alone
    com = np.asarray(com, dtype=np.float64)
    for i, p in enumerate(pieces):
        spec.add_mesh(name=f"piece{i}",
                      uservert=(np.asarray(p.vertices, np.float64) - com).ravel())
    pose = np.asarray(pose, dtype=np.float64)
    world = spec.worldbody
    if table is not None:
        # a solid block, not a 2 cm board: a finger pressing an object into a thin box can
        # push it through in one step (penetration past the box's middle flips the contact)
        T = table_box_pose(table, hull.bounds.mean(axis=0), thickness=2 * TABLE_HALF_DEPTH)
        # the table touches the hand (its contype 2 & the hand's conaffinity 2) and the
        # object (the object's contype 2 & its conaffinity 3)
        world.add_geom(name="table", type=mujoco.mjtGeom.mjGEOM_BOX,
                       size=[0.6, 0.6, TABLE_HALF_DEPTH],
                       pos=T[:3, 3], quat=_quat(T[:3, :3]), contype=2, conaffinity=3, condim=6,
                       friction=[friction, 0.01, TABLE_ROLLING], solref=list(CONTACT_SOLREF),
                       solimp=list(CONTACT_SOLIMP))
    world.add_body(name="target", mocap=True, pos=pose[:3, 3], quat=_quat(pose[:3, :3]))
    palm = world.add_body(name="palm", pos=pose[:3, 3], quat=_quat(pose[:3, :3]))
    palm.add_freejoint()
    shapes = hand.link_shapes()
    local = hand.link_poses(config)
    for k in (PALM,) + KNUCKLES:
        T = local[k]
        palm.add_geom(type=mujoco.mjtGeom.mjGEOM_BOX, size=np.asarray(shapes[k].size) / 2,
                      pos=T[:3, 3], quat=_quat(T[:3, :3]), default=hand_class)
    r_rest = hand.distal_rest
    for f in range(3):
        joint, u = hand.finger_base(f, config.spread)
        axis = np.cross(u, [0.0, 0.0, 1.0])
        prox_end = hand.proximal_link * u
        d = np.cos(r_rest) * u + np.sin(r_rest) * np.array([0.0, 0.0, 1.0])
        dist_end = (hand.distal_link - hand.distal_radius) * d
        prox = palm.add_body(name=f"proximal{f}", pos=joint)
        prox.add_joint(name=f"proximal{f}", axis=axis, range=hand.proximal_limits,
                       default=hand_class)
        prox.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=np.r_[0.0, 0.0, 0.0, prox_end],
                      size=[hand.proximal_radius, 0, 0], default=hand_class)
        dist = prox.add_body(name=f"distal{f}", pos=prox_end)
        dist.add_joint(name=f"distal{f}", axis=axis, range=hand.distal_limits,
                       default=hand_class)
        dist.add_geom(type=mujoco.mjtGeom.mjGEOM_CAPSULE, fromto=np.r_[0.0, 0.0, 0.0, dist_end],
                      size=[hand.distal_radius, 0, 0], default=hand_class)
    obj = world.add_body(name="object", pos=com, mass=mass, ipos=[0.0, 0.0, 0.0],
                         fullinertia=[inertia[0, 0], inertia[1, 1], inertia[2, 2],
                                      inertia[0, 1], inertia[0, 2], inertia[1, 2]],
                         explicitinertial=True)
    obj.add_freejoint()
    for i in range(len(pieces)):
        obj.add_geom(type=mujoco.mjtGeom.mjGEOM_MESH, meshname=f"piece{i}", default=object_class)
    # a stiff weld: the palm follows its target within a fraction of a millimetre
    weld = spec.add_equality(type=mujoco.mjtEq.mjEQ_WELD, name1="palm", name2="target",
                             objtype=mujoco.mjtObj.mjOBJ_BODY, solref=[0.004, 1.0])
    # no anchor and no relative pose given: the weld holds the pose the model starts in,
    # at full torque scale (MJCF's defaults for <weld>)
    weld.data = np.r_[np.zeros(10), 1.0, np.zeros(len(weld.data) - 11)]
    # stiff position servos that saturate at the torque limit once a finger is blocked, as
    # the Barrett's motors stall: 1.5 N m at the proximal joint is about 12 N at a fingertip
    for f in range(3):
        for name, kp, limit in ((f"proximal{f}", 20.0, finger_torque),
                                (f"distal{f}", 10.0, finger_torque / 3)):
            a = spec.add_actuator(target=name, trntype=mujoco.mjtTrn.mjTRN_JOINT)
            a.set_to_position(kp=kp)
            a.forcerange = [-limit, limit]   # autolimits: limited where a range is given
    return spec


def hand_object_mjcf(hand: BarrettHand, pieces, pose, config: HandConfig, mass: float = 0.25,
                     friction: float = FRICTION, finger_torque: float = 1.5,
                     table=None, gravity=(0.0, 0.0, 0.0)) -> str:
    """The MJCF text of :func:`hand_object_spec` (the same arguments), to inspect or save."""
    return hand_object_spec(hand, pieces, pose, config, mass=mass, friction=friction,
                            finger_torque=finger_torque, table=table, gravity=gravity).to_xml()


def resting_table(pieces, table) -> np.ndarray:
    """The table moved to touch the lowest point of the convex pieces.

    The pieces bulge a little past the scanned surface the stable pose was found for, so the
    table of the scene would cut into them by a fraction of a millimetre (or miss them); the
    physics starts from the object resting on its table instead.
    """
    plane = check_plane(table)
    low = min(float(plane_height(plane, p.vertices).min()) for p in pieces)
    return np.r_[plane[:3], plane[3] - low]


def _angle(Ra: np.ndarray, Rb: np.ndarray) -> float:
    c = 0.5 * (float(np.trace(Ra.T @ Rb)) - 1.0)
    return float(np.arccos(np.clip(c, -1.0, 1.0)))


def lift_test(pieces, pose, config: HandConfig, hand: BarrettHand | None = None,
              gravity=None, lift_height: float = 0.20, mass: float = 0.25,
              friction: float = FRICTION, squeeze: float = 0.3, max_slip=None,
              settle_time: float = 0.4, lift_time: float = 1.0,
              hold_time: float = 1.0, table=None, preshape=None,
              squeeze_rate=SQUEEZE_RATE, min_rise: float = MIN_RISE,
              slide: bool = False) -> LiftResult:
    """Lift the object with an executed grasp in MuJoCo and check that it stays in the hand.

    Parameters
    ----------
    pieces : list of trimesh.Trimesh
        Convex pieces of the object (:func:`convex_pieces`), in the grasp's frame.
    pose : (4, 4) float
        Palm pose of the executed grasp.
    config : HandConfig
        Joint values of the executed grasp; its spread is used, the fingers re-close on the
        pieces.
    hand : BarrettHand, optional
    gravity : (3,) float, optional
        Gravity in the grasp's frame, m/s^2; by default straight down into the ``table``,
        or "down" in the camera's optical frame (+y) of a level camera without one.  The
        hand lifts against it.
    lift_height : float
        Lift distance, metres (the paper's 20 cm).
    mass : float
        Object mass, kg (:func:`visuotactile.grasping.mass.object_mass`).
    friction : float
        Friction coefficient of every contact (hand, object, table); by default the 0.4
        the planner's quality assumes.
    squeeze : float
        How far past contact the finger servos aim, radians.
    max_slip : float, optional
        A stricter test: the largest object displacement relative to the palm still
        counted as held, metres (None, the default: the paper's verdict, held whatever it
        slid; the slip is measured either way).
    settle_time, lift_time, hold_time : float
        Durations of the squeeze, the lift and the hold, seconds.
    table : (4,) float, optional
        The table the object stands on, ``n . p + d = 0`` with ``n`` up (module docstring,
        step 4), in the grasp's frame; moved to touch the pieces' lowest point
        (:func:`resting_table`).
    preshape : HandConfig, optional
        The finger posture the grasp approached with and closed from
        (:attr:`visuotactile.grasping.planner.Grasp.preshape`); the open hand at
        ``config``'s spread if omitted.
    squeeze_rate : float, optional
        Close the servos' aim from contact to ``squeeze`` past it at this many rad/s (a
        real hand's fingers close at a finite speed, so the grip builds up); None steps it
        there at once (the benchmark before 2026-12-15).
    min_rise : float
        The fraction of ``lift_height`` the object's centre must rise for the grasp to
        count as held.
    slide : bool
        The grasp closed with the palm following its fingertips down to the ``table``
        (:func:`visuotactile.hand.motion.slide_grasp`, :attr:`visuotactile.grasping.planner.
        Grasp.slide`): the re-approach starts far enough back for that descent and the
        fingers re-close the same way.

    Returns
    -------
    LiftResult
    """
    import mujoco

    hand = hand if hand is not None else BarrettHand()
    pieces = list(pieces)
    if not pieces:
        raise InputError("need at least one convex piece of the object to lift")
    if gravity is None:
        gravity = gravity_from_plane(table) if table is not None else (0.0, 9.81, 0.0)
    g = np.asarray(gravity, dtype=np.float64).reshape(3)
    if not np.linalg.norm(g) > 0:
        raise InputError(f"gravity must be a non-zero vector; got {gravity}")
    if not (np.isfinite(mass) and mass > 0):
        raise InputError(f"the object's mass must be a positive number of kg; got {mass}")
    if not (np.isfinite(friction) and friction > 0):
        raise InputError(f"friction must be a positive coefficient; got {friction}")
    up = -g / np.linalg.norm(g)
    pose = np.asarray(pose, dtype=np.float64)
    if slide and table is None:
        raise InputError("a grasp that slid its fingertips along the table needs the table "
                         "to lift from (table=)")
    if table is not None:
        table = resting_table(pieces, table)

    # re-close kinematically on the pieces MuJoCo will collide with, which bulge slightly
    # past the scanned surface, so the simulation starts touching and not interpenetrating;
    # on a table the fingers stop on the table top too
    def obstacles() -> ObjectCollider:
        # the convex pieces kept apart: each bounds the hand's clearance by its own hull
        slab = [] if table is None else [
            table_slab(table, trimesh.util.concatenate(pieces).bounds.mean(axis=0))]
        return ObjectCollider(pieces + slab, hand)

    key = ("collider", hand, None if table is None else tuple(np.asarray(table).tolist()))
    collider = _derived(pieces, key, obstacles)
    # a sliding grasp's palm ended up to SLIDE_REACH either way from where its approach
    # landed: the re-approach starts and searches that much further
    reach = SLIDE_REACH if slide else 0.0
    # the hand re-approaches in the posture it approached with (a pre-shape on a table),
    # from 3 cm back, or nearer where that start lies inside the table or the pieces
    open_hand = HandConfig(spread=config.spread) if preshape is None else preshape
    back, distance = clear_start(collider, pose, open_hand, 0.03 + reach)
    # the search is as long as before, less what the start moved nearer (0 where it was clear)
    nearer = 0.03 + reach - distance
    start, _ = approach_to_contact(collider, back, open_hand,
                                   max_distance=0.03 + 2 * reach - nearer)
    if slide:
        start, closed = slide_grasp(collider, start, open_hand, table)
    else:
        closed = auto_grasp(collider, start, open_hand)

    model = hand_object_spec(hand, pieces, start, closed, mass=mass, friction=friction,
                             table=table, gravity=g if table is not None else (0, 0, 0)
                             ).compile()
    data = mujoco.MjData(model)
    for f in range(3):
        data.joint(f"proximal{f}").qpos[0] = closed.proximal[f]
        data.joint(f"distal{f}").qpos[0] = closed.distal[f]
    target = np.empty(6)
    target[0::2] = np.minimum(closed.proximal + squeeze, hand.proximal_limits[1])
    target[1::2] = np.minimum(closed.distal + squeeze / 3.0, hand.distal_limits[1])
    first = np.empty(6)
    first[0::2], first[1::2] = closed.proximal, closed.distal
    data.ctrl[:] = target if squeeze_rate is None else first
    mujoco.mj_forward(model, data)

    palm_id = model.body("target").mocapid[0]
    palm_body = model.body("palm").id
    obj_id = model.body("object").id
    # which of the palm and the three fingers a hand body belongs to
    part = {palm_body: 0}
    for f in range(3):
        part[model.body(f"proximal{f}").id] = part[model.body(f"distal{f}").id] = f + 1
    palm0 = data.mocap_pos[palm_id].copy()
    com0, rot0 = data.xipos[obj_id].copy(), data.xmat[obj_id].reshape(3, 3).copy()
    dt = model.opt.timestep

    def run(seconds: float, lift_from: float | None = None, ramp: bool = False):
        n = int(round(seconds / dt))
        for k in range(n):
            if ramp and squeeze_rate is not None:
                f = min(1.0, (k + 1) * dt * squeeze_rate / max(squeeze, 1e-9))
                data.ctrl[:] = first + f * (target - first)
            if lift_from is not None:
                s = (k + 1) / n
                s = s * s * (3.0 - 2.0 * s)              # smoothstep: no jerk at the ends
                data.mocap_pos[palm_id] = palm0 + (lift_from + s * lift_height) * up
            mujoco.mj_step(model, data)

    def touching() -> set:
        parts = set()
        for i in range(data.ncon):
            c = data.contact[i]
            a, b = model.geom_bodyid[c.geom1], model.geom_bodyid[c.geom2]
            if obj_id in (a, b):
                other = b if a == obj_id else a
                if other in part:
                    parts.add(part[other])
        return parts

    # the squeeze: on a table under gravity, the object free to be pushed; floating, held
    # weightless as the real hand closes and then given its weight
    run(settle_time, ramp=True)
    data.ctrl[:] = target
    if table is None:
        model.opt.gravity[:] = g
    run(0.2)                                         # gravity on, before moving
    n_touching = len(touching())
    shift = float(np.linalg.norm(data.xipos[obj_id] - com0))
    tilt = _angle(rot0, data.xmat[obj_id].reshape(3, 3))
    rel0 = data.xipos[obj_id] - data.xpos[palm_body]
    height0 = float(data.xipos[obj_id] @ up)
    run(lift_time, lift_from=0.0)
    run(hold_time)
    rel1 = data.xipos[obj_id] - data.xpos[palm_body]
    slip = float(np.linalg.norm(rel1 - rel0))
    rise = float(data.xipos[obj_id] @ up) - height0
    in_contact = bool(touching())
    held = in_contact and rise >= min_rise * lift_height
    if max_slip is not None:
        held = held and slip < max_slip
    return LiftResult(bool(held), slip, rise, in_contact,
                      n_touching, shift, tilt)


def settle_on_table(pieces, table, mass: float = 0.25, friction: float = 0.3,
                    seconds: float = 1.0) -> np.ndarray:
    """How an object put down on the table comes to rest there, no hand near it.

    A pose trimesh finds stable (:func:`visuotactile.tabletop.stable_pose`, quasi-static, on
    the mesh's hull) can still roll or rock a little on its convex pieces under soft
    contacts; the table-top benchmark lets the object settle before the camera sees it, so
    the scene the hand meets is one at rest and a grasp is not blamed for the object's own
    roll.

    Parameters
    ----------
    pieces : list of trimesh.Trimesh
        Convex pieces of the object, in the plane's frame.
    table : (4,) float
        The table plane ``n . p + d = 0``, ``n`` up.
    mass, friction : float
        The object's mass (kg) and the friction of its contact with the table.
    seconds : float
        Simulated time.

    Returns
    -------
    (4, 4) float
        The rigid motion of the object over that time (its start pose to its end pose, in
        the plane's frame).
    """
    import mujoco

    pieces = list(pieces)
    table = resting_table(pieces, table)
    far = np.eye(4)
    far[:3, 3] = trimesh.util.concatenate(pieces).bounds.mean(axis=0) + 2.0 * table[:3]
    model = hand_object_spec(BarrettHand(), pieces, far, HandConfig(), mass=mass,
                             friction=friction, table=table,
                             gravity=gravity_from_plane(table)).compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    obj = model.body("object").id

    def pose() -> np.ndarray:
        T = np.eye(4)
        T[:3, :3] = data.xmat[obj].reshape(3, 3)
        T[:3, 3] = data.xpos[obj]
        return T

    start = pose()
    for _ in range(int(round(seconds / model.opt.timestep))):
        mujoco.mj_step(model, data)
    return pose() @ np.linalg.inv(start)


def rest_on_table(pieces, table, mass: float = 0.25, friction: float = FRICTION,
                  seconds: float = 0.5) -> float:
    """How far an object standing on the table moves in ``seconds`` with no hand near it.

    A stable pose (:func:`visuotactile.tabletop.stable_pose`) should not move at all; this
    checks that the table and the object's convex pieces make a scene that starts at rest.

    Returns
    -------
    float
        Displacement of the object's centre of mass, metres.
    """
    pieces = list(pieces)
    hull = trimesh.util.concatenate(pieces).convex_hull
    com = hull.center_mass if hull.volume > 1e-12 else hull.bounds.mean(axis=0)
    T = settle_on_table(pieces, table, mass=mass, friction=friction, seconds=seconds)
    return float(np.linalg.norm(T[:3, :3] @ com + T[:3, 3] - com))

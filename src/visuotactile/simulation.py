"""One simulated view of a known object: depth, touch and ground truth on the view's grid.

This is the one place where a view is simulated, for the dataset builder
(:mod:`visuotactile.dataset.build`), the completion benchmark
(:mod:`visuotactile.experiments.evaluate`) and the grasp benchmark
(:mod:`visuotactile.grasping.evaluate`), so that what a network is trained on and what it is
judged on are made the same way.  The steps are those of Varley et al. 2017 and
Watkins-Valls et al. 2019 (``docs/architecture.md``, sections 1 to 3):

1. the object is posed in front of the camera (:func:`visuotactile.sensing.camera.object_pose`)
   at the working distance, and its depth is ray cast, optionally with Kinect noise;
2. the depth cloud places the camera-aligned 40^3 grid (:class:`visuotactile.grid.VoxelGrid`);
3. the posed mesh is voxelised solid on that grid (the truth);
4. the view is kept only if its depth fills at least 100 voxels of which 80 % lie inside the
   truth (the paper's filter);
5. the object is touched, by one of the touch models of :data:`TOUCH_MODELS`.

Touch models
------------
``"algorithm1"``
    The paper's Algorithm 1 on the truth grid (:mod:`visuotactile.sensing.touch`): random
    columns probed from behind, contacts at voxel centres.  Ideal, but a hand cannot do it.
``"hand"``
    Guarded moves of the simulated Barrett hand behind the object
    (:mod:`visuotactile.sensing.guarded_touch`), as in the paper's live experiments: a
    random number of moves, each with a random roll, spread and offset; the contacts are
    then displaced by a Gaussian contact-localisation error (a real hand knows where its
    links are only to a few millimetres).
``"mixed"``
    Either of the two, drawn per view.

A new touch model is one function ``(context) -> (points, moves)`` added to
:data:`TOUCH_MODELS`.
"""
from __future__ import annotations

import time
from dataclasses import asdict, dataclass, field, replace
from typing import Callable, Optional

import numpy as np

from .errors import InputError
from .grid import VoxelGrid
from .plane import check_plane, plane_in_frame
from .sensing.camera import Camera, object_pose, render_depth
from .sensing.noise import KinectNoise
from .sensing.observation import Observation
from .voxelize import WindingNumbers, solid_occupancy

__all__ = ["SensingConfig", "SimulatedView", "ObjectScene", "simulate_view", "simulate_views",
           "TOUCH_MODELS", "NOISE_MODELS", "MIN_DEPTH_VOXELS", "grid_touches",
           "points_in_grid",
           "MIN_INSIDE_FRACTION", "PROTOCOLS", "protocol_sensing", "parse_range", "with_moves"]

#: the paper's view filter: at least this many depth voxels ...
MIN_DEPTH_VOXELS = 100
#: ... of which at least this fraction lie inside the truth
MIN_INSIDE_FRACTION = 0.8
#: depth noise models: none, the Kinect model of :mod:`visuotactile.sensing.noise`, or
#: either of the two drawn per view
NOISE_MODELS = ("none", "kinect", "mixed")


@dataclass(frozen=True)
class SensingConfig:
    """How a view is sensed: depth noise, working distance and the touch model.

    Parameters
    ----------
    noise : {"none", "kinect", "mixed"}
        Depth noise; ``"mixed"`` draws Kinect noise for half of the views.
    touch_model : {"algorithm1", "hand", "mixed"}
        See the module docstring; ``"mixed"`` draws ``"hand"`` for half of the views.
    touches : int
        Algorithm 1's probed columns per view (40 in the paper).
    moves : (int, int)
        Least and most guarded moves per view of the hand model (drawn uniformly).
    contact_error : float
        Standard deviation, per axis, of the hand's contact-localisation error, metres.
    distance : (float, float)
        Camera-to-object distance range, metres (the paper's 1 m: ``(1.0, 1.0)``).
    """

    noise: str = "none"
    touch_model: str = "algorithm1"
    touches: int = 40
    moves: tuple = (6, 6)
    contact_error: float = 0.0
    distance: tuple = (1.0, 1.0)

    def __post_init__(self):
        object.__setattr__(self, "moves", tuple(int(m) for m in self.moves))
        object.__setattr__(self, "distance", tuple(float(d) for d in self.distance))
        check_sensing(self)

    def to_dict(self) -> dict:
        d = asdict(self)
        d["moves"], d["distance"] = list(self.moves), list(self.distance)
        return d


def check_sensing(s: SensingConfig) -> None:
    """Raise :class:`InputError` unless every field of ``s`` is a valid value."""
    if s.noise not in NOISE_MODELS:
        raise InputError(f"noise must be one of {', '.join(NOISE_MODELS)}; got {s.noise!r}")
    if s.touch_model not in TOUCH_MODELS:
        raise InputError(f"touch model must be one of {', '.join(TOUCH_MODELS)}; "
                         f"got {s.touch_model!r}")
    if s.touches < 0:
        raise InputError(f"the number of Algorithm 1 touches must be >= 0; got {s.touches}")
    if len(s.moves) != 2 or not 0 <= s.moves[0] <= s.moves[1]:
        raise InputError(f"guarded moves must be a range MIN:MAX with 0 <= MIN <= MAX; "
                         f"got {s.moves}")
    if not (np.isfinite(s.contact_error) and s.contact_error >= 0):
        raise InputError(f"the contact error must be >= 0 metres; got {s.contact_error}")
    lo, hi = s.distance if len(s.distance) == 2 else (np.nan, np.nan)
    if not (np.isfinite(lo) and np.isfinite(hi) and 0.3 <= lo <= hi <= 5.0):
        raise InputError(f"camera distance must be a range MIN:MAX of metres with "
                         f"0.3 <= MIN <= MAX <= 5; got {s.distance}")


def parse_range(text: str, kind: type = float, name: str = "range") -> tuple:
    """``"A:B"`` (or a single ``"A"``) as a ``(A, B)`` tuple of ``kind``.

    Examples
    --------
    >>> parse_range("0.5:1.5")
    (0.5, 1.5)
    >>> parse_range("6", int)
    (6, 6)
    """
    parts = str(text).split(":")
    try:
        values = [kind(p) for p in parts]
    except ValueError:
        values = []
    if len(values) not in (1, 2):
        raise InputError(f"{name} must be a number or MIN:MAX; got {text!r}")
    return (values[0], values[-1])


@dataclass
class SimulatedView:
    """One simulated view of a known object, and its ground truth on the view's grid."""

    name: str
    view: int
    observation: Observation
    grid: VoxelGrid
    truth: np.ndarray            # (40, 40, 40) bool
    truth_mesh: object           # trimesh.Trimesh in the camera frame
    depth_occupancy: np.ndarray  # (40, 40, 40) bool
    touch_moves: np.ndarray = field(default_factory=lambda: np.zeros(0, np.int64))
    touch_model: str = "algorithm1"
    noise: str = "none"
    table: Optional[np.ndarray] = None   # (4,) plane the object stands on, camera frame


def points_in_grid(grid: VoxelGrid, points) -> np.ndarray:
    """The points (N, 3) that lie inside the grid (a completion cannot voxelise the others)."""
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    if len(points) == 0:
        return points
    _, inside = grid.points_to_indices(points, return_mask=True)
    return points[inside]


def grid_touches(view: SimulatedView):
    """The view's contacts that lie inside its grid, or None if there are none.

    What a completion can take: a guarded move may also touch the object where the grid,
    set by the depth cloud's extent, does not reach, and :func:`visuotactile.completion.
    complete` refuses touches that all lie off the grid (for a user's data that is a frame
    mistake; for a simulated view it is only a touch the grid cannot hold).
    """
    points = points_in_grid(view.grid, view.observation.tactile)
    return points if len(points) else None


def with_moves(view: SimulatedView, k: int) -> SimulatedView:
    """The view with only the contacts of its first ``k`` guarded moves (or probes).

    The touch curve of the benchmarks uses it: moves are drawn in order, so the first ``k``
    of a view simulated with more moves are the moves of a view simulated with ``k``.
    """
    keep = view.touch_moves < int(k)
    obs = view.observation
    sub = Observation(depth=obs.depth, tactile=obs.tactile[keep],
                      object_to_camera=obs.object_to_camera, meta={**obs.meta, "moves": int(k)},
                      sweeps=obs.sweeps[:int(k)])
    return replace(view, observation=sub, touch_moves=view.touch_moves[keep])


class ObjectScene:
    """An object to simulate views of, with what is worth building once per object.

    Parameters
    ----------
    name : str
    mesh : trimesh.Trimesh
        The object, centred, in its own frame.
    camera : Camera
    """

    def __init__(self, name: str, mesh, camera: Camera = Camera()):
        self.name, self.mesh, self.camera = name, mesh, camera
        self._collider = None
        self._winding = None

    @property
    def winding(self) -> WindingNumbers:
        """The object's winding numbers at any pose (the truth's inside test), built on first use."""
        if self._winding is None:
            self._winding = WindingNumbers(self.mesh)
        return self._winding

    @property
    def collider(self):
        """The hand's collider of the object in its own frame, built on first use."""
        if self._collider is None:
            from .hand.collision import ObjectCollider
            self._collider = ObjectCollider(self.mesh)
        return self._collider


@dataclass
class TouchContext:
    """What a touch model may use: the true object (posed), its grid and truth, a seed."""

    scene: ObjectScene
    pose: np.ndarray
    grid: VoxelGrid
    truth: np.ndarray
    sensing: SensingConfig
    seed: object
    n_moves: Optional[int] = None
    table: Optional[np.ndarray] = None


def _algorithm1(ctx: TouchContext):
    from .sensing.touch import algorithm1

    points = algorithm1(ctx.truth, ctx.grid, n=ctx.sensing.touches, seed=ctx.seed)
    return points, np.arange(len(points), dtype=np.int64), ()


def _hand(ctx: TouchContext):
    from .sensing.guarded_touch import guarded_moves

    rng = np.random.default_rng(ctx.seed)
    lo, hi = ctx.sensing.moves
    n = int(rng.integers(lo, hi + 1)) if ctx.n_moves is None else int(ctx.n_moves)
    R, t = ctx.pose[:3, :3], ctx.pose[:3, 3]
    # The collider is built once, in the object's frame: only the camera moves (and the
    # table, which is brought into that frame too).
    camera_in_object = -R.T @ t
    table = None if ctx.table is None else plane_in_frame(ctx.table, ctx.pose)
    points, moves, sweeps = guarded_moves(ctx.scene.mesh, camera_in_object, n_moves=n, seed=rng,
                                          collider=ctx.scene.collider, table=table,
                                          return_sweeps=True)
    points = points @ R.T + t
    if ctx.sensing.contact_error > 0 and len(points):
        points = points + rng.normal(0.0, ctx.sensing.contact_error, size=points.shape)
    # the hand's own poses carry no contact-localisation error: a robot knows its joints
    sweeps = tuple(None if s is None else s.transformed(ctx.pose) for s in sweeps)
    return points, moves, sweeps


#: touch model name -> function of a :class:`TouchContext` giving ``(points, moves, sweeps)``
#: (sweeps: what each guarded move swept, camera frame; empty for probes); ``"mixed"`` is
#: resolved per view by :func:`simulate_view`
TOUCH_MODELS: dict[str, Optional[Callable]] = {"algorithm1": _algorithm1, "hand": _hand,
                                               "mixed": None}


class _Clock:
    # adds the seconds since the last lap to a timing dict's entries (or does nothing)
    def __init__(self, timing):
        self.timing, self.t = timing, time.perf_counter()

    def lap(self, stage: str) -> None:
        now = time.perf_counter()
        if self.timing is not None:
            self.timing[stage] = self.timing.get(stage, 0.0) + now - self.t
        self.t = now


def _posed(mesh, pose):
    import trimesh

    return trimesh.Trimesh(mesh.vertices @ pose[:3, :3].T + pose[:3, 3], mesh.faces,
                           process=False)


def simulate_view(scene: ObjectScene, rpy, sensing: SensingConfig = SensingConfig(),
                  render_seed=0, touch_seed=0, choice_seed=None, view: int = -1,
                  n_moves: Optional[int] = None, min_depth_points: int = 2,
                  min_depth_voxels: int = MIN_DEPTH_VOXELS,
                  min_inside_fraction: float = MIN_INSIDE_FRACTION,
                  timing: Optional[dict] = None,
                  pose: Optional[np.ndarray] = None,
                  table=None) -> Optional[SimulatedView]:
    """Render, voxelise, filter and touch one view of an object.

    Parameters
    ----------
    scene : ObjectScene
        The object.
    rpy : (3,) float
        Its orientation (roll, pitch, yaw), radians.
    sensing : SensingConfig
        Noise, distance range and touch model.
    render_seed, touch_seed : int or SeedSequence
        Seeds of the depth noise and of the touch model's draws.
    choice_seed : int or sequence, optional
        Seed of the per-view draws of a range or a ``"mixed"`` model (working distance,
        noise, touch model); needed only when the configuration has such a draw.
    view : int
        Index recorded with the view (e.g. into the paper's 726 orientations).
    n_moves : int, optional
        Guarded moves of the hand model, instead of a draw from ``sensing.moves``.
    min_depth_points, min_depth_voxels, min_inside_fraction
        The filter (module docstring).
    timing : dict, optional
        Seconds spent are added to its ``render``, ``voxelize`` and ``touch`` entries.
    pose : (4, 4) float, optional
        The object-to-camera transform, instead of ``rpy`` at the working distance (e.g. an
        object standing on a table seen by a camera looking down at it,
        :mod:`visuotactile.tabletop`); ``rpy`` is then only recorded.
    table : (4,) float, optional
        The plane of the table the object stands on, in the camera frame
        (:mod:`visuotactile.plane`): the hand's guarded moves stay above it and stop on it
        (:mod:`visuotactile.sensing.guarded_touch`).  Algorithm 1 ignores it.

    Returns
    -------
    SimulatedView or None
        None when the view does not pass the filter.
    """
    camera = scene.camera
    table = None if table is None else check_plane(table)
    choice = None
    if choice_seed is not None:
        choice = np.random.default_rng(choice_seed)
    lo, hi = sensing.distance
    noise_name, touch_name = sensing.noise, sensing.touch_model
    if lo != hi or "mixed" in (noise_name, touch_name):
        if choice is None:
            raise InputError("a distance range or a mixed model needs a choice_seed")
        distance = float(choice.uniform(lo, hi)) if lo != hi else lo
        if noise_name == "mixed":
            noise_name = "kinect" if choice.random() < 0.5 else "none"
        if touch_name == "mixed":
            touch_name = "hand" if choice.random() < 0.5 else "algorithm1"
    else:
        distance = lo
    if distance != camera.distance:
        camera = replace(camera, distance=distance)
    clock = _Clock(timing)
    pose = object_pose(rpy, camera) if pose is None else np.asarray(pose, dtype=np.float64)
    noise = KinectNoise() if noise_name == "kinect" else None
    depth = render_depth(scene.mesh, camera, noise=noise, seed=render_seed, pose=pose)
    clock.lap("render")
    if len(depth) < max(2, min_depth_points):
        return None
    try:
        grid = VoxelGrid.from_points(depth)
    except InputError:
        return None
    occ = grid.voxelize(depth)
    if occ.sum() < min_depth_voxels:
        clock.lap("voxelize")
        return None
    posed = _posed(scene.mesh, pose)
    truth = solid_occupancy(posed, grid, winding=lambda q: scene.winding(q, pose))
    clock.lap("voxelize")
    if (occ & truth).sum() < min_inside_fraction * occ.sum():
        return None
    ctx = TouchContext(scene, pose, grid, truth, sensing, touch_seed, n_moves, table)
    points, moves, sweeps = TOUCH_MODELS[touch_name](ctx)
    clock.lap("touch")
    obs = Observation(depth=depth, tactile=np.asarray(points, dtype=np.float64).reshape(-1, 3),
                      object_to_camera=pose,
                      meta={"mesh": scene.name, "view": int(view),
                            "rpy": np.asarray(rpy, dtype=float).tolist(),
                            "distance": distance, "noise": noise_name, "touch": touch_name,
                            "table": table is not None},
                      sweeps=sweeps)
    return SimulatedView(scene.name, int(view), obs, grid, truth, posed, occ,
                         np.asarray(moves, dtype=np.int64), touch_name, noise_name, table)


#: the evaluation protocols: (depth noise, touch model) of each
PROTOCOLS = {"clean": ("none", "algorithm1"), "noisy": ("kinect", "algorithm1"),
             "hand": ("none", "hand"), "live": ("kinect", "hand")}


def protocol_sensing(protocol: Optional[str] = None, noise: str = "none",
                     touch: str = "algorithm1", n_touches: int = 40, moves: int = 6,
                     contact_error: float = 0.003) -> SensingConfig:
    """The :class:`SensingConfig` of an evaluation protocol, or of a noise and touch model.

    Parameters
    ----------
    protocol : {"clean", "noisy", "hand", "live"}, optional
        ``live`` is the paper's *Holdout (Live)* setting: Kinect noise and guarded moves of
        the hand; it overrides ``noise`` and ``touch`` when given.
    noise : {"none", "kinect"}
    touch : {"algorithm1", "hand"}
    n_touches : int
        Algorithm 1's probes.
    moves : int
        Guarded moves per view of the hand.
    contact_error : float
        The hand's contact-localisation error, metres.
    """
    if protocol is not None:
        if protocol not in PROTOCOLS:
            raise InputError(f"unknown protocol {protocol!r}; expected one of "
                             f"{', '.join(PROTOCOLS)}")
        noise, touch = PROTOCOLS[protocol]
    if noise not in ("none", "kinect"):
        raise InputError(f"noise must be 'none' or 'kinect'; got {noise!r}")
    if touch not in ("algorithm1", "hand"):
        raise InputError(f"touch must be 'algorithm1' or 'hand'; got {touch!r}")
    return SensingConfig(noise=noise, touch_model=touch, touches=n_touches,
                         moves=(moves, moves), contact_error=contact_error)


def simulate_views(name, mesh, n_views: int, seed=0, sensing: SensingConfig = SensingConfig(),
                   max_tries: int = 60, scene: Optional[ObjectScene] = None) -> list:
    """Simulated views of one mesh that pass the paper's filter, for the benchmarks.

    Orientations are drawn from the paper's 726 in a seeded order and kept until
    ``n_views`` pass the filter; every draw of a view depends only on ``seed`` and the
    orientation's index, so the same view comes out whatever the touch model.

    Parameters
    ----------
    name : str
    mesh : trimesh.Trimesh
        The object, centred, in its own frame.
    n_views : int
    seed : int or sequence of int
    sensing : SensingConfig
    max_tries : int
        Orientations tried at most.
    scene : ObjectScene, optional
        The object's scene, if already built (it keeps the hand's collider).

    Returns
    -------
    list of SimulatedView
    """
    from .sensing.camera import view_orientations

    key = [int(s) for s in np.atleast_1d(np.asarray(seed, dtype=np.int64))]
    scene = scene if scene is not None else ObjectScene(name, mesh)
    rng = np.random.default_rng(key + [0xE7A1])
    orientations = view_orientations()
    order = rng.permutation(len(orientations))[:max_tries]
    views = []
    for vi in order:
        if len(views) == n_views:
            break
        vi = int(vi)
        v = simulate_view(scene, orientations[vi], sensing, render_seed=key + [vi, 0],
                          touch_seed=key + [vi, 1], choice_seed=key + [vi, 2], view=vi,
                          min_depth_points=10)
        if v is not None:
            views.append(v)
    return views

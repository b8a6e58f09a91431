"""One interface for every completion method: :func:`complete` and :class:`Completion`.

A method is a function ``method(depth, tactile, grid, stopwatch, *, options...) -> Completion``
registered under a name with :func:`register`. It receives clouds already checked by
:func:`complete` (finite, in the camera's optical frame, metres, touches inside the grid) and
the :class:`~visuotactile.grid.VoxelGrid` of the depth cloud, and returns its mesh in that
camera frame; :func:`complete` maps the mesh back to the input's frame and adds the total
time. Adding a method means adding one module that registers itself and naming it in
:data:`visuotactile.completion.METHOD_MODULES`.
"""
from __future__ import annotations

import inspect
import time
from contextlib import contextmanager
from dataclasses import dataclass, field
from typing import Callable, Optional

import numpy as np
import trimesh

from ..errors import InputError
from ..grid import VoxelGrid

__all__ = ["Completion", "Stopwatch", "register", "METHODS", "complete", "check_inputs",
           "check_method", "observe", "Observation", "rigid_transform", "MIN_DEPTH_POINTS",
           "MAX_EXTENT"]

#: fewest finite depth points a completion is attempted from
MIN_DEPTH_POINTS = 10
#: largest extent (metres) a depth cloud of one object may have; more means millimetres
MAX_EXTENT = 2.0
#: depth points a completion uses at most: a denser cloud is subsampled (seeded, with a
#: warning) once its grid is placed; 250,000 points are some 25 per occupied voxel
MAX_DEPTH_POINTS = 250_000
#: a gap this wide (metres) splitting the depth cloud along an axis suggests two objects
OBJECT_GAP = 0.10

#: registry: method name -> function (filled by :func:`register`)
METHODS: dict[str, Callable[..., "Completion"]] = {}


@dataclass
class Completion:
    """The result of a completion method.

    Attributes
    ----------
    mesh : trimesh.Trimesh
        The completed shape in the frame of the input clouds, metres.
    method : str
        Name of the method that made it.
    grid : VoxelGrid or None
        The 40^3 grid of the depth cloud (camera frame) the method worked on.
    occupancy : (40, 40, 40) bool or None
        The method's solid occupancy on ``grid`` (for the CNNs the network's output
        thresholded at 0.5), for the paper's 40^3 Jaccard.
    probabilities : (40, 40, 40) float32 or None
        The network's occupancy probabilities (CNN methods only).
    uncertainty : (40, 40, 40) float32 or None
        How unsure the network is of each voxel: the binary entropy of ``probabilities``, in
        bits (0: certain, 1: a coin toss); CNN methods only.
    mirror_spread : (40, 40, 40) float32 or None
        With ``symmetric=True``: the standard deviation of the probabilities over the grid's
        eight mirror images, where the answer depends on how the network looks at the view.
    timings : dict
        Seconds per stage, including ``"total"``.
    warnings : list of str
        What was dropped or repaired on the way (non-finite rows, touches outside the grid).
    """

    mesh: trimesh.Trimesh
    method: str
    grid: Optional[VoxelGrid] = None
    occupancy: Optional[np.ndarray] = None
    probabilities: Optional[np.ndarray] = None
    uncertainty: Optional[np.ndarray] = None
    mirror_spread: Optional[np.ndarray] = None
    timings: dict = field(default_factory=dict)
    warnings: list = field(default_factory=list)


class Stopwatch:
    """Wall time per named stage, accumulated into a dict (``perf_counter`` based).

    Examples
    --------
    >>> sw = Stopwatch()
    >>> with sw("voxelize"):
    ...     pass
    >>> list(sw.timings)
    ['voxelize']
    """

    def __init__(self):
        self.timings: dict = {}

    @contextmanager
    def __call__(self, stage: str):
        t0 = time.perf_counter()
        try:
            yield
        finally:
            self.add(stage, time.perf_counter() - t0)

    def add(self, stage: str, seconds: float) -> None:
        """Count ``seconds`` to ``stage``: work timed once and shared, e.g. one forward pass
        of a batch of views, each of which waited for all of it."""
        self.timings[stage] = self.timings.get(stage, 0.0) + float(seconds)


def register(name: str):
    """Decorator: register a completion method under ``name``.

    Parameters
    ----------
    name : str
        The name :func:`complete` and the command line select it by (e.g. ``"gpis"``).
    """
    def deco(func):
        if name in METHODS and METHODS[name] is not func:
            raise ValueError(f"completion method {name!r} is registered twice")
        METHODS[name] = func
        return func
    return deco


def _finite_cloud(points, name: str, warnings: list) -> np.ndarray:
    try:
        pts = np.asarray(points, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise InputError(f"{name} cloud must be an (N, 3) array of numbers: {exc}") from None
    if pts.size == 0:
        return np.zeros((0, 3))
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise InputError(f"{name} cloud must be an (N, 3) array of x, y, z; got shape {pts.shape}")
    finite = np.all(np.isfinite(pts), axis=1)
    if not finite.all():
        warnings.append(f"dropped {int((~finite).sum())} of {len(pts)} {name} points "
                        "that are not finite")
    return pts[finite]


def _largest_gap(points: np.ndarray, min_share: float = 0.05):
    """``(axis, width)`` of an empty slab wider than :data:`OBJECT_GAP` that splits the cloud
    into two groups of at least ``min_share`` of its points each, or None."""
    n = len(points)
    lo, hi = int(np.ceil(min_share * n)), int(np.floor((1 - min_share) * n))
    if hi <= lo:
        return None
    for axis in range(3):
        x = np.sort(points[:, axis])
        gaps = np.diff(x[lo - 1:hi])
        if len(gaps) and gaps.max() > OBJECT_GAP:
            return axis, float(gaps.max())
    return None


def check_inputs(depth_points, tactile_points=None):
    """Validate the clouds of a completion and place the grid.

    Parameters
    ----------
    depth_points : (N, 3) float
        Depth cloud, camera optical frame, metres.
    tactile_points : (K, 3) float or None
        Tactile contacts in the same frame.

    Returns
    -------
    depth : (N', 3) float
        The finite depth points.
    tactile : (K', 3) float
        The finite touches inside the grid (possibly none).
    grid : VoxelGrid
        The grid of the depth cloud.
    warnings : list of str

    Raises
    ------
    InputError
        Fewer than :data:`MIN_DEPTH_POINTS` finite depth points, a cloud wider than
        :data:`MAX_EXTENT` (millimetres saved as metres), points at or behind the camera,
        or touches that all fall outside the grid.
    """
    warnings: list = []
    depth = _finite_cloud(depth_points, "depth", warnings)
    if len(depth) < MIN_DEPTH_POINTS:
        raise InputError(f"depth cloud has {len(depth)} finite points; "
                         f"need at least {MIN_DEPTH_POINTS}")
    extent = float(np.ptp(depth, axis=0).max())
    if extent > MAX_EXTENT:
        raise InputError(f"depth cloud spans {extent:.3g} m; expected one object in metres "
                         f"(under {MAX_EXTENT:g} m) -- was the cloud saved in millimetres?")
    behind = int(np.count_nonzero(depth[:, 2] <= 0))
    if behind:
        raise InputError(f"{behind} depth points lie at or behind the camera (z <= 0); the cloud "
                         "must be in the camera's optical frame (+z away from the camera), "
                         "or pass camera_pose")
    grid = VoxelGrid.from_points(depth)
    if len(depth) > MAX_DEPTH_POINTS:
        warnings.append(f"used {MAX_DEPTH_POINTS:,} of the {len(depth):,} depth points "
                        "(a random subset, to bound time and memory)")
        rng = np.random.default_rng(0)
        depth = depth[np.sort(rng.choice(len(depth), MAX_DEPTH_POINTS, replace=False))]
    gap = _largest_gap(depth)
    if gap is not None:
        warnings.append(f"the depth cloud falls apart into two groups {gap[1]:.2f} m apart "
                        f"along {'xyz'[gap[0]]}: it looks like more than one object; the "
                        "completion treats it as one")

    tactile = np.zeros((0, 3))
    if tactile_points is not None:
        tactile = _finite_cloud(tactile_points, "tactile", warnings)
        if len(tactile):
            _, ins = grid.points_to_indices(tactile, return_mask=True)
            if not ins.any():
                lo, hi = grid.bounds
                raise InputError(
                    f"all {len(tactile)} tactile points lie outside the depth cloud's grid "
                    f"({np.round(lo, 3).tolist()} to {np.round(hi, 3).tolist()} m); touches "
                    "must be in the depth cloud's frame and units (metres)")
            if not ins.all():
                warnings.append(f"dropped {int((~ins).sum())} of {len(tactile)} tactile points "
                                "outside the grid")
            tactile = tactile[ins]
    return depth, tactile, grid, warnings


def check_method(method: str, options: dict) -> None:
    """Refuse an unknown method, unknown option names, and option values of the wrong kind.

    Parameters
    ----------
    method : str
        A name in :data:`METHODS`.
    options : dict
        The keyword options for the method (as given to :func:`complete`).

    Raises
    ------
    InputError
        Saying which name or value is wrong and what the method takes.
    """
    if method not in METHODS:
        raise InputError(f"unknown completion method {method!r}; expected one of "
                         f"{', '.join(sorted(METHODS))}")
    _check_options(method, options)


def _check_options(method: str, options: dict) -> None:
    """Unknown option names, and values of the wrong kind, are a user error, not a TypeError
    deep inside a method (nor ``symmetric="no"`` read as true)."""
    params = inspect.signature(METHODS[method]).parameters
    known = [p.name for p in params.values() if p.kind is p.KEYWORD_ONLY]
    unknown = sorted(set(options) - set(known))
    if unknown:
        raise InputError(f"method {method!r} has no option {', '.join(map(repr, unknown))}; "
                         f"its options are {', '.join(known) or 'none'}")
    for name, value in options.items():
        kind = str(params[name].annotation)
        number = isinstance(value, (int, float, np.integer, np.floating)) \
            and not isinstance(value, (bool, np.bool_))
        if kind == "bool" and not isinstance(value, (bool, np.bool_)):
            raise InputError(f"option {name} of method {method!r} must be True or False; "
                             f"got {value!r}")
        if kind in ("int", "float") and not number:
            raise InputError(f"option {name} of method {method!r} must be a number; "
                             f"got {value!r}")
        if kind == "str" and not isinstance(value, str):
            raise InputError(f"option {name} of method {method!r} must be a string; "
                             f"got {value!r}")


def rigid_transform(camera_pose) -> np.ndarray:
    """``camera_pose`` as a checked rigid 4x4 transform (InputError otherwise)."""
    try:
        pose = np.asarray(camera_pose, dtype=np.float64)
    except (TypeError, ValueError):
        raise InputError("camera_pose must be a 4x4 array of numbers") from None
    if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
        raise InputError(f"camera_pose must be a finite 4x4 transform; got shape {pose.shape}")
    R = pose[:3, :3]
    if not (np.allclose(pose[3], [0, 0, 0, 1], atol=1e-6)
            and np.allclose(R @ R.T, np.eye(3), atol=1e-4) and np.linalg.det(R) > 0):
        raise InputError("camera_pose must be a rigid transform (a rotation and a translation, "
                         "last row 0 0 0 1), camera to the clouds' frame")
    return pose


def _transform(points: np.ndarray, T: np.ndarray) -> np.ndarray:
    return points @ T[:3, :3].T + T[:3, 3]


@dataclass
class Observation:
    """One view's clouds as every method receives them: checked, in the camera frame, on a grid.

    Made by :func:`observe`; :meth:`finish` turns a method's result into what
    :func:`complete` returns. Several observations can be completed together (one forward
    pass of a network for a batch of views, :class:`visuotactile.completion.completer.Completer`)
    and each finished on its own.

    Attributes
    ----------
    depth, tactile : (N, 3), (K, 3) float
        The clouds of :func:`check_inputs`, camera frame.
    grid : VoxelGrid
    warnings : list of str
        What :func:`check_inputs` dropped or noticed.
    stopwatch : Stopwatch
        The view's stage times so far (``"validate"``).
    pose : (4, 4) float or None
        The camera pose the clouds came in, to move the mesh back by.
    t0 : float
        ``time.perf_counter()`` when the view's completion began.
    """

    depth: np.ndarray
    tactile: np.ndarray
    grid: VoxelGrid
    warnings: list
    stopwatch: Stopwatch
    pose: Optional[np.ndarray] = None
    t0: float = 0.0

    def finish(self, result: Completion, method: str) -> Completion:
        """``result`` of ``method`` in the input's frame, with this view's warnings and times."""
        if self.pose is not None:
            result.mesh.apply_transform(self.pose)
        result.method = method
        result.warnings = self.warnings + list(result.warnings)
        result.timings = dict(self.stopwatch.timings)
        result.timings["total"] = time.perf_counter() - self.t0
        return result


def observe(depth_points, tactile_points=None, camera_pose=None, t0=None) -> Observation:
    """Check a view's clouds, move them into the camera frame and place the grid.

    Parameters
    ----------
    depth_points, tactile_points, camera_pose
        As for :func:`complete`.
    t0 : float, optional
        ``time.perf_counter()`` at which the completion's total time starts (default now).

    Returns
    -------
    Observation

    Raises
    ------
    InputError
        Bad clouds (see :func:`check_inputs`) or a ``camera_pose`` that is not rigid.
    """
    t0 = time.perf_counter() if t0 is None else t0
    pose = None
    if camera_pose is not None:
        pose = rigid_transform(camera_pose)
        inv = np.linalg.inv(pose)
        # the shapes are checked before the move: a (3, N) array must not be reshaped
        # into nonsense
        depth_points = _transform(_finite_cloud(depth_points, "depth", []), inv)
        if tactile_points is not None:
            tactile_points = _transform(_finite_cloud(tactile_points, "tactile", []), inv)
    sw = Stopwatch()
    with sw("validate"):
        depth, tactile, grid, warnings = check_inputs(depth_points, tactile_points)
    return Observation(depth, tactile, grid, warnings, sw, pose, t0)


def complete(depth_points, tactile_points=None, method: str = "cnn", camera_pose=None,
             sweeps=None, **options) -> Completion:
    """Complete an object's shape from a depth view and optional tactile contacts.

    Parameters
    ----------
    depth_points : (N, 3) float
        The observed (partial) cloud of one object, metres, in the camera's optical frame
        (+z away from the camera, +x right, +y down) unless ``camera_pose`` is given.
        Non-finite rows are dropped (with a warning).
    tactile_points : (K, 3) float, optional
        Contact points in the same frame; those outside the depth cloud's grid are dropped.
    method : str
        A registered method: ``"cnn"`` (depth + touch network, the paper's), ``"depth-cnn"``,
        ``"partial"``, ``"convex-hull"``, ``"gpis"``; see :data:`METHODS`.
    camera_pose : (4, 4) float, optional
        Pose of the camera in the frame of the clouds (camera-to-input transform). The
        clouds are moved into the camera frame for the method and the mesh moved back.
    sweeps : sequence of HandSweep, optional
        What the guarded moves that made the touches swept, in the clouds' frame
        (:mod:`visuotactile.sensing.free_space`): the ``cnn``'s surface is carved where the
        hand went before it touched. Other methods do not use them (a warning says so).
    **options
        Passed to the method (e.g. ``model=`` and ``surface=`` for the CNNs, ``n=`` for GPIS).

    Returns
    -------
    Completion
        ``mesh`` in the input's frame; ``timings["total"]`` is the wall time of this call.

    Raises
    ------
    InputError
        Unknown method or bad clouds (see :func:`check_inputs`).
    """
    t0 = time.perf_counter()
    check_method(method, options)
    obs = observe(depth_points, tactile_points, camera_pose, t0=t0)
    if sweeps is not None and len(sweeps):
        options = _with_sweeps(method, options, sweeps, obs)
    result = METHODS[method](obs.depth, obs.tactile, obs.grid, obs.stopwatch, **options)
    return obs.finish(result, method)


#: the methods whose surface the hand's sweeps carve (the network that takes touches)
SWEEP_METHODS = ("cnn",)


def _with_sweeps(method: str, options: dict, sweeps, obs) -> dict:
    # the sweeps, checked and in the camera frame, among the carved surface's options
    from ..sensing.free_space import HandSweep

    bad = [type(s).__name__ for s in sweeps if not isinstance(s, HandSweep)]
    if bad:
        raise InputError(f"sweeps must be HandSweep objects (visuotactile.sensing.free_space); "
                         f"got {bad[0]}")
    if method not in SWEEP_METHODS:
        obs.warnings.append(f"{method} does not use the hand's sweeps; only "
                            f"{', '.join(SWEEP_METHODS)} does")
        return options
    if obs.pose is not None:
        inv = np.linalg.inv(obs.pose)
        sweeps = [s.transformed(inv) for s in sweeps]
    surface = {**(options.get("surface_options") or {}), "free_space": list(sweeps)}
    return {**options, "surface_options": surface}

"""Grasps for a user's data: ranked Barrett-hand grasps on a completion of their cloud.

Watkins-Valls et al. 2019 complete the object a robot sees and feels, plan grasps on the
completed mesh with GraspIt! and execute the best one.  This module is that last step for a
user: the planner of :mod:`visuotactile.grasping.planner` run on a
:class:`~visuotactile.completion.Completion`, each grasp reported in the user's frame with the
network's confidence in the surface it touches, and ``visuotactile grasp plan`` (the
completion read from the user's files, the grasps written as JSON).  The grasps are ranked by
:mod:`visuotactile.grasping.ranking` (``--ranking``); with ``--table auto`` the cloud is a
table-top scene: its support plane is fitted by the RANSAC of
:func:`visuotactile.segmentation.segment_scene`, the object standing on it is completed, and
grasps whose hand would enter the table are dropped (:mod:`visuotactile.grasping.table`).

>>> import trimesh
>>> from visuotactile.completion import complete
>>> from visuotactile.sensing.camera import render_depth
>>> box = trimesh.creation.box((0.06, 0.08, 0.1))
>>> box = box.apply_transform(trimesh.transformations.euler_matrix(0.5, 0.6, 0.2))
>>> box = box.apply_translation([0.0, 0.0, 0.8])       # three faces seen from the camera
>>> grasps = plan_grasps_for(complete(render_depth(box), method="convex-hull"), n=2,
...                          directions=1)
>>> [g.rank for g in grasps], grasps[0].confidence is None
([0, 1], True)
"""
from __future__ import annotations

import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np
import trimesh
from scipy.ndimage import map_coordinates

from .. import io
from ..completion.base import rigid_transform
from ..errors import InputError
from ..hand.kinematics import JOINT_NAMES
from .planner import Grasp, plan_grasps
from .ranking import default_ranking, parse_ranking

__all__ = ["PlannedGrasp", "plan_grasps_for", "contact_confidence", "run_cli",
           "N_GRASPS", "N_DIRECTIONS", "TABLE_MODES"]

#: ranked grasps reported by default
N_GRASPS = 10
#: approach directions sampled by default (times 4 spreads and 2 rolls), as ``grasp evaluate``
N_DIRECTIONS = 24
#: ``--table``: fit the support plane of the cloud and keep the hand above it, or no table
TABLE_MODES = ("auto", "none")


@dataclass(frozen=True)
class PlannedGrasp:
    """One ranked grasp in the user's frame.

    Parameters
    ----------
    rank : int
        0 for the best (by the ranking; with ``energy``, the lowest GraspIt! energy).
    pose : (4, 4) float
        Palm pose; its +z column is the approach direction.
    joints : (7,) float
        Joint values in radians, ordered like ``visuotactile.hand.JOINT_NAMES``.
    epsilon, volume : float
        Wrench-space quality on the completion (epsilon -1 without force closure).
    energy : float
        GraspIt!'s ``-(30 volume + 100 epsilon)``; lower is better.
    confidence : float or None
        Mean network probability at the contacts (:func:`contact_confidence`);
        None for methods without a network.
    contacts : (n, 3) float
        Contact points on the completion, in the pose's frame.
    score : float
        The ranking key (higher is better, :func:`visuotactile.grasping.ranking.rank_grasps`).
    contact_trust : float or None
        The weakest contact's confidence (observed or network-certain surface), where the
        ranking used the ``confidence`` lever.
    robust_epsilon : float or None
        Mean epsilon under +-5 mm / +-5 degree palm errors, where the ranking measured it.
    preshape : (7,) float or None
        The joint values the hand approaches with before it closes (a table-top pre-shape,
        :mod:`visuotactile.grasping.planner`); None: the open hand at the grasp's spread.
    lift_check : float or None
        The lowest friction at which the grasp lifted the completion in the ``lift``
        lever's simulation (``inf``: at none it was lifted at), where the lever lifted it.
    slide : bool
        The palm follows the fingertips down to the table while the fingers close
        (:func:`visuotactile.hand.motion.slide_grasp`): the robot approaches with the
        pre-shape until the tips rest on the table, then lowers the hand compliantly as it
        closes; ``pose`` is where the palm ends.  False: the palm holds still at ``pose``.
    """

    rank: int
    pose: np.ndarray
    joints: np.ndarray
    epsilon: float
    volume: float
    energy: float
    confidence: Optional[float]
    contacts: np.ndarray
    score: float = float("nan")
    contact_trust: Optional[float] = None
    robust_epsilon: Optional[float] = None
    preshape: Optional[np.ndarray] = None
    lift_check: Optional[float] = None
    slide: bool = False

    @property
    def approach(self) -> np.ndarray:
        """Unit approach direction (the palm's +z)."""
        return self.pose[:3, 2].copy()

    def to_dict(self) -> dict:
        """The grasp as JSON-ready numbers (radians and metres)."""
        return {"rank": self.rank, "pose": self.pose.tolist(),
                "joints": {n: float(v) for n, v in zip(JOINT_NAMES, self.joints)},
                "preshape": None if self.preshape is None else {
                    n: float(v) for n, v in zip(JOINT_NAMES, self.preshape)},
                "approach": self.approach.tolist(),
                "closing": "slide" if self.slide else "palm_fixed",
                "quality": {"epsilon": float(self.epsilon), "volume": float(self.volume),
                            "energy": float(self.energy),
                            "force_closure": bool(self.epsilon > 0)},
                "confidence": None if self.confidence is None else float(self.confidence),
                "ranking": {"score": float(self.score),
                            "contact_trust": _maybe(self.contact_trust),
                            "robust_epsilon": _maybe(self.robust_epsilon),
                            # whether the lift lever lifted it on the completion, and
                            # the lowest friction it held at (null: at none tried)
                            "lift_checked": self.lift_check is not None,
                            "lift_friction": (None if self.lift_check is None
                                              or not np.isfinite(self.lift_check)
                                              else float(self.lift_check))},
                "contacts": self.contacts.tolist()}


def _maybe(v) -> Optional[float]:
    return None if v is None else float(v)


def contact_confidence(completion, points) -> Optional[float]:
    """How sure the network is of the surface a grasp touches.

    The network's occupancy probability at each contact, read by trilinear interpolation
    between voxel centres (clamped at the grid's border), averaged over the contacts.  The
    default surface is not the raw probabilities' 0.5 level set (it is eroded by half a
    voxel and bounded by what the depth view proves, :mod:`visuotactile.completion.surface`),
    so the value is not a constant one half: it is high on surface the network is sure of
    and lower where it guessed (about 0.76 to 0.86 for the best grasps on a box the ``cnn``
    saw three faces of).

    Parameters
    ----------
    completion : visuotactile.completion.Completion
        Its ``grid`` and ``probabilities`` (camera frame).
    points : (n, 3) float
        Contacts on the completion's mesh, camera frame.

    Returns
    -------
    float or None
        The mean probability over the contacts; None without network probabilities, or
        without contacts.
    """
    probs = completion.probabilities
    grid = completion.grid
    if probs is None or grid is None or len(points) == 0:
        return None
    # continuous voxel coordinates with voxel centres at integers
    coords = (np.asarray(points, np.float64) - grid.origin) / grid.voxel_size - 0.5
    values = map_coordinates(np.asarray(probs, np.float64), coords.T, order=1, mode="nearest")
    return float(np.clip(values, 0.0, 1.0).mean())


def plan_grasps_for(completion, n: int = N_GRASPS, directions: int = N_DIRECTIONS,
                    camera_pose=None, ranking=None, observed=None, table=None,
                    seed=0) -> list:
    """Plan ranked grasps on a completion and report them in the user's frame.

    Parameters
    ----------
    completion : visuotactile.completion.Completion
        A completion in the camera frame (:func:`visuotactile.completion.complete` without
        ``camera_pose``).
    n : int
        How many of the best-ranked grasps to return.
    directions : int
        Approach directions sampled on the sphere (each with 4 spreads and 2 rolls,
        :func:`visuotactile.grasping.plan_grasps`).
    camera_pose : (4, 4) float, optional
        Camera-to-world transform: the grasps are planned in the camera frame and their
        poses, approaches and contacts moved by it.
    ranking : str, optional
        A ranking of :mod:`visuotactile.grasping.ranking` (default :func:`~visuotactile.grasping.ranking.default_ranking`).
    observed : (m, 3) float, optional
        The depth cloud and touches (camera frame), trusted by the ``confidence`` lever.
    table : (4,) float, optional
        The support plane in the camera frame (``n . p + d = 0``, ``n`` towards the object):
        grasps whose hand would enter it are dropped.
    seed : int
        Seed of the ``robust`` lever's pose perturbations.

    Returns
    -------
    list of PlannedGrasp
        At most ``n``, best first (by the ranking; force-closure grasps first); empty if
        no approach touched the completion (or every one that did entered the table).

    Raises
    ------
    InputError
        ``n`` or ``directions`` below 1, an empty completion, a non-rigid ``camera_pose``,
        or an unknown ranking.
    """
    if int(n) < 1:
        raise InputError(f"need at least 1 grasp; got {n}")
    if int(directions) < 1:
        raise InputError(f"need at least 1 approach direction; got {directions}")
    parse_ranking(ranking)
    pose = None if camera_pose is None else rigid_transform(camera_pose)
    mesh = completion.mesh
    if mesh is None or len(mesh.faces) == 0:
        raise InputError(f"the {completion.method} completion is empty; nothing to plan on")
    grasps: list[Grasp] = plan_grasps(completion, n_directions=int(directions),
                                      ranking=ranking, observed=observed, table=table,
                                      seed=seed)[:int(n)]
    out = []
    for rank, g in enumerate(grasps):
        confidence = contact_confidence(completion, g.contacts.points)
        palm, contacts = g.pose, g.contacts.points
        if pose is not None:
            palm = pose @ palm
            contacts = trimesh.transform_points(contacts, pose) if len(contacts) else contacts
        out.append(PlannedGrasp(rank, np.array(palm, dtype=np.float64), g.config.to_array(),
                                g.epsilon, g.volume, g.energy, confidence,
                                np.array(contacts, dtype=np.float64).reshape(-1, 3),
                                g.score, g.confidence, g.robust_epsilon,
                                None if g.preshape is None else g.preshape.to_array(),
                                g.lift_check, g.slide is not None))
    return out


def _plane_to_world(plane: np.ndarray, pose: np.ndarray) -> np.ndarray:
    """A plane ``n . p + d = 0`` of the camera frame in the world frame of ``pose``."""
    n = pose[:3, :3] @ plane[:3]
    return np.r_[n, plane[3] - n @ pose[:3, 3]]


def run_cli(args) -> int:
    """Run ``visuotactile grasp plan`` (flags: see :mod:`visuotactile.cli`).

    Returns
    -------
    int
        0 on success; 1 if the completion is empty or no approach touched it (nothing is
        written).
    """
    from ..completion import complete

    out = Path(args.out)
    if out.suffix.lower() != ".json":
        raise InputError(f"--out {out}: expected a .json file name")
    mesh_out = None if args.mesh is None else Path(args.mesh)
    if mesh_out is not None and mesh_out.suffix.lower() not in io.MESH_FORMATS:
        raise InputError(f"--mesh {mesh_out}: unknown mesh extension {mesh_out.suffix!r}; "
                         f"expected one of {', '.join(io.MESH_FORMATS)}")
    if args.grasps < 1:
        raise InputError(f"--grasps takes a count of at least 1; got {args.grasps}")
    if args.directions < 1:
        raise InputError(f"--directions takes a count of at least 1; got {args.directions}")
    ranking = getattr(args, "ranking", None)
    parse_ranking(ranking)
    table_mode = getattr(args, "table", None) or "none"
    if table_mode not in TABLE_MODES:
        raise InputError(f"--table takes one of {', '.join(TABLE_MODES)}; got {table_mode!r}")
    io.check_outputs({"--out": out, "--mesh": mesh_out},
                     {"--depth": args.depth, "--tactile": args.tactile,
                      "--camera-pose": args.camera_pose})
    pose = None
    if args.camera_pose is not None:
        from ..tabletop import read_camera_pose
        pose = read_camera_pose(args.camera_pose)
    depth = io.read_cloud(args.depth)
    tactile = None if args.tactile is None else io.read_cloud(args.tactile)
    options, plane = {}, None
    if table_mode == "auto":
        # the scene's table and the object on it, as 'complete --scene' finds them
        from ..completion.command import NETWORK_METHODS, scene_surface_options
        from ..segmentation import segment_scene
        seg = segment_scene(depth)
        for warning in seg.warnings:
            print(f"visuotactile grasp plan: warning: {warning}", file=sys.stderr)
        depth, plane = seg.object_points, seg.plane
        if args.method in NETWORK_METHODS:
            options["surface_options"] = scene_surface_options(seg)
    result = complete(depth, tactile, method=args.method, **options)
    for warning in result.warnings:
        print(f"visuotactile grasp plan: warning: {warning}", file=sys.stderr)
    if len(result.mesh.faces) == 0:
        print(f"visuotactile grasp plan: error: the {args.method} completion is empty; "
              "nothing written", file=sys.stderr)
        return 1
    t0 = time.perf_counter()
    observed = depth if tactile is None else np.vstack([depth, tactile])
    grasps = plan_grasps_for(result, n=args.grasps, directions=args.directions,
                             camera_pose=pose, ranking=ranking, observed=observed, table=plane)
    plan_s = time.perf_counter() - t0
    if not grasps:
        print(f"visuotactile grasp plan: error: no approach touched the {args.method} "
              "completion" + ("" if plane is None else " clear of the table")
              + "; nothing written", file=sys.stderr)
        return 1
    mesh = result.mesh.copy()
    if pose is not None:
        mesh.apply_transform(pose)
    data = {"method": args.method,
            "frame": "camera" if pose is None else "world",
            "inputs": {"depth": str(args.depth),
                       "tactile": None if args.tactile is None else str(args.tactile),
                       "camera_pose": None if args.camera_pose is None else str(args.camera_pose),
                       "camera_pose_matrix": None if pose is None else pose.tolist()},
            "mesh": None if mesh_out is None else str(mesh_out),
            "joint_names": list(JOINT_NAMES),
            "units": {"pose": "metres", "joints": "radians"},
            "n_directions": int(args.directions),
            "ranking": ranking if ranking is not None else default_ranking(),
            "table": None if plane is None else
            {"plane": (plane if pose is None else _plane_to_world(plane, pose)).tolist(),
             "object_points": int(len(depth))},
            "timings_s": {"completion": float(result.timings["total"]), "plan": plan_s},
            "warnings": list(result.warnings),
            "grasps": [g.to_dict() for g in grasps]}
    # the mesh first, then the grasps that refer to it, each atomically
    if mesh_out is not None:
        io.write_mesh(mesh_out, mesh)
    io.write_json_atomic(out, data)
    best = grasps[0]
    print(f"wrote {out} ({len(grasps)} grasps, {args.method}, best epsilon "
          f"{best.epsilon:.3f}, {1e3 * (result.timings['total'] + plan_s):.0f} ms)")
    return 0

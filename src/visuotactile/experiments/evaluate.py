"""The paper's completion comparison: Tables I (Jaccard), II (Hausdorff) and V (time).

Watkins-Valls et al. 2019, Section VI: every method completes the same simulated views
(a depth cloud plus Algorithm 1 touches, or guarded-move touches of a simulated hand), and
each completion is scored against the true mesh: the 40^3 Jaccard of the occupancy, the
Jaccard of both meshes voxelised on one 80^3 grid, the Meshlab-style mean symmetric
Hausdorff distance, and the wall time from clouds to mesh.  ``visuotactile evaluate`` runs
this over any folder of meshes; ``visuotactile demo`` over built-in procedural objects.
"""
from __future__ import annotations

import json
import statistics
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Optional

import numpy as np

from ..errors import InputError
from ..grid import VoxelGrid
from ..sensing.observation import Observation

__all__ = ["SimulatedView", "simulate_views", "score_completion", "evaluate_objects",
           "summarize", "markdown_table", "write_json", "write_text", "parse_methods",
           "run_cli", "ALL_METHODS"]

ALL_METHODS = ("cnn", "depth-cnn", "partial", "convex-hull", "gpis")
METRICS = ("jaccard_40", "jaccard_80", "hausdorff_mm", "chamfer_mm")


@dataclass
class SimulatedView:
    """One simulated view of a known object, and its ground truth on the view's grid."""

    name: str
    view: int
    observation: Observation
    grid: VoxelGrid
    truth: np.ndarray            # (40, 40, 40) bool
    truth_mesh: object           # trimesh.Trimesh in the camera frame


def simulate_views(name, mesh, n_views: int, seed=0, noise: str = "none",
                   touch: str = "algorithm1", n_touches: int = 40, max_tries: int = 60):
    """Simulated views of one mesh that pass the paper's filter.

    Orientations are drawn from the paper's 726 in a seeded order and kept until
    ``n_views`` pass the dataset filter (>= 100 depth voxels, >= 80 % inside the truth).

    Parameters
    ----------
    name : str
    mesh : trimesh.Trimesh
        The object, centred, in its own frame.
    n_views : int
    seed : int
    noise : {"none", "kinect"}
    touch : {"algorithm1", "hand"}
        Algorithm 1 on the truth grid, or guarded moves of the simulated Barrett hand.
    n_touches : int
        Algorithm 1's probe count.

    Returns
    -------
    list of SimulatedView
    """
    import trimesh

    from ..dataset.build import MIN_DEPTH_VOXELS, MIN_INSIDE_FRACTION
    from ..sensing.camera import Camera, object_pose, render_depth, view_orientations
    from ..sensing.noise import KinectNoise
    from ..sensing.touch import algorithm1
    from ..voxelize import solid_occupancy

    if noise not in ("none", "kinect"):
        raise InputError(f"noise must be 'none' or 'kinect'; got {noise!r}")
    if touch not in ("algorithm1", "hand"):
        raise InputError(f"touch must be 'algorithm1' or 'hand'; got {touch!r}")
    camera = Camera()
    rng = np.random.default_rng([seed, 0xE7A1])
    orientations = view_orientations()
    order = rng.permutation(len(orientations))[:max_tries]
    views = []
    for k, vi in enumerate(order):
        if len(views) == n_views:
            break
        pose = object_pose(orientations[vi], camera)
        depth = render_depth(mesh, camera, pose=pose, seed=int(rng.integers(2**31)),
                             noise=KinectNoise() if noise == "kinect" else None)
        if len(depth) < 10:
            continue
        grid = VoxelGrid.from_points(depth)
        posed = trimesh.Trimesh(mesh.vertices @ pose[:3, :3].T + pose[:3, 3], mesh.faces,
                                process=False)
        truth = solid_occupancy(posed, grid)
        occ = grid.voxelize(depth)
        if occ.sum() < MIN_DEPTH_VOXELS or (occ & truth).sum() < MIN_INSIDE_FRACTION * occ.sum():
            continue
        if touch == "hand":
            from ..sensing.guarded_touch import guarded_touch
            tactile = guarded_touch(posed, seed=int(rng.integers(2**31)))
        else:
            tactile = algorithm1(truth, grid, n=n_touches, seed=int(rng.integers(2**31)))
        obs = Observation(depth=depth, tactile=tactile, object_to_camera=pose,
                          meta={"mesh": name, "view": int(vi), "rpy": orientations[vi].tolist()})
        views.append(SimulatedView(name, int(vi), obs, grid, truth, posed))
    return views


def score_completion(completion, view: SimulatedView, seed=0) -> dict:
    """The paper's measures of one completion against its view's truth.

    Returns
    -------
    dict
        ``jaccard_40`` (the method's 40^3 occupancy, or its mesh voxelised on the view's
        grid, against the 40^3 truth), ``jaccard_80`` (both meshes on one 80^3 grid),
        ``hausdorff_mm`` (mean symmetric, Meshlab-style), ``hausdorff_max_mm``,
        ``chamfer_mm``, ``time_s``.
    """
    from ..metrics import hausdorff, jaccard, mesh_jaccard
    from ..voxelize import solid_occupancy

    mesh = completion.mesh
    empty = mesh is None or len(mesh.faces) == 0
    occ = completion.occupancy
    if occ is None:
        occ = (np.zeros(view.grid.shape, bool) if empty
               else solid_occupancy(mesh, view.grid))
    row = {"jaccard_40": float(jaccard(occ, view.truth)), "time_s": completion.timings["total"]}
    if empty:
        row.update(jaccard_80=0.0, hausdorff_mm=float("nan"), hausdorff_max_mm=float("nan"),
                   chamfer_mm=float("nan"))
        return row
    d = hausdorff(mesh, view.truth_mesh, seed=seed)
    row.update(jaccard_80=float(mesh_jaccard(mesh, view.truth_mesh)),
               hausdorff_mm=1000 * d.mean, hausdorff_max_mm=1000 * d.max,
               chamfer_mm=1000 * (d.a_to_b + d.b_to_a) / 2)
    return row


def _split_of(name: str, split_lookup: dict) -> str:
    return split_lookup.get(name, "unseen_mesh")


def evaluate_objects(objects, views: int = 3, seed: int = 0, methods=ALL_METHODS,
                     noise: str = "none", touch: str = "algorithm1", split_lookup=None,
                     progress: Optional[bool] = None, keep_completions: bool = False,
                     method_options: Optional[dict] = None, done=None, on_case=None) -> dict:
    """Complete simulated views of objects with every method and score them.

    Parameters
    ----------
    objects : iterable of (name, trimesh.Trimesh)
        Centred meshes in their own frames.
    views : int
        Views per object.
    seed : int
    methods : sequence of str
    noise, touch : str
        See :func:`simulate_views`.
    split_lookup : dict, optional
        Mesh name -> split label (e.g. the shipped model's ``train_mesh`` and
        ``holdout_mesh``); others are labelled ``unseen_mesh``.
    progress : bool, optional
        Progress bar (default: when stderr is a terminal).
    keep_completions : bool
        Also return the views and completions (for figures and writing meshes).
    method_options : dict, optional
        Method name -> keyword options for :func:`visuotactile.completion.complete`.
    done : dict, optional
        ``(mesh, view, method) -> case`` already computed (an interrupted run's, see
        :mod:`.resume`); they are reused, not recomputed (nor kept for the figures).
    on_case : callable, optional
        Called with the list of cases after every view, e.g. to save them for resuming.

    Returns
    -------
    dict
        ``config``, ``methods`` (per-method summary), ``cases`` (one row per view and
        method) and, if ``keep_completions``, ``views`` and ``completions``.
    """
    from tqdm import tqdm

    from ..completion import METHODS, complete

    methods = list(methods)
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise InputError(f"unknown method(s) {', '.join(unknown)}; expected some of "
                         f"{', '.join(sorted(METHODS))}")
    split_lookup = split_lookup or {}
    method_options = method_options or {}
    done = dict(done or {})
    objects = list(objects)
    if progress is None:
        progress = sys.stderr.isatty()
    cases, kept_views, kept = [], [], {}
    bar = tqdm(total=len(objects), unit="mesh", disable=not progress, desc="evaluate")
    for oi, (name, mesh) in enumerate(objects):
        for view in simulate_views(name, mesh, views, seed=[seed, oi], noise=noise, touch=touch):
            if keep_completions:
                kept_views.append(view)
            obs = view.observation
            for method in methods:
                key = (name, view.view, method)
                if key in done:
                    cases.append(done[key])
                    continue
                touches = None if method == "depth-cnn" else obs.tactile
                c = complete(obs.depth, touches, method=method, **method_options.get(method, {}))
                row = {"mesh": name, "view": view.view, "method": method,
                       "split": _split_of(name, split_lookup)}
                row.update(score_completion(c, view, seed=seed))
                cases.append(row)
                if keep_completions:
                    kept[key] = c
            if on_case is not None:
                on_case(cases)
        bar.update(1)
    bar.close()
    result = {"config": {"views": views, "seed": seed, "methods": methods, "noise": noise,
                         "touch": touch, "n_objects": len(objects)},
              "methods": summarize(cases, methods), "cases": cases}
    splits = sorted({c["split"] for c in cases})
    result["by_split"] = {s: summarize([c for c in cases if c["split"] == s], methods)
                          for s in splits}
    if keep_completions:
        result["views"], result["completions"] = kept_views, kept
    return result


def _mean(values):
    v = [x for x in values if x is not None and np.isfinite(x)]
    return float(np.mean(v)) if v else float("nan")


def summarize(cases, methods) -> dict:
    """Per-method means of the measures, and the median time."""
    out = {}
    for m in methods:
        rows = [c for c in cases if c["method"] == m]
        if not rows:
            continue
        entry = {"n": len(rows)}
        for k in METRICS:
            entry[k] = _mean(c[k] for c in rows)
        entry["hausdorff_max_mm"] = _mean(c.get("hausdorff_max_mm") for c in rows)
        entry["time_s_median"] = float(statistics.median(c["time_s"] for c in rows))
        out[m] = entry
    return out


def markdown_table(summary: dict, title: str = "") -> str:
    """The Tables I, II and V (time) of a summary, as Markdown."""
    lines = [f"### {title}", ""] if title else []
    lines += ["| method | n | Jaccard 40^3 | Jaccard 80^3 (Table I) | Hausdorff mm (Table II) | "
              "Chamfer mm | time s (Table V) |", "|---|---|---|---|---|---|---|"]
    for m, e in summary.items():
        lines.append(f"| {m} | {e['n']} | {e['jaccard_40']:.3f} | {e['jaccard_80']:.3f} | "
                     f"{e['hausdorff_mm']:.1f} | {e['chamfer_mm']:.1f} | {e['time_s_median']:.3f} |")
    return "\n".join(lines) + "\n"


def _json_ready(result: dict) -> dict:
    return {k: v for k, v in result.items() if k not in ("views", "completions")}


def write_json(path, result: dict) -> Path:
    """Write a results dict as JSON atomically (temporary name, then rename)."""
    from ..io import atomic_write

    with atomic_write(path, "w") as f:
        json.dump(_json_ready(result), f, indent=1, allow_nan=True)
    return Path(path)


def write_text(path, text: str) -> Path:
    """Write text atomically."""
    from ..io import atomic_write

    with atomic_write(path, "w") as f:
        f.write(text)
    return Path(path)


def model_split_lookup() -> dict:
    """Mesh name -> split of the shipped ``cnn`` model's training data, where it records one."""
    try:
        from ..models.checkpoint import load_checkpoint, shipped_weights
        meta = load_checkpoint(shipped_weights("cnn")).get("meta", {})
    except Exception:  # no shipped model, or one without a record: everything is unseen
        return {}
    lookup = {}
    for split, names in meta.get("mesh_splits", {}).items():
        for n in names:
            lookup[n] = split
    return lookup


def report(result: dict, out_json, figures: bool = True, title: str = "") -> dict:
    """Write the JSON, the Markdown tables and the figures of an evaluation beside each other."""
    from .figures import completion_grid, jaccard_bars

    out_json = Path(out_json)
    write_json(out_json, result)
    md = markdown_table(result["methods"], title or "all views")
    for split, summary in result.get("by_split", {}).items():
        if len(result.get("by_split", {})) > 1:
            md += "\n" + markdown_table(summary, split)
    paths = {"json": out_json, "markdown": write_text(out_json.with_suffix(".md"), md)}
    if figures and result["cases"]:
        paths["bars"] = jaccard_bars(result, out_json.with_name(out_json.stem + "_jaccard.png"))
        if "views" in result:
            paths["grid"] = completion_grid(result, out_json.with_name(out_json.stem + "_completions.png"))
    return {"markdown": md, "paths": paths}


def parse_methods(text: str) -> list:
    """The method names of a ``--methods a,b,c`` option."""
    methods = [m.strip() for m in text.split(",") if m.strip()]
    if not methods:
        raise InputError("--methods is empty; expected a comma-separated list such as cnn,gpis")
    return methods


def run_cli(args) -> int:
    """``visuotactile evaluate``."""
    from ..objects.folder import load_mesh_folder
    from .resume import CaseLog, load_done

    methods = parse_methods(args.methods)
    if args.views < 1:
        raise InputError(f"--views must be at least 1; got {args.views}")
    objects = load_mesh_folder(args.meshes, skip_invalid=True)
    # resume: cases of an interrupted run with the same configuration are reused
    config = {"views": args.views, "seed": args.seed, "methods": methods, "noise": args.noise,
              "touch": args.touch, "meshes": str(args.meshes)}
    save = CaseLog(args.out, config)
    t0 = time.perf_counter()
    result = evaluate_objects(objects, views=args.views, seed=args.seed, methods=methods,
                              noise=args.noise, touch=args.touch,
                              split_lookup=model_split_lookup(), keep_completions=True,
                              done=load_done(args.out, config), on_case=save)
    result["config"]["meshes"] = str(args.meshes)
    result["config"]["wall_s"] = time.perf_counter() - t0
    r = report(result, args.out)
    save.finish()
    print(r["markdown"])
    print("wrote " + ", ".join(str(p) for p in r["paths"].values()))
    return 0

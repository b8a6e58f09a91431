"""The paper's grasp comparison: Tables III, IV (simulated execution) and V (lift).

Watkins-Valls et al. 2019, Section VI-C and VI-D: grasps are planned on each method's
completion of a view, executed on the ground-truth mesh put in the completion's place, and
scored by the distance between planned and realised palm and fingertip positions (Table
III), the mean error over the hand's 7 joints (Table IV), and, on the real robot, lift
success, joint error and completion time (Table V).  Here the lift is the MuJoCo test of
:mod:`visuotactile.grasping.lift`.  ``visuotactile grasp evaluate`` runs this over a folder of
meshes and writes a JSON file and a Markdown table beside it.
"""
from __future__ import annotations

import statistics
import sys
import time
from pathlib import Path
from typing import Optional

import numpy as np
import trimesh

from ..engine import check_engine, map_tasks
from ..errors import InputError
from ..hand.collision import ObjectCollider
from .execution import execute_grasp
from .planner import plan_grasps
from .quality import object_frame

__all__ = ["evaluate_grasps", "grasp_case", "summarize_grasps", "grasp_markdown", "run_cli",
           "ALL_METHODS"]

ALL_METHODS = ("cnn", "depth-cnn", "partial", "convex-hull", "gpis")
#: grasps executed per completion, best first
N_EXECUTE = 5
#: approach directions sampled per completion (times 4 spreads and 2 rolls)
N_DIRECTIONS = 24


def _joints_deg(config) -> list:
    return [round(float(v), 3) for v in np.rad2deg(config.to_array())]


def grasp_case(completion_mesh, truth: ObjectCollider, n_execute: int = N_EXECUTE,
               n_directions: int = N_DIRECTIONS, pieces=None, lift_options=None) -> dict:
    """Plan on one completion, execute the best grasps on the truth, lift the best one.

    Parameters
    ----------
    completion_mesh : trimesh.Trimesh or None
        The completion, in the truth's frame (None or empty: nothing to plan on).
    truth : ObjectCollider
        The true object.
    n_execute : int
        How many of the best-ranked grasps to execute.
    n_directions : int
        Approach directions sampled by the planner.
    pieces : list of trimesh.Trimesh, optional
        Convex pieces of the truth for the lift test; no lift test if omitted.
    lift_options : dict, optional
        Keyword options for :func:`visuotactile.grasping.lift.lift_test`.

    Returns
    -------
    dict
        ``n_grasps`` (executed), mean ``pose_error_mm`` and ``joint_error_deg`` over them,
        ``epsilon_planned`` and ``epsilon`` (on the truth, 0 for no force closure),
        ``joint_error_best_deg`` and ``lift_success`` of the best grasp, ``plan_time_s``
        (planning and execution) and ``grasps`` (one entry per executed grasp).
    """
    row = {"n_grasps": 0, "pose_error_mm": float("nan"), "joint_error_deg": float("nan"),
           "joint_error_best_deg": float("nan"), "epsilon_planned": float("nan"),
           "epsilon": float("nan"), "lift_success": None if pieces is None else False,
           "lift_slip_mm": float("nan"), "plan_time_s": 0.0, "grasps": []}
    if completion_mesh is None or len(completion_mesh.faces) == 0:
        return row
    t0 = time.perf_counter()
    grasps = plan_grasps(completion_mesh, n_directions=n_directions)[:n_execute]
    center, radius = object_frame(truth.mesh)
    executions = [execute_grasp(g, truth, center=center, radius=radius) for g in grasps]
    row["plan_time_s"] = time.perf_counter() - t0
    if not executions:
        return row
    for rank, e in enumerate(executions):
        row["grasps"].append({
            "rank": rank, "energy": e.planned.energy,
            "epsilon_planned": e.planned.epsilon, "volume_planned": e.planned.volume,
            "epsilon": e.quality.epsilon, "volume": e.quality.volume,
            "pose_error_mm": e.pose_error_mm, "joint_error_deg": e.joint_error_deg,
            "touched": e.touched, "approach": [round(float(v), 6) for v in e.planned.approach],
            "planned_joints_deg": _joints_deg(e.planned.config),
            "realised_joints_deg": _joints_deg(e.config)})
    # a grasp without force closure resists no disturbance: count it as epsilon 0
    row.update(n_grasps=len(executions),
               pose_error_mm=float(np.mean([e.pose_error_mm for e in executions])),
               joint_error_deg=float(np.mean([e.joint_error_deg for e in executions])),
               joint_error_best_deg=executions[0].joint_error_deg,
               epsilon_planned=float(np.mean([max(e.planned.epsilon, 0.0) for e in executions])),
               epsilon=float(np.mean([max(e.quality.epsilon, 0.0) for e in executions])))
    if pieces is not None:
        from .lift import lift_test

        best = executions[0]
        result = lift_test(pieces, best.pose, best.config, **(lift_options or {}))
        row["lift_success"] = result.success
        row["lift_slip_mm"] = 1000.0 * result.slip
    return row


def _mean(values) -> float:
    v = [x for x in values if x is not None and np.isfinite(x)]
    return float(np.mean(v)) if v else float("nan")


def summarize_grasps(cases, methods) -> dict:
    """Per-method figures of the paper's Tables III, IV and V.

    Pose and joint errors and epsilon are means over every executed grasp; lift success and
    the best grasp's joint error are over cases (one lift per view and method); time is the
    median completion time.
    """
    out = {}
    for m in methods:
        rows = [c for c in cases if c["method"] == m]
        if not rows:
            continue
        grasps = [g for c in rows for g in c["grasps"]]
        lifts = [c["lift_success"] for c in rows if c["lift_success"] is not None]
        out[m] = {
            "n_cases": len(rows),
            "n_grasps": len(grasps),
            "pose_error_mm": _mean(g["pose_error_mm"] for g in grasps),
            "joint_error_deg": _mean(g["joint_error_deg"] for g in grasps),
            "joint_error_best_deg": _mean(c["joint_error_best_deg"] for c in rows),
            "lift_success": float(np.mean(lifts)) if lifts else None,
            "epsilon_mean": _mean(max(g["epsilon"], 0.0) for g in grasps),
            "epsilon_planned_mean": _mean(max(g["epsilon_planned"], 0.0) for g in grasps),
            "time_s_median": float(statistics.median(c["time_s"] for c in rows)),
        }
    return out


def _fmt(v, spec: str) -> str:
    return "-" if v is None or not np.isfinite(v) else format(v, spec)


def grasp_markdown(summary: dict, title: str = "") -> str:
    """The summary as a Markdown table (the paper's Tables III, IV and V)."""
    lines = [f"### {title}", ""] if title else []
    lines += ["| method | grasps | pose error mm (Table III) | joint error deg (Table IV) | "
              "lift success (Table V) | best-grasp joint error deg (Table V) | epsilon | "
              "completion time s (Table V) |",
              "|---|---|---|---|---|---|---|---|"]
    for m, e in summary.items():
        lift = "-" if e["lift_success"] is None else f"{100 * e['lift_success']:.1f} %"
        lines.append(f"| {m} | {e['n_grasps']} | {_fmt(e['pose_error_mm'], '.1f')} | "
                     f"{_fmt(e['joint_error_deg'], '.2f')} | {lift} | "
                     f"{_fmt(e['joint_error_best_deg'], '.2f')} | "
                     f"{_fmt(e['epsilon_mean'], '.3f')} | "
                     f"{_fmt(e['time_s_median'], '.3f')} |")
    return "\n".join(lines) + "\n"


def _posed(pieces, T: np.ndarray) -> list:
    return [trimesh.Trimesh(p.vertices @ T[:3, :3].T + T[:3, 3], p.faces, process=False)
            for p in pieces]


def evaluate_grasps(objects, views: int = 2, seed: int = 0, methods=ALL_METHODS,
                    n_execute: int = N_EXECUTE, n_directions: int = N_DIRECTIONS,
                    lift: bool = True, cache_dir=None, split_lookup=None,
                    progress: Optional[bool] = None, done=None, on_case=None,
                    protocol: str = "clean", moves: int = 6,
                    contact_error: float = 0.003, engine: str = "local",
                    workers: Optional[int] = None, address: Optional[str] = None) -> dict:
    """Plan on every method's completion of simulated views and execute on the truth.

    Parameters
    ----------
    objects : iterable of (name, trimesh.Trimesh)
        Centred meshes in their own frames.
    views : int
        Views per object (drawn as in ``visuotactile evaluate``).
    seed : int
    methods : sequence of str
        Completion methods (see :mod:`visuotactile.completion`).
    n_execute, n_directions : int
        See :func:`grasp_case`.
    lift : bool
        Run the MuJoCo lift test on each case's best grasp (needs ``mujoco`` and
        ``coacd``).
    cache_dir : path, optional
        Where convex decompositions are cached (see
        :func:`visuotactile.grasping.lift.convex_pieces`).
    split_lookup : dict, optional
        Mesh name -> split label of the completion model's training data.
    progress : bool, optional
        Progress bar (default: when stderr is a terminal).
    done : dict, optional
        ``(mesh, view, method) -> case`` already computed (a resumed run); reused as is.
    on_case : callable, optional
        Called with the list of cases after each view (after each object where the
        objects run in other processes), e.g. to save progress.
    protocol : {"clean", "noisy", "hand", "live"}
        How the views are sensed (:data:`visuotactile.simulation.PROTOCOLS`); ``live`` is
        Table V's live column: Kinect noise and guarded-move touches.
    moves : int
        Guarded moves per view with the hand protocols.
    contact_error : float
        The hand's contact-localisation error, metres.
    engine, workers, address
        Where the objects run, one task each (:func:`visuotactile.engine.map_tasks`; default
        here, one after another); the cases are the same on every engine.

    Returns
    -------
    dict
        ``config``, ``methods`` (per-method summary) and ``cases`` (one row per view and
        method).
    """
    from tqdm import tqdm

    from ..completion import METHODS
    from ..simulation import protocol_sensing

    methods = list(methods)
    unknown = [m for m in methods if m not in METHODS]
    if unknown:
        raise InputError(f"unknown method(s) {', '.join(unknown)}; expected some of "
                         f"{', '.join(sorted(METHODS))}")
    if n_execute < 1 or n_directions < 1:
        raise InputError(f"need at least one grasp and one approach direction; got "
                         f"{n_execute} and {n_directions}")
    split_lookup = split_lookup or {}
    done = dict(done or {})
    objects = list(objects)
    sensing = protocol_sensing(protocol, moves=moves, contact_error=contact_error)
    if progress is None:
        progress = sys.stderr.isatty()
    check_engine(engine, workers, address)
    # one task per object; the cases come back in object order whatever engine ran them
    finished, per_object = [], [None] * len(objects)
    in_process = engine == "local" and (workers or 1) <= 1
    tasks = [dict(oi=oi, name=name, mesh=mesh, views=views, seed=seed, sensing=sensing,
                  methods=methods, n_execute=n_execute, n_directions=n_directions,
                  lift=lift, cache_dir=cache_dir,
                  split=split_lookup.get(name, "unseen_mesh"),
                  done={k: c for k, c in done.items() if k[0] == name},
                  # here, the resume file is saved after every view; elsewhere per object
                  on_view=(lambda cs: on_case(finished + cs))
                  if in_process and on_case is not None else None)
             for oi, (name, mesh) in enumerate(objects)]
    bar = tqdm(total=len(objects), unit="mesh", disable=not progress, desc="grasp evaluate")
    # locally one process unless told otherwise; Ray started here takes every CPU by default
    n_workers = workers or (None if engine == "ray" else 1)
    for oi, object_cases in map_tasks(_object_task, tasks, engine, n_workers, address):
        per_object[oi] = object_cases
        finished.extend(object_cases)
        if on_case is not None and not in_process:
            on_case(list(finished))
        bar.update(1)
    cases = [c for r in per_object for c in r]
    bar.close()
    config = {"views": views, "seed": seed, "methods": methods, "n_execute": n_execute,
              "n_directions": n_directions, "lift": lift, "n_objects": len(objects),
              "protocol": protocol}
    if sensing.touch_model == "hand":
        config.update(moves=moves, contact_error=contact_error)
    return {"config": config, "methods": summarize_grasps(cases, methods), "cases": cases}


def _object_task(task: dict) -> list:
    return _grasp_object(**task)


def _grasp_object(oi, name, mesh, views, seed, sensing, methods, n_execute, n_directions,
                  lift, cache_dir, split, done, on_view=None) -> list:
    """The cases of every view and method of one object (a task of :func:`evaluate_grasps`,
    whose arguments these are); ``on_view`` is called with them after each view."""
    from ..completion import complete
    from ..simulation import ObjectScene, simulate_views

    cases = []
    pieces = None
    if lift:
        from .lift import convex_pieces
        pieces = convex_pieces(mesh, cache_dir=cache_dir)
    scene = ObjectScene(name, mesh)
    for view in simulate_views(name, mesh, views, seed=[seed, oi], sensing=sensing,
                               scene=scene):
        keys = [(name, view.view, m, None) for m in methods]
        if all(k in done for k in keys):
            cases.extend(done[k] for k in keys)
            continue
        truth = ObjectCollider(view.truth_mesh)
        posed = None if pieces is None else _posed(pieces, view.observation.object_to_camera)
        obs = view.observation
        for method, key in zip(methods, keys):
            if key in done:
                cases.append(done[key])
                continue
            touches = None if method == "depth-cnn" else obs.tactile
            t0 = time.perf_counter()
            c = complete(obs.depth, touches, method=method)
            elapsed = time.perf_counter() - t0
            row = {"mesh": name, "view": view.view, "method": method, "split": split,
                   "time_s": float(c.timings.get("total", elapsed))}
            row.update(grasp_case(c.mesh, truth, n_execute, n_directions, posed))
            cases.append(row)
        if on_view is not None:
            on_view(cases)
    return cases


def run_cli(args) -> int:
    """``visuotactile grasp evaluate``."""
    from ..completion import parse_methods
    from ..io import check_outputs, write_json_atomic, write_text_atomic
    from ..models.checkpoint import model_split_lookup
    from ..objects.folder import load_mesh_folder
    from ..resume import CaseLog, load_done

    methods = parse_methods(args.methods)
    if args.views < 1:
        raise InputError(f"--views must be at least 1; got {args.views}")
    out = Path(args.out)
    check_outputs({"--out": out, "its table": out.with_suffix(".md"),
                   "its resume file": out.with_name(f".{out.name}.partial")},
                  {"--meshes": args.meshes})
    engine, workers, address = (getattr(args, "engine", "local"), getattr(args, "workers", None),
                                getattr(args, "address", None))
    check_engine(engine, workers, address)
    n_execute = getattr(args, "grasps", N_EXECUTE)
    n_directions = getattr(args, "directions", N_DIRECTIONS)
    lift = not getattr(args, "no_lift", False)
    objects = load_mesh_folder(args.meshes, skip_invalid=True)
    out = Path(args.out)
    protocol = getattr(args, "protocol", None) or "clean"
    moves = int(getattr(args, "moves", None) or 6)
    config = {"views": args.views, "seed": args.seed, "methods": methods, "n_execute": n_execute,
              "n_directions": n_directions, "lift": lift, "meshes": str(args.meshes)}
    if protocol != "clean":   # runs from before protocols existed stay resumable
        config.update(protocol=protocol, moves=moves)
    # resume: cases of an interrupted run with the same configuration are reused
    done = load_done(out, config)
    save = CaseLog(out, config)

    t0 = time.perf_counter()
    result = evaluate_grasps(objects, views=args.views, seed=args.seed, methods=methods,
                             n_execute=n_execute, n_directions=n_directions, lift=lift,
                             split_lookup=model_split_lookup(), done=done, on_case=save,
                             protocol=protocol, moves=moves, engine=engine,
                             workers=workers, address=address)
    if not result["cases"]:
        save.finish()
        raise InputError(f"no view of the {len(objects)} meshes in {args.meshes} passed the "
                         "paper's filter; nothing was written")
    result["config"]["meshes"] = str(args.meshes)
    result["config"]["wall_s"] = time.perf_counter() - t0
    from ..provenance import provenance, stamp
    result["provenance"] = provenance(getattr(args, "command_line", None), methods)
    write_json_atomic(out, result)
    md = grasp_markdown(result["methods"], f"grasping (Tables III, IV, V), {protocol} protocol")
    md += "\n" + stamp(result["provenance"])
    md_path = write_text_atomic(out.with_suffix(".md"), md)
    save.finish()
    print(md)
    print(f"wrote {out}, {md_path}")
    return 0

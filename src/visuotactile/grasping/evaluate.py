"""The paper's grasp comparison: Tables III, IV (simulated execution) and V (lift).

Watkins-Valls et al. 2019, Section VI-C and VI-D: grasps are planned on each method's
completion of a view, executed on the ground-truth mesh put in the completion's place, and
scored by the distance between planned and realised palm and fingertip positions (Table
III), the mean error over the hand's 7 joints (Table IV), and, on the real robot, lift
success, joint error and completion time (Table V).  Here the lift is the MuJoCo test of
:mod:`visuotactile.grasping.lift`.  ``visuotactile grasp evaluate`` runs this over a folder of
meshes and writes a JSON file and a Markdown table beside it.

One lift per view cannot tell methods apart, so the ``K`` best-ranked executed grasps of
each completion are each lifted (``--lifts``); a method's lift success comes with its Wilson
95 % interval, and every method is compared with ``cnn`` on the same trials (view and grasp
rank) by McNemar's exact test (:mod:`visuotactile.grasping.statistics`).

Two set-ups (``--setup``).  ``tabletop`` (the default, issue 19) is how a robot meets an
object: it stands on a table in one of its stable poses (:func:`visuotactile.tabletop.
stable_pose`), a camera 0.5 to 1.2 m away looks down at it at 30 to 45 degrees
(:func:`visuotactile.tabletop.camera_looking_at`), the depth is rendered from the object
alone in the camera frame, the planner knows the table (the true plane: a robot knows its
table from its camera's calibrated pose) and drops grasps whose hand would enter it, the
networks' surfaces are bounded by it as ``grasp plan --table auto`` bounds them (nothing of
the object inside the table), the hand's guarded moves stay above it, the
execution on the truth stops on the table top, and the lift starts with the object standing
on the table under world gravity (:mod:`visuotactile.grasping.lift`).  ``floating`` is the
paper's protocol: the object in one of 726 orientations 1 m in front of a level camera,
no table, gravity along the camera's +y and the squeeze without gravity.  In both, the
object weighs its published mass or its volume at 500 kg/m^3
(:mod:`visuotactile.grasping.mass`), and every lift trial draws its friction from 0.3 to 0.6,
the same draw for every method on the same object, view and rank; each trial records its
friction, what happened and why it failed (:mod:`visuotactile.grasping.failures`).

``truth`` among the methods adds a reference row that is not a completion: the grasps are
planned on the view's true mesh.  It is what a perfect completion would give the planner,
the execution and the lift, so the gap between a method and it is the completion's share of
the failures, and the truth's own failures are the planner's and the hand's.
"""
from __future__ import annotations

import functools
import statistics
import sys
import time
from pathlib import Path
from typing import Optional

import numpy as np
import trimesh

from ..engine import check_engine, map_objects
from ..errors import InputError
from ..hand.collision import ObjectCollider
from .execution import execute_grasp
from .planner import plan_grasps
from .quality import FRICTION, object_frame

__all__ = ["evaluate_grasps", "grasp_case", "summarize_grasps", "lifts_per_object",
           "paired_lifts", "grasp_markdown", "run_cli", "tabletop_views", "trial_friction",
           "ALL_METHODS", "N_LIFTS", "SETUPS", "FRICTION_RANGE", "TRUTH", "TOUCH_FOCI",
           "check_touch_focus"]

ALL_METHODS = ("cnn", "depth-cnn", "partial", "convex-hull", "gpis")
#: grasps executed per completion, best first
N_EXECUTE = 5
#: approach directions sampled per completion (times 4 spreads and 2 rolls)
N_DIRECTIONS = 24
#: best-ranked executed grasps lifted per completion
N_LIFTS = 3
#: the method every other is compared with on paired lifts (the paper's own method)
BASELINE = "cnn"
#: a reference row, not a completion: grasps planned on the true mesh of the view, the
#: bound that a perfect completion would give the planner, the execution and the lift
TRUTH = "truth"
#: where the object is: standing on a table (issue 19) or floating (the paper's 726 poses)
SETUPS = ("tabletop", "floating")
#: what ``--touch-focus`` can weigh the uncertainty policy's scores by
#: (:mod:`visuotactile.grasping.touch_focus`)
TOUCH_FOCI = ("grasps",)
#: friction coefficients of the lift trials are drawn uniformly from this range
FRICTION_RANGE = (0.3, 0.6)
#: the table-top camera: distance to the object (m) and angle it looks down at (degrees)
TABLETOP_DISTANCE = (0.5, 1.2)
TABLETOP_ELEVATION_DEG = (30.0, 45.0)
#: how long an object put down in its stable pose settles before it is seen, seconds
SETTLE_TIME = 1.0


def _joints_deg(config) -> list:
    return [round(float(v), 3) for v in np.rad2deg(config.to_array())]


def grasp_case(completion_mesh, truth: ObjectCollider, n_execute: int = N_EXECUTE,
               n_directions: int = N_DIRECTIONS, pieces=None, lift_options=None,
               n_lifts: int = 1, ranking=None, completion=None, observed=None,
               table=None, obstacles: Optional[ObjectCollider] = None,
               frictions=None) -> dict:
    """Plan on one completion, execute the best grasps on the truth, lift the best ones.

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
    n_lifts : int
        How many of the best-ranked executed grasps to lift (at most ``n_execute``).
    ranking, completion, observed
        The grasp ranking (:mod:`visuotactile.grasping.ranking`), the
        :class:`~visuotactile.completion.Completion` whose mesh ``completion_mesh`` is and
        the depth and touch points it came from (for the ``confidence`` lever).
    table : (4,) float, optional
        The table plane ``n . p + d = 0`` (``n`` up, the truth's frame): the planner drops
        grasps whose hand would enter it, and each executed grasp records its clearance.
    obstacles : ObjectCollider, optional
        The truth and its table together: the execution stops on both.
    frictions : sequence of float, optional
        The friction of each lift trial, best rank first (default: ``lift_options``' or
        the lift test's own).

    Returns
    -------
    dict
        ``n_grasps`` (executed), mean ``pose_error_mm`` and ``joint_error_deg`` over them,
        ``epsilon_planned`` and ``epsilon`` (on the truth, 0 for no force closure),
        ``joint_error_best_deg``, ``lift_success`` and ``lift_slip_mm`` of the best grasp,
        ``lifts`` (one verdict per lift trial, best rank first: ``min(n_lifts, n_execute)``
        of them, a rank the planner found no grasp for counted as failed; None without a
        lift test), ``lift_trials`` (what each trial saw and why it failed,
        :mod:`visuotactile.grasping.failures`), ``plan_time_s`` (planning and execution)
        and ``grasps`` (one entry per executed grasp, with its ``lift_success`` and
        ``lift_slip_mm`` if it was lifted).
    """
    from .failures import failure_class, grasp_geometry

    if n_lifts < 1:
        raise InputError(f"need at least one lift per completion; got {n_lifts}")
    # the same trials for every method, so that methods can be compared pairwise: a
    # missing grasp is a lift that failed, as it would on a robot
    n_trials = min(n_lifts, n_execute)
    row = {"n_grasps": 0, "pose_error_mm": float("nan"), "joint_error_deg": float("nan"),
           "joint_error_best_deg": float("nan"), "epsilon_planned": float("nan"),
           "epsilon": float("nan"), "lift_success": None if pieces is None else False,
           "lift_slip_mm": float("nan"), "plan_time_s": 0.0, "grasps": [],
           "lifts": None if pieces is None else [False] * n_trials,
           "lift_trials": None if pieces is None else [
               {"rank": k, "success": False, "failure": "no_grasp"} for k in range(n_trials)]}
    if frictions is not None:
        frictions = [float(f) for f in frictions]
        if len(frictions) < n_trials:
            raise InputError(f"need a friction for each of the {n_trials} lift trials; got "
                             f"{len(frictions)}")
        for t, f in zip(row["lift_trials"] or [], frictions):
            t["friction"] = f
    if completion_mesh is None or len(completion_mesh.faces) == 0:
        return row
    t0 = time.perf_counter()
    grasps = plan_grasps(completion_mesh if completion is None else completion,
                         n_directions=n_directions, ranking=ranking,
                         observed=observed, table=table)[:n_execute]
    center, radius = object_frame(truth.mesh)
    executions = [execute_grasp(g, truth, center=center, radius=radius, obstacles=obstacles)
                  for g in grasps]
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
            "preshape_deg": float(np.degrees(e.planned.approach_config.proximal[0])),
            "slide": e.planned.slide is not None,
            "realised_joints_deg": _joints_deg(e.config)})
        if e.planned.lift_check is not None:
            # lifted by the lift lever: the lowest friction it held its planned-on shape at
            # (None: it failed at every friction it was lifted at)
            f = float(e.planned.lift_check)
            row["grasps"][-1].update(lift_checked=True,
                                     lift_check_friction=f if np.isfinite(f) else None)
        if table is not None:
            from .table import hand_clearance

            row["grasps"][-1].update(
                table_clearance_mm=1000.0 * hand_clearance(truth.hand, e.pose, e.config, table),
                planned_table_clearance_mm=1000.0 * hand_clearance(
                    truth.hand, e.planned.pose, e.planned.config, table))
    # a grasp without force closure resists no disturbance: count it as epsilon 0
    row.update(n_grasps=len(executions),
               pose_error_mm=float(np.mean([e.pose_error_mm for e in executions])),
               joint_error_deg=float(np.mean([e.joint_error_deg for e in executions])),
               joint_error_best_deg=executions[0].joint_error_deg,
               epsilon_planned=float(np.mean([max(e.planned.epsilon, 0.0) for e in executions])),
               epsilon=float(np.mean([max(e.quality.epsilon, 0.0) for e in executions])))
    if pieces is not None:
        from .lift import lift_test

        for rank, e in enumerate(executions[:n_trials]):
            options = dict(lift_options or {})
            if frictions is not None:
                options["friction"] = frictions[rank]
            result = lift_test(pieces, e.pose, e.config, preshape=e.planned.preshape,
                               slide=e.planned.slide is not None, **options)
            row["grasps"][rank].update(lift_success=result.success,
                                       lift_slip_mm=1000.0 * result.slip)
            row["lifts"][rank] = result.success
            trial = row["lift_trials"][rank]
            trial.update(success=result.success, slip_mm=1000.0 * result.slip,
                         rise_mm=1000.0 * result.rise, in_contact=result.in_contact,
                         touching=result.touching, shift_mm=1000.0 * result.shift,
                         tilt_deg=float(np.degrees(result.tilt)))
            if "friction" not in trial:
                trial["friction"] = float(options.get("friction", FRICTION))
            for k in ("table_clearance_mm", "planned_table_clearance_mm"):
                if k in row["grasps"][rank]:
                    trial[k] = row["grasps"][rank][k]
            trial.update(grasp_geometry(e, truth.mesh, truth.hand),
                         preshape_deg=row["grasps"][rank]["preshape_deg"],
                         slide=row["grasps"][rank]["slide"])
            trial["failure"] = failure_class(trial)
        row["lift_success"] = row["grasps"][0]["lift_success"]
        row["lift_slip_mm"] = row["grasps"][0]["lift_slip_mm"]
    return row


def _mean(values) -> float:
    v = [x for x in values if x is not None and np.isfinite(x)]
    return float(np.mean(v)) if v else float("nan")


def _trials(case) -> list:
    """The lift verdicts of one case, best rank first (a case from before ``--lifts``
    existed had one lift, its best grasp's)."""
    lifts = case.get("lifts")
    if lifts is not None:
        return [bool(v) for v in lifts]
    return [] if case.get("lift_success") is None else [bool(case["lift_success"])]


def summarize_grasps(cases, methods) -> dict:
    """Per-method figures of the paper's Tables III, IV and V.

    Pose and joint errors and epsilon are means over every executed grasp; lift success is
    over every lift trial (``lift_successes`` of ``lifts``, with its Wilson 95 % interval
    ``lift_ci95``, Wilson 1927), ``lift_success_best`` and the best grasp's joint error over
    cases (the best grasp of each view); time is the median completion time.
    """
    from .statistics import wilson_interval

    out = {}
    for m in methods:
        rows = [c for c in cases if c["method"] == m]
        if not rows:
            continue
        grasps = [g for c in rows for g in c["grasps"]]
        lifts = [t for c in rows for t in _trials(c)]
        best = [c["lift_success"] for c in rows if c["lift_success"] is not None]
        out[m] = {
            "n_cases": len(rows),
            "n_grasps": len(grasps),
            "pose_error_mm": _mean(g["pose_error_mm"] for g in grasps),
            "joint_error_deg": _mean(g["joint_error_deg"] for g in grasps),
            "joint_error_best_deg": _mean(c["joint_error_best_deg"] for c in rows),
            "lift_success": float(np.mean(lifts)) if lifts else None,
            "lifts": len(lifts),
            "lift_successes": int(sum(lifts)),
            "lift_ci95": list(wilson_interval(int(sum(lifts)), len(lifts))) if lifts else None,
            "lift_success_best": float(np.mean(best)) if best else None,
            "epsilon_mean": _mean(max(g["epsilon"], 0.0) for g in grasps),
            "epsilon_planned_mean": _mean(max(g["epsilon_planned"], 0.0) for g in grasps),
            "time_s_median": float(statistics.median(c["time_s"] for c in rows)),
        }
    return out


def lifts_per_object(cases, methods) -> list:
    """Lift trials and successes of every object and method, in the objects' order.

    Returns
    -------
    list of dict
        ``object``, ``method``, ``lifts`` and ``successes``, one row per object and method
        that has lift trials.
    """
    rows = {}
    for c in cases:
        if c["method"] not in methods:
            continue
        trials = _trials(c)
        if trials:
            r = rows.setdefault((c["mesh"], c["method"]),
                                {"object": c["mesh"], "method": c["method"], "lifts": 0,
                                 "successes": 0})
            r["lifts"] += len(trials)
            r["successes"] += int(sum(trials))
    order = list(dict.fromkeys(c["mesh"] for c in cases))
    return sorted(rows.values(), key=lambda r: (order.index(r["object"]),
                                                list(methods).index(r["method"])))


def paired_lifts(cases, methods, baseline: str = BASELINE) -> list:
    """Every method against ``baseline`` on the same lift trials (McNemar 1947, exact).

    A trial is one object, view and grasp rank; both methods lifted their grasp of that
    rank on the same view, so the comparison is paired and only the trials where they
    disagree tell them apart (:func:`visuotactile.grasping.statistics.mcnemar`).

    Returns
    -------
    list of dict
        ``method``, ``baseline``, ``trials`` (paired), ``only_method`` and ``only_baseline``
        (the discordant trials each alone lifted) and ``p_value`` (two-sided); none if
        ``baseline`` has no lift trials.
    """
    from .statistics import mcnemar

    def by_view(method):
        return {(c["mesh"], c["view"]): _trials(c) for c in cases
                if c["method"] == method and _trials(c)}

    base = by_view(baseline)
    out = []
    if not base:
        return out
    for m in methods:
        if m == baseline:
            continue
        other = by_view(m)
        a, b = [], []
        for key, tb in base.items():
            tm = other.get(key)
            if tm is not None:
                n = min(len(tm), len(tb))
                a += tm[:n]
                b += tb[:n]
        if not a:
            continue
        test = mcnemar(np.array(a, dtype=bool), np.array(b, dtype=bool))
        out.append({"method": m, "baseline": baseline, "trials": test.n,
                    "only_method": test.only_a, "only_baseline": test.only_b,
                    "p_value": test.p_value})
    return out


def _fmt(v, spec: str) -> str:
    return "-" if v is None or not np.isfinite(v) else format(v, spec)


def _lift_cell(e: dict) -> str:
    if e["lift_success"] is None:
        return "-"
    cell = f"{100 * e['lift_success']:.1f} %"
    if e.get("lift_ci95") is not None:     # summaries from before the intervals have none
        lo, hi = e["lift_ci95"]
        cell += f" ({e['lift_successes']}/{e['lifts']}, {100 * lo:.1f}-{100 * hi:.1f})"
    return cell


def grasp_markdown(summary: dict, title: str = "", per_object=None, paired=None) -> str:
    """The summary as Markdown tables (the paper's Tables III, IV and V).

    Parameters
    ----------
    summary : dict
        :func:`summarize_grasps`.
    title : str
    per_object : list of dict, optional
        :func:`lifts_per_object`: a table of successes / lifts per object and method.
    paired : list of dict, optional
        :func:`paired_lifts`: a table of the paired comparisons.
    """
    lines = [f"### {title}", ""] if title else []
    lines += ["| method | grasps | pose error mm (Table III) | joint error deg (Table IV) | "
              "lift success, successes/lifts and Wilson 95 % interval (Table V) | "
              "best-grasp joint error deg (Table V) | epsilon | "
              "completion time s (Table V) |",
              "|---|---|---|---|---|---|---|---|"]
    for m, e in summary.items():
        lift = _lift_cell(e)
        lines.append(f"| {m} | {e['n_grasps']} | {_fmt(e['pose_error_mm'], '.1f')} | "
                     f"{_fmt(e['joint_error_deg'], '.2f')} | {lift} | "
                     f"{_fmt(e['joint_error_best_deg'], '.2f')} | "
                     f"{_fmt(e['epsilon_mean'], '.3f')} | "
                     f"{_fmt(e['time_s_median'], '.3f')} |")
    if per_object:
        methods = list(dict.fromkeys(r["method"] for r in per_object))
        cells = {(r["object"], r["method"]): f"{r['successes']}/{r['lifts']}"
                 for r in per_object}
        lines += ["", "Lifts held per object (successes/lifts):", "",
                  "| object | " + " | ".join(methods) + " |",
                  "|---|" + "---|" * len(methods)]
        for obj in dict.fromkeys(r["object"] for r in per_object):
            lines.append(f"| {obj} | " + " | ".join(cells.get((obj, m), "-") for m in methods)
                         + " |")
    if paired:
        lines += ["", "Paired lifts (same object, view and grasp rank), McNemar's exact test:",
                  "", "| method | against | paired lifts | held only by method | "
                  "held only by the other | p (two-sided) |", "|---|---|---|---|---|---|"]
        for r in paired:
            lines.append(f"| {r['method']} | {r['baseline']} | {r['trials']} | "
                         f"{r['only_method']} | {r['only_baseline']} | {r['p_value']:.3g} |")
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
                    workers: Optional[int] = None, address: Optional[str] = None,
                    n_lifts: int = N_LIFTS, ranking=None, setup: str = "tabletop",
                    touch_policy: Optional[str] = None,
                    method_options: Optional[dict] = None, free_space: bool = False,
                    touch_focus: Optional[str] = None) -> dict:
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
        Run the MuJoCo lift test on each case's best grasps (needs ``mujoco`` and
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
    n_lifts : int
        The best-ranked executed grasps lifted per completion (at most ``n_execute``).
    ranking : str, optional
        The grasp ranking (:func:`visuotactile.grasping.ranking.parse_ranking`).
    setup : {"tabletop", "floating"}
        Where the object is (module docstring).
    touch_policy : str, optional
        How the ``moves`` guarded moves are chosen (hand protocols): ``random`` (the
        view's own random moves, the default) or a policy of
        :func:`visuotactile.completion.active_touch.explore_view`, which then makes the
        moves for the methods that take touches and give probabilities (``cnn``); the
        others keep the random moves.  Each case records its ``touch_policy``.
    touch_focus : {"grasps"}, optional
        With the ``uncertainty`` policy on a table: weigh what each move would test by its
        nearness to the contacts of the grasps planned on the completion so far
        (:func:`visuotactile.grasping.touch_focus.grasp_focus`); None, the whole shape alike.
    method_options : dict, optional
        Method name -> keywords of :func:`visuotactile.completion.complete` for it (the
        weights, ``symmetric``; :func:`visuotactile.completion.command.network_options`),
        recorded in the result's config.
    free_space : bool
        Hand protocols: carve the ``cnn``'s surface where each guarded move's hand swept
        before it touched (``complete(..., sweeps=)``).

    Returns
    -------
    dict
        ``config``, ``methods`` (per-method summary), ``lifts_per_object``
        (:func:`lifts_per_object`), ``paired`` (:func:`paired_lifts`, against ``cnn`` or,
        without it, the first method), ``failures`` (per-method failure classes and grasp
        types, :func:`visuotactile.grasping.failures.failure_counts`) and ``cases`` (one
        row per view and method).
    """
    from ..completion import METHODS
    from ..simulation import protocol_sensing

    methods = list(methods)
    unknown = [m for m in methods if m not in METHODS and m != TRUTH]
    if unknown:
        raise InputError(f"unknown method(s) {', '.join(unknown)}; expected some of "
                         f"{', '.join(sorted(METHODS))}, or {TRUTH}")
    if n_execute < 1 or n_directions < 1:
        raise InputError(f"need at least one grasp and one approach direction; got "
                         f"{n_execute} and {n_directions}")
    if n_lifts < 1:
        raise InputError(f"need at least one lift per completion; got {n_lifts}")
    from .ranking import parse_ranking
    parse_ranking(ranking)
    if setup not in SETUPS:
        raise InputError(f"unknown set-up {setup!r}; expected one of {', '.join(SETUPS)}")
    split_lookup = split_lookup or {}
    done = dict(done or {})
    objects = list(objects)
    sensing = protocol_sensing(protocol, moves=moves, contact_error=contact_error)
    if touch_policy is not None:
        from ..sensing.active import check_policy
        check_policy(touch_policy)
        if sensing.touch_model != "hand":
            raise InputError("a touch policy chooses guarded moves of the hand: use it with "
                             "--protocol hand or live")
    check_touch_focus(touch_focus, touch_policy)
    if progress is None:
        progress = sys.stderr.isatty()
    check_engine(engine, workers, address)
    # one task per object; the cases come back in object order whatever engine ran them
    tasks = [dict(oi=oi, name=name, mesh=mesh, views=views, seed=seed, sensing=sensing,
                  methods=methods, n_execute=n_execute, n_directions=n_directions,
                  lift=lift, cache_dir=cache_dir, n_lifts=n_lifts, ranking=ranking,
                  setup=setup, touch_policy=touch_policy, touch_focus=touch_focus,
                  method_options=method_options or {}, free_space=free_space,
                  split=split_lookup.get(name, "unseen_mesh"),
                  done={k: c for k, c in done.items() if k[0] == name})
             for oi, (name, mesh) in enumerate(objects)]
    per_object = map_objects(_object_task, tasks, lambda r: r, engine, workers, address,
                             on_case=on_case, progress=progress, desc="grasp evaluate")
    cases = [c for r in per_object for c in r]
    config = {"views": views, "seed": seed, "methods": methods, "n_execute": n_execute,
              "n_directions": n_directions, "lift": lift, "n_objects": len(objects),
              "protocol": protocol, "n_lifts": min(n_lifts, n_execute) if lift else 0,
              "ranking": ranking, "setup": setup, "friction_range": list(FRICTION_RANGE)}
    if setup == "tabletop":
        config.update(camera_distance_m=list(TABLETOP_DISTANCE),
                      camera_elevation_deg=list(TABLETOP_ELEVATION_DEG), table_plane="true")
    if sensing.touch_model == "hand":
        config.update(moves=moves, contact_error=contact_error)
        if touch_policy is not None:
            config.update(touch_policy=touch_policy)
        if touch_focus is not None:
            config.update(touch_focus=touch_focus)
        if free_space:
            config.update(free_space=True)
    from ..completion.command import network_config
    config.update(network_config(method_options))
    baseline = BASELINE if BASELINE in methods else methods[0]
    from .failures import failure_counts
    return {"config": config, "methods": summarize_grasps(cases, methods),
            "lifts_per_object": lifts_per_object(cases, methods),
            "paired": paired_lifts(cases, methods, baseline),
            "failures": failure_counts(cases, methods), "cases": cases}


def _object_task(task: dict) -> list:
    return _grasp_object(**task)


def trial_friction(seed, view: int, n_trials: int) -> np.ndarray:
    """The friction coefficients of one view's lift trials, best rank first.

    Drawn uniformly from :data:`FRICTION_RANGE` by a generator seeded with the object's
    seed and the view only, so that every method's grasp of a rank is lifted with the same
    friction and the methods' lifts stay paired.
    """
    key = [int(v) for v in np.atleast_1d(np.asarray(seed, dtype=np.int64))]
    rng = np.random.default_rng(key + [int(view), 0xF41C])
    return rng.uniform(*FRICTION_RANGE, size=int(n_trials))


def tabletop_views(name, mesh, n_views: int, seed=0, sensing=None, scene=None,
                   max_tries: int = 30, pieces=None, mass: float = 0.25) -> list:
    """Simulated views of an object standing on a table, seen by a robot's camera.

    Each try stands the object in a stable pose drawn by its probability at a random yaw
    (:func:`visuotactile.tabletop.stable_pose`), puts the camera 0.5 to 1.2 m away looking
    down at 30 to 45 degrees from a random side (:func:`visuotactile.tabletop.camera_looking_at`)
    and renders, voxelises, filters and touches the object alone in the camera frame
    (:func:`visuotactile.simulation.simulate_view`, the paper's filter) until ``n_views``
    pass; the hand's guarded moves know the table (level approaches that start above it
    and stop on it, :mod:`visuotactile.sensing.guarded_touch`).  Given the object's convex pieces, the object first settles on the table in
    MuJoCo (:func:`visuotactile.grasping.lift.settle_on_table`): the camera sees, and the
    hand meets, an object at rest.

    Parameters
    ----------
    name : str
    mesh : trimesh.Trimesh
        The object in its own frame.
    n_views : int
    seed : int or sequence of int
    sensing : SensingConfig, optional
    scene : ObjectScene, optional
    max_tries : int
    pieces : list of trimesh.Trimesh, optional
        Convex pieces of the object in its own frame (:func:`visuotactile.grasping.lift.
        convex_pieces`), to settle it.
    mass : float
        Its mass, kg.

    Returns
    -------
    list of (SimulatedView, (4, 4) float)
        Each view and its camera-to-world pose (table top ``z = 0``, +z up); the view's
        index is its try's.
    """
    from ..simulation import ObjectScene, SensingConfig, simulate_view
    from ..tabletop import camera_looking_at, stable_pose
    from .table import plane_from_camera_pose

    sensing = sensing if sensing is not None else SensingConfig()
    scene = scene if scene is not None else ObjectScene(name, mesh)
    key = [int(v) for v in np.atleast_1d(np.asarray(seed, dtype=np.int64))]
    out = []
    for vi in range(int(max_tries)):
        if len(out) == n_views:
            break
        rng = np.random.default_rng(key + [vi, 0x7AB1E])
        T = stable_pose(mesh, rng)
        if pieces is not None:
            from .lift import settle_on_table

            T = settle_on_table(_posed(pieces, T), np.array([0.0, 0.0, 1.0, 0.0]), mass=mass,
                                friction=FRICTION_RANGE[0], seconds=SETTLE_TIME) @ T
        world = mesh.vertices @ T[:3, :3].T + T[:3, 3]
        target = 0.5 * (world.min(axis=0) + world.max(axis=0))
        camera_pose = camera_looking_at(
            target, float(rng.uniform(*TABLETOP_DISTANCE)),
            np.radians(float(rng.uniform(*TABLETOP_ELEVATION_DEG))),
            float(rng.uniform(0.0, 2.0 * np.pi)))
        v = simulate_view(scene, np.full(3, np.nan), sensing, render_seed=key + [vi, 0],
                          touch_seed=key + [vi, 1], choice_seed=key + [vi, 2], view=vi,
                          min_depth_points=10, pose=np.linalg.inv(camera_pose) @ T,
                          table=plane_from_camera_pose(camera_pose))
        if v is not None:
            out.append((v, camera_pose))
    return out


def _grasp_object(oi, name, mesh, views, seed, sensing, methods, n_execute, n_directions,
                  lift, cache_dir, split, done, on_view=None, n_lifts=1, ranking=None,
                  setup: str = "tabletop", touch_policy=None, method_options=None,
                  free_space: bool = False, touch_focus=None) -> list:
    """The cases of every view and method of one object (a task of :func:`evaluate_grasps`,
    whose arguments these are); ``on_view`` is called with them after each view."""
    from ..completion import complete
    from ..completion.base import SWEEP_METHODS
    from ..completion.command import table_options
    from ..simulation import ObjectScene, grid_touches, simulate_views
    from .mass import object_mass
    from .table import plane_from_camera_pose, table_slab

    cases = []
    pieces = None
    if lift:
        from .lift import convex_pieces
        pieces = convex_pieces(mesh, cache_dir=cache_dir)
    mass, mass_source = object_mass(name, mesh)
    n_trials = min(n_lifts, n_execute)
    scene = ObjectScene(name, mesh)
    if setup == "tabletop":
        seen = tabletop_views(name, mesh, views, seed=[seed, oi], sensing=sensing, scene=scene,
                              pieces=pieces, mass=mass)
    else:
        seen = [(v, None) for v in simulate_views(name, mesh, views, seed=[seed, oi],
                                                  sensing=sensing, scene=scene)]
    for view, camera_pose in seen:
        keys = [(name, view.view, m, None) for m in methods]
        if all(k in done for k in keys):
            cases.extend(done[k] for k in keys)
            continue
        truth = ObjectCollider(view.truth_mesh)
        table = obstacles = None
        lift_options = {"mass": mass}
        if camera_pose is not None:
            # the true table plane in the camera frame (see the module docstring)
            table = plane_from_camera_pose(camera_pose)
            obstacles = ObjectCollider(
                [view.truth_mesh, table_slab(table, view.truth_mesh.bounds.mean(axis=0))])
            lift_options["table"] = table
        frictions = trial_friction([seed, oi], view.view, n_trials)
        posed = None if pieces is None else _posed(pieces, view.observation.object_to_camera)
        obs = view.observation
        for method, key in zip(methods, keys):
            if key in done:
                cases.append(done[key])
                continue
            touches = None if method in ("depth-cnn", TRUTH) else grid_touches(view)
            policy = None
            if method == TRUTH:
                # the reference: plan on the true surface, nothing completed or ranked by
                # a network's confidence
                c, elapsed, shape = None, 0.0, view.truth_mesh
            else:
                # the networks know the table, as 'grasp plan --table auto' tells them: nothing
                # of the object lies inside it
                options = {**(method_options or {}).get(method, {}),
                           **table_options(method, table)}
                sweeps = obs.free_space() if free_space and method in SWEEP_METHODS else None
                t0 = time.perf_counter()
                c = complete(obs.depth, touches, method=method, sweeps=sweeps, **options)
                elapsed = time.perf_counter() - t0
                if touch_policy not in (None, "random") and method != "depth-cnn" \
                        and c.probabilities is not None:
                    focus = None
                    if touch_focus == "grasps":
                        from .touch_focus import grasp_focus
                        focus = functools.partial(grasp_focus, table=table)
                    c, touches, policy = _explored(view, scene, touch_policy, sensing, method,
                                                   seed, options, free_space, focus)
                shape, elapsed = c.mesh, float(c.timings.get("total", elapsed))
            row = {"mesh": name, "view": view.view, "method": method, "split": split,
                   "time_s": elapsed, "mass_kg": mass, "mass_source": mass_source}
            if touch_policy is not None:
                row["touch_policy"] = policy or "random"
            if camera_pose is not None:
                row["camera_pose"] = np.round(camera_pose, 6).tolist()
            observed = obs.depth if touches is None else np.vstack([obs.depth, touches])
            row.update(grasp_case(shape, truth, n_execute, n_directions, posed,
                                  lift_options=lift_options, n_lifts=n_lifts,
                                  ranking=ranking, completion=c, observed=observed,
                                  table=table, obstacles=obstacles, frictions=frictions))
            cases.append(row)
        if on_view is not None:
            on_view(cases)
    return cases


def _explored(view, scene, policy, sensing, method, seed, options=None,
              free_space: bool = False, focus=None) -> tuple:
    """The completion after the view's guarded moves, chosen by ``policy`` and made on the
    true object (:func:`visuotactile.completion.active_touch.explore_view`; ``options`` are
    the method's; ``free_space`` gives it what the moves swept; ``focus`` weighs the
    uncertainty): the completion, its contacts and the policy."""
    from ..completion.active_touch import explore_view

    last = explore_view(view, scene, policy, sensing.moves[1], method=method, seed=seed,
                        contact_error=sensing.contact_error, method_options=options,
                        free_space=free_space, focus=focus)[-1]
    return last.completion, last.tactile, policy


def check_touch_focus(focus, policy) -> None:
    """Raise :class:`InputError` unless ``focus`` is None or one of :data:`TOUCH_FOCI`,
    asked of the ``uncertainty`` policy (the only one that weighs what a move tests)."""
    if focus is None:
        return
    if focus not in TOUCH_FOCI:
        raise InputError(f"unknown touch focus {focus!r}; expected one of {', '.join(TOUCH_FOCI)}")
    if policy != "uncertainty":
        raise InputError(f"--touch-focus weighs the uncertainty policy's scores: use it with "
                         f"--touch-policy uncertainty (got {policy or 'random'})")


def run_cli(args) -> int:
    """``visuotactile grasp evaluate``."""
    from ..completion import parse_methods
    from ..io import check_outputs, write_json_atomic, write_text_atomic
    from ..models.checkpoint import model_split_lookup
    from ..objects.folder import load_mesh_folder
    from ..resume import CaseLog, load_done

    # the reference row (TRUTH) is not a completion method, so it is split off the check
    methods = [m.strip() for m in str(args.methods).split(",") if m.strip()]
    completions = [m for m in methods if m != TRUTH]
    try:
        if completions:
            parse_methods(",".join(completions))          # checks the names
    except InputError as e:
        raise InputError(f"{e}, or {TRUTH} (grasps planned on the true mesh)") from None
    if not methods:
        raise InputError("--methods is empty; expected a comma-separated list such as "
                         "cnn,convex-hull,truth")
    from .ranking import parse_ranking
    parse_ranking(getattr(args, "ranking", None))      # an unknown name fails before any work
    if args.views < 1:
        raise InputError(f"--views must be at least 1; got {args.views}")
    n_lifts = getattr(args, "lifts", N_LIFTS)
    if n_lifts < 1:
        raise InputError(f"--lifts must be at least 1 (lifts per completion); got {n_lifts}")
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
    touch_policy = getattr(args, "touch_policy", None)
    if touch_policy is not None:                # and those from before --touch-policy
        from ..sensing.active import check_policy
        check_policy(touch_policy)              # fails before any work
        if protocol not in ("hand", "live"):
            raise InputError("--touch-policy chooses guarded moves of the hand: use it with "
                             "--protocol hand or live")
        config.update(touch_policy=touch_policy)
    touch_focus = getattr(args, "touch_focus", None)
    check_touch_focus(touch_focus, touch_policy)
    if touch_focus is not None:                 # and those from before --touch-focus
        config.update(touch_focus=touch_focus)
    free_space = bool(getattr(args, "free_space", False))
    if free_space:
        if protocol not in ("hand", "live"):
            raise InputError("--free-space carves where the hand swept: use it with "
                             "--protocol hand or live")
        config.update(free_space=True)
    if lift and min(n_lifts, n_execute) != 1:   # and those from before --lifts, one lift each
        config.update(n_lifts=min(n_lifts, n_execute))
    ranking = getattr(args, "ranking", None)
    if ranking is not None:                     # and those from before --ranking
        config.update(ranking=ranking)
    setup = getattr(args, "setup", None) or "tabletop"
    if setup not in SETUPS:
        raise InputError(f"--setup must be one of {', '.join(SETUPS)}; got {setup!r}")
    # the lift test changed with the set-ups (masses, friction draws): no older run resumes
    config.update(setup=setup)
    from ..completion.command import network_config, network_options
    method_options = network_options(getattr(args, "model", None) or [],
                                     bool(getattr(args, "symmetric", False)), completions)
    config.update(network_config(method_options))
    # resume: cases of an interrupted run with the same configuration are reused
    done = load_done(out, config)
    save = CaseLog(out, config)

    t0 = time.perf_counter()
    result = evaluate_grasps(objects, views=args.views, seed=args.seed, methods=methods,
                             n_execute=n_execute, n_directions=n_directions, lift=lift,
                             split_lookup=model_split_lookup(), done=done, on_case=save,
                             protocol=protocol, moves=moves, engine=engine,
                             workers=workers, address=address, n_lifts=n_lifts,
                             ranking=ranking, setup=setup, touch_policy=touch_policy,
                             method_options=method_options, free_space=free_space,
                             touch_focus=touch_focus)
    if not result["cases"]:
        save.finish()
        raise InputError(f"no view of the {len(objects)} meshes in {args.meshes} passed the "
                         "paper's filter; nothing was written")
    result["config"]["meshes"] = str(args.meshes)
    result["config"]["wall_s"] = time.perf_counter() - t0
    from ..provenance import provenance, stamp
    result["provenance"] = provenance(getattr(args, "command_line", None), methods,
                                      result["config"].get("models"))
    write_json_atomic(out, result)
    md = grasp_markdown(result["methods"], f"grasping (Tables III, IV, V), {protocol} protocol, "
                        f"{setup} set-up", result["lifts_per_object"], result["paired"])
    from .failures import failure_markdown
    baseline = BASELINE if BASELINE in methods else methods[0]
    failures = failure_markdown(result["cases"], methods,
                                [(baseline, m) for m in methods if m != baseline])
    if failures:
        md += "\nWhy lifts failed (failure classes, grasp types):\n\n" + failures
    md += "\n" + stamp(result["provenance"])
    md_path = write_text_atomic(out.with_suffix(".md"), md)
    save.finish()
    print(md)
    print(f"wrote {out}, {md_path}")
    return 0
